"""The mixer: normalised surface commands to pulse widths, per channel trim, reverse and limits.

Outputs are aileron, elevator, throttle, rudder (SERVO1..4). A surface command in [-1, 1]
moves the pulse from its trim by half the channel's span per unit; throttle [0, 1] runs from
MIN to MAX. A non-finite command never reaches a servo: that channel gets its trim (throttle
its minimum) and the mixer counts it, so the vehicle can report it as a fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.control.loops import Surfaces
from autopilot.params import ParamPair, ParamRegistry, ParamSpec

__all__ = ["PARAMS", "PAIRS", "ServoChannel", "channels_from_params", "mix", "THROTTLE_INDEX", "OUTPUTS"]

OUTPUTS = ("aileron", "elevator", "throttle", "rudder")
THROTTLE_INDEX = 2

PARAMS = (
    *(
        ParamSpec(f"SERVO{i}_{kind}", default, lo, hi, "us", f"output {i} ({OUTPUTS[i - 1]}) {kind.lower()} pulse")
        for i in range(1, 5)
        for kind, default, lo, hi in (
            ("MIN", 1000.0, 800.0, 2200.0),
            ("MAX", 2000.0, 800.0, 2200.0),
            ("TRIM", 1500.0, 800.0, 2200.0),
        )
    ),
    *(
        ParamSpec(f"SERVO{i}_REVERSED", 0, 0, 1, "", f"output {i} ({OUTPUTS[i - 1]}) reversed", integer=True)
        for i in range(1, 5)
    ),
)
PAIRS = tuple(
    pair
    for i in range(1, 5)
    for pair in (
        ParamPair(f"SERVO{i}_MIN", f"SERVO{i}_TRIM"),
        ParamPair(f"SERVO{i}_TRIM", f"SERVO{i}_MAX"),
        ParamPair(f"SERVO{i}_MIN", f"SERVO{i}_MAX", 1.0),
    )
)


@dataclass(frozen=True, slots=True)
class ServoChannel:
    min_us: float
    max_us: float
    trim_us: float
    reversed: bool


def channels_from_params(p: ParamRegistry) -> tuple[ServoChannel, ...]:
    return tuple(
        ServoChannel(p[f"SERVO{i}_MIN"], p[f"SERVO{i}_MAX"], p[f"SERVO{i}_TRIM"], bool(p[f"SERVO{i}_REVERSED"]))
        for i in range(1, 5)
    )


def mix(s: Surfaces, channels: tuple[ServoChannel, ...]) -> tuple[tuple[float, ...], int]:
    """(pulses, number of non-finite commands replaced by trim)."""
    out = []
    bad = 0
    for i, (value, ch) in enumerate(zip((s.aileron, s.elevator, s.throttle, s.rudder), channels, strict=True)):
        throttle = i == THROTTLE_INDEX
        if not math.isfinite(value):
            bad += 1
            out.append(ch.max_us if throttle and ch.reversed else (ch.min_us if throttle else ch.trim_us))
            continue
        if ch.reversed:
            value = 1.0 - value if throttle else -value
        pulse = (
            ch.min_us + value * (ch.max_us - ch.min_us)
            if throttle
            else ch.trim_us + value * (ch.max_us - ch.min_us) / 2.0
        )
        out.append(min(max(pulse, ch.min_us), ch.max_us))
    return tuple(out), bad
