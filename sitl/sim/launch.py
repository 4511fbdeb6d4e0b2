"""Launches: a hand, a catapult's rail or a bungee sending the aircraft off the ground.

Theory of operation
-------------------
ArduPilot's SITL launches a plane by adding a force of mass x acceleration along the body's
x axis for the launch's time once servo 7 goes above 1700 us: thrown 10 m/s^2 for 1 s,
catapult 15 for 2 s, bungee 7 for 4 s (the defaults here). The launcher here is a guide that
carries the aircraft along a straight line, at the launch pitch on the heading it rests at,
for ``duration_s``: at the CG a force of m a along the line and m g upward (the hand or the rail
bears the weight), and a moment that holds the attitude on the line (wings level, the line's
pitch and heading: a PD on the attitude error scaled by the airframe's inertias, 8 rad/s at
a damping ratio of 0.7). Then it lets go and the aircraft flies, or does not. A hand first
picks the aircraft up from the ground to ``height_m`` (1.5 m, a shoulder) in ``LIFT_S``, held
still over the ground and already at the line's attitude; a catapult's or a bungee's rail
starts on the ground (``height_m`` 0: no lift).

It fires as a person or a catapult's release would: ``after_s`` after the daemon first says
it is armed (its HEARTBEAT; ``trigger = "armed"``), or when servo output ``servo_channel``
(1-9, the MNAV servo frame's channels) goes above 1700 us (``trigger = "servo"``: a
DO_SET_SERVO in the mission, as ArduPilot's tests fire their launcher; the MNAV bus carries
every channel, the emulated devices of the linux board only the three surfaces' and the throttle's,
so there only ``armed`` fires). A bad throw: ``slow``
pushes with 40 % of the acceleration, ``nose_down`` along a line 10 deg below the horizon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hal.atmosphere import GRAVITY_MPS2

__all__ = ["LaunchSpec", "LaunchError", "Launcher", "parse_launch", "LAUNCH_SCHEMA", "KIND_DEFAULTS"]

TRIGGER_PULSE_US = 1700.0  # ArduPilot SITL's launcher: servo above this fires it
SLOW_FACTOR = 0.4  # a bad throw's acceleration, of the kind's
NOSE_DOWN_PITCH_DEG = -10.0  # a bad throw's line
LIFT_S = 1.0  # a hand picking the aircraft up to height_m before the throw
LIFT_RAD_S = 6.0  # the lift's height hold: natural frequency, damping ratio
LIFT_DAMPING = 0.9
HOLD_RAD_S = 8.0  # the launcher's attitude hold: natural frequency and damping ratio
HOLD_DAMPING = 0.7
SERVO_CHANNELS = 9  # the MNAV 'SS' servo frame's (hal.codecs.mnav)

# kind: (acceleration m/s^2, duration s, pitch deg, height m), unless the [launch] table says
DEFAULT_KIND = "hand"
KIND_DEFAULTS = {"hand": (10.0, 1.0, 10.0, 1.5), "catapult": (15.0, 2.0, 12.0, 0.0), "bungee": (7.0, 4.0, 10.0, 0.0)}
TRIGGERS = ("armed", "servo")
BAD_THROWS = ("none", "slow", "nose_down")
LAUNCH_SCHEMA: dict[str, tuple[type, float | None, float | None]] = {
    "kind": (str, None, None),
    "accel_mps2": (float, 0.5, 60.0),
    "duration_s": (float, 0.1, 10.0),
    "pitch_deg": (float, -30.0, 45.0),
    "height_m": (float, 0.0, 3.0),
    "trigger": (str, None, None),
    "after_s": (float, 0.0, 600.0),
    "servo_channel": (int, 1, SERVO_CHANNELS),
    "bad": (str, None, None),
}


class LaunchError(ValueError):
    """A [launch] table is invalid; the message names the key."""


@dataclass(frozen=True)
class LaunchSpec:
    kind: str
    accel_mps2: float
    duration_s: float
    pitch_deg: float
    height_m: float
    trigger: str = "armed"
    after_s: float = 5.0
    servo_channel: int = 7
    bad: str = "none"

    def table(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in LAUNCH_SCHEMA}

    @property
    def line_accel_mps2(self) -> float:
        return self.accel_mps2 * (SLOW_FACTOR if self.bad == "slow" else 1.0)

    @property
    def line_pitch_deg(self) -> float:
        return NOSE_DOWN_PITCH_DEG if self.bad == "nose_down" else self.pitch_deg


def _value(key: str, value: Any, kind: type, lo: float | None, hi: float | None) -> Any:
    if kind is str:
        if not isinstance(value, str):
            raise LaunchError(f"{key} must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or (kind is int and not isinstance(value, int)):
        raise LaunchError(f"{key} must be {'an integer' if kind is int else 'a number'}, got {value!r}")
    if not math.isfinite(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise LaunchError(f"{key} = {value} outside [{lo}, {hi}]")
    return kind(value)


def parse_launch(table: dict[str, Any]) -> LaunchSpec:
    """A [launch] table; the kind's acceleration, duration and pitch unless given."""
    unknown = set(table) - set(LAUNCH_SCHEMA)
    if unknown:
        raise LaunchError(f"unknown key(s) {', '.join(sorted(unknown))}; expected one of {', '.join(LAUNCH_SCHEMA)}")
    values = {key: _value(key, table[key], *LAUNCH_SCHEMA[key]) for key in LAUNCH_SCHEMA if key in table}
    kind = values.setdefault("kind", DEFAULT_KIND)
    if kind not in KIND_DEFAULTS:
        raise LaunchError(f"kind {kind!r} unknown; expected one of {', '.join(KIND_DEFAULTS)}")
    for key, allowed in (("trigger", TRIGGERS), ("bad", BAD_THROWS)):
        if values.get(key, getattr(LaunchSpec, key)) not in allowed:
            raise LaunchError(f"{key} {values[key]!r} unknown; expected one of {', '.join(allowed)}")
    accel, duration, pitch, height = KIND_DEFAULTS[kind]
    defaults = {"accel_mps2": accel, "duration_s": duration, "pitch_deg": pitch, "height_m": height}
    return LaunchSpec(**(defaults | values))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % math.tau - math.pi


