"""STABILIZE (2): the sticks ask bank, pitch and throttle; the attitude loops hold them."""

from __future__ import annotations

from autopilot.vehicle.modes.base import FlightMode, Mode


class StabilizeMode(FlightMode):
    number = Mode.STABILIZE
    stick = True
    kind = "attitude"

    def update(self, now_us: int, dt: float) -> None:
        self.v.stick_demands(now_us)
