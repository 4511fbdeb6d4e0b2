"""RC input: the receiver, GCS overrides, the sticks and ArduPlane's flight-mode switch.

Theory of operation
-------------------
The receiver (the PPM decoder) has priority; while it has no signal, a GCS override
(RC_CHANNELS_OVERRIDE or MANUAL_CONTROL) younger than one second stands in for it. RC is
"lost" only after a receiver or an override was seen once (a bench with neither never
failsafes). RCMAP_ROLL/PITCH/THROTTLE/YAW say which channel carries each stick, and each
channel's RCn_MIN/TRIM/MAX/REVERSED calibrate it, as ArduPilot's RC_Channel: a stick is -1 at
MIN, 0 at TRIM, +1 at MAX (reversed: the other way), the throttle 0 at MIN and 1 at MAX. The
sticks then give surfaces (MANUAL) or bank/pitch/throttle demands (FBWA).

The mode switch is ArduPlane's (``ArduPlane/radio.cpp``): FLTMODE_CH selects the channel (0:
none), FLTMODE1..6 the mode of each of six PWM bands; a pulse at or below 800 us or at or above
2200 us is ignored, and a new position must hold 200 ms before it applies. A change of
position always applies; an unchanged switch never overrides a mode set otherwise. The
switch is not read during an RC failsafe; its position then is taken as the new baseline, so
after a long failsafe the switch has to move before it changes the mode.
"""

from __future__ import annotations

import math

from autopilot.control.loops import Surfaces
from autopilot.params import ParamPair, ParamRegistry, ParamSpec

__all__ = [
    "PARAMS",
    "PAIRS",
    "RcInputs",
    "ModeSwitch",
    "switch_position",
    "stick_demands",
    "manual_surfaces",
    "stick_value",
    "OVERRIDE_TIMEOUT_US",
]

OVERRIDE_TIMEOUT_US = 1_000_000
SWITCH_HOLD_US = 200_000
SWITCH_BANDS_US = (1231, 1361, 1491, 1621, 1750)  # upper edges of positions 1..5
_MODE_DEFAULTS = (11, 11, 5, 5, 0, 0)  # ArduPlane: RTL, RTL, FBWA, FBWA, MANUAL, MANUAL
RC_INPUTS = 8  # the PPM decoder's channels
STICKS = ("ROLL", "PITCH", "THROTTLE", "YAW")

PARAMS = (
    ParamSpec("FLTMODE_CH", 8, 0, 8, "", "RC channel of the flight-mode switch (0: none)", integer=True),
    *(
        ParamSpec(f"FLTMODE{i}", float(default), 0, 15, "", f"mode (custom_mode) at switch position {i}", integer=True)
        for i, default in enumerate(_MODE_DEFAULTS, 1)
    ),
    ParamSpec("FBWA_PITCH_MAX", 20.0, 5.0, 45.0, "deg", "FBWA pitch at full stick"),
    *(
        ParamSpec(f"RCMAP_{stick}", i, 1, RC_INPUTS, "", f"RC input channel of the {stick.lower()} stick", integer=True)
        for i, stick in enumerate(STICKS, 1)
    ),
    *(
        ParamSpec(f"RC{n}_{kind}", default, 800.0, 2200.0, "us", f"RC input {n} {what}")
        for n in range(1, RC_INPUTS + 1)
        for kind, default, what in (("MIN", 1100.0, "minimum"), ("TRIM", 1500.0, "centre"), ("MAX", 1900.0, "maximum"))
    ),
    *(
        ParamSpec(f"RC{n}_REVERSED", 0, 0, 1, "", f"RC input {n} reversed", integer=True)
        for n in range(1, RC_INPUTS + 1)
    ),
)
PAIRS = tuple(
    pair
    for n in range(1, RC_INPUTS + 1)
    for pair in (
        ParamPair(f"RC{n}_MIN", f"RC{n}_TRIM"),
        ParamPair(f"RC{n}_TRIM", f"RC{n}_MAX"),
        ParamPair(f"RC{n}_MIN", f"RC{n}_MAX", 100.0),
    )
)


def switch_position(pulse_us: int) -> int | None:
    """ArduPlane's six bands, 1..6; None for a pulse it ignores."""
    if pulse_us <= 800 or pulse_us >= 2200:
        return None
    for position, upper in enumerate(SWITCH_BANDS_US, 1):
        if pulse_us < upper:
            return position
    return 6