class Launcher:
    """The launcher of one flight: waits for its trigger, lifts the aircraft (a hand), pushes
    for ``duration_s``, lets go. ``start_s`` (the trigger), ``push_s`` and ``release_s`` say
    when (None: not yet)."""

    def __init__(self, spec: LaunchSpec, mass_kg: float, inertia_kgm2: tuple[float, float, float]) -> None:
        self.spec = spec
        self.mass_kg = mass_kg
        self.inertia = inertia_kgm2
        self.start_s: float | None = None
        self.push_s: float | None = None
        self.release_s: float | None = None
        self.heading_rad = 0.0
        self.lift_from_m = 0.0

    def triggered(self, t_s: float, armed_s: float | None, pulses_us: tuple[float, ...]) -> bool:
        spec = self.spec
        if spec.trigger == "armed":
            return armed_s is not None and t_s >= armed_s + spec.after_s
        index = spec.servo_channel - 1
        return index < len(pulses_us) and pulses_us[index] > TRIGGER_PULSE_US

    def update(
        self,
        t_s: float,
        attitude_rad: tuple[float, float, float],
        rates_rads: tuple[float, float, float],
        vel_ned_mps: tuple[float, float, float],
        height_m: float,
        armed_s: float | None,
        pulses_us: tuple[float, ...],
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(force N in NED, moment N m in body axes) the launcher applies now."""
        nothing = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        spec = self.spec
        if self.release_s is not None:
            return nothing
        if self.start_s is None:
            if not self.triggered(t_s, armed_s, pulses_us):
                return nothing
            self.start_s = t_s
            self.heading_rad = attitude_rad[2]
            self.lift_from_m = height_m
        lift_s = LIFT_S if spec.height_m > 0.0 else 0.0
        push_s = self.start_s + lift_s
        if t_s >= push_s + spec.duration_s:
            self.release_s = t_s
            return nothing
        m = self.mass_kg
        pitch = math.radians(spec.line_pitch_deg)
        if t_s < push_s:  # the hand lifts it, still over the ground, on a smooth ramp
            phase = (t_s - self.start_s) / lift_s
            rise = spec.height_m - self.lift_from_m
            target = self.lift_from_m + rise * phase * phase * (3.0 - 2.0 * phase)
            target_up_mps = rise * 6.0 * phase * (1.0 - phase) / lift_s
            target_up_mps2 = rise * (6.0 - 12.0 * phase) / (lift_s * lift_s)
            stiffness, damping = LIFT_RAD_S**2, 2.0 * LIFT_DAMPING * LIFT_RAD_S
            vn, ve, vd = vel_ned_mps
            up = GRAVITY_MPS2 + target_up_mps2 + stiffness * (target - height_m) + damping * (target_up_mps + vd)
            force = (-m * damping * vn, -m * damping * ve, -m * up)
        else:
            if self.push_s is None:
                self.push_s = t_s
            a = spec.line_accel_mps2
            along = m * a * math.cos(pitch)
            force = (
                along * math.cos(self.heading_rad),
                along * math.sin(self.heading_rad),
                -m * a * math.sin(pitch) - m * GRAVITY_MPS2,
            )
        errors = (attitude_rad[0], attitude_rad[1] - pitch, _wrap(attitude_rad[2] - self.heading_rad))
        stiffness, damping = HOLD_RAD_S**2, 2.0 * HOLD_DAMPING * HOLD_RAD_S
        moment = tuple(
            -inertia * (stiffness * error + damping * rate)
            for inertia, error, rate in zip(self.inertia, errors, rates_rads, strict=True)
        )
        return force, (moment[0], moment[1], moment[2])
