"""FBWA (5): fly-by-wire A, the sticks ask bank (to NAV_BANK_MAX), pitch (to FBWA_PITCH_MAX)
and throttle; without sticks the wings are held level at trim throttle."""

from __future__ import annotations

from autopilot.vehicle.modes.base import FlightMode, Mode


class FbwaMode(FlightMode):
    number = Mode.FBWA
    stick = True
    kind = "attitude"

    def update(self, now_us: int, dt: float) -> None:
        self.v.stick_demands(now_us)