class RcInputs:
    def __init__(self) -> None:
        self.receiver: tuple[tuple[int, ...], int, bool] | None = None  # (channels, t_us, signal)
        self.override: tuple[tuple[int, ...], int] | None = None  # (channels, t_us)
        self.seen = False

    def on_sample(self, channels_us: tuple[int, ...], t_us: int, signal: bool) -> None:
        self.receiver = (channels_us, t_us, signal)

    def set_override(self, channels_us: tuple[int, ...], now_us: int) -> bool:
        """A GCS's sticks; refused (False) while a receiver with signal is flying."""
        if self.receiver_ok:
            return False
        self.override = (tuple(channels_us), now_us)
        return True

    @property
    def receiver_ok(self) -> bool:
        return self.receiver is not None and self.receiver[2]

    def override_ok(self, now_us: int) -> bool:
        return self.override is not None and now_us - self.override[1] < OVERRIDE_TIMEOUT_US

    def lost(self, now_us: int) -> bool:
        """Seen once, now neither a receiver with signal nor a fresh override."""
        ok = self.receiver_ok or self.override_ok(now_us)
        self.seen = self.seen or ok
        return self.seen and not ok

    def channels(self, now_us: int) -> tuple[int, ...] | None:
        """The flying channels (at least the four sticks), or None."""
        chosen = None
        if self.receiver is not None and self.receiver[2]:
            chosen = self.receiver[0]
        elif self.override is not None and self.override_ok(now_us):
            chosen = self.override[0]
        return chosen if chosen is not None and len(chosen) >= 4 else None


class ModeSwitch:
    def __init__(self) -> None:
        self.position: int | None = None  # the applied (or baseline) position
        self._candidate: int | None = None
        self._candidate_since_us = 0

    def update(
        self, channels: tuple[int, ...] | None, now_us: int, params: ParamRegistry, in_rc_failsafe: bool
    ) -> int | None:
        """The custom_mode to request when the switch has moved to a new position, else None."""
        ch = int(params["FLTMODE_CH"])
        if ch == 0 or channels is None or ch > len(channels):
            return None
        position = switch_position(channels[ch - 1])
        if position is None:
            return None
        if in_rc_failsafe:
            self.position, self._candidate = position, None
            return None
        if position == self.position:
            self._candidate = None
            return None
        if position != self._candidate:
            self._candidate, self._candidate_since_us = position, now_us
            if self.position is not None:
                return None
        elif now_us - self._candidate_since_us < SWITCH_HOLD_US:
            return None
        self.position, self._candidate = position, None
        return int(params[f"FLTMODE{position}"])

    def take_baseline(self, channels: tuple[int, ...] | None, params: ParamRegistry) -> None:
        """Note the switch's position without applying it (a resumed flight keeps its mode)."""
        ch = int(params["FLTMODE_CH"])
        if ch and channels is not None and ch <= len(channels):
            self.position = switch_position(channels[ch - 1])


def stick_value(channels: tuple[int, ...], params: ParamRegistry, stick: str) -> float:
    """A calibrated stick, -1..1 (throttle 0..1); a mapped channel the receiver lacks reads centre."""
    n = int(params[f"RCMAP_{stick}"])
    lo, trim, hi = params[f"RC{n}_MIN"], params[f"RC{n}_TRIM"], params[f"RC{n}_MAX"]
    if n > len(channels):
        return 0.0
    pulse = channels[n - 1]
    if stick == "THROTTLE":
        value = (pulse - lo) / (hi - lo)
        value = 1.0 - value if params[f"RC{n}_REVERSED"] else value
        return min(max(value, 0.0), 1.0)
    value = (pulse - trim) / (hi - trim) if pulse >= trim else (pulse - trim) / (trim - lo)
    value = -value if params[f"RC{n}_REVERSED"] else value
    return min(max(value, -1.0), 1.0)


def stick_demands(channels: tuple[int, ...], params: ParamRegistry) -> tuple[float, float, float]:
    """FBWA: (bank rad, pitch rad, throttle) from roll, pitch and throttle sticks."""
    return (
        stick_value(channels, params, "ROLL") * math.radians(params["NAV_BANK_MAX"]),
        -stick_value(channels, params, "PITCH") * math.radians(params["FBWA_PITCH_MAX"]),
        stick_value(channels, params, "THROTTLE"),
    )


def manual_surfaces(channels: tuple[int, ...], params: ParamRegistry) -> Surfaces:
    return Surfaces(*(stick_value(channels, params, stick) for stick in ("ROLL", "PITCH", "THROTTLE", "YAW")))
