"""MANUAL (0): the sticks drive the surfaces directly (the control task reads them)."""

from __future__ import annotations

from autopilot.vehicle.modes.base import FlightMode, Mode


class ManualMode(FlightMode):
    number = Mode.MANUAL
    stick = True
    kind = "manual"

    def update(self, now_us: int, dt: float) -> None:
        self.v.stick_demands(now_us)
