"""CRUISE (7): FBWB with a course lock, as ArduPlane's. While the roll stick is centred
(within CRUISE_DEADBAND) for CRUISE_LOCK_S the ground course is locked and flown as a line
through the point of the lock, by the guidance law; moving the stick gives bank to the pilot
again and unlocks it. Height and speed are FBWB's."""

from __future__ import annotations

import math

from autopilot.guidance.paths import Line
from autopilot.vehicle.modes.base import Mode
from autopilot.vehicle.modes.fbwb import FbwbMode

CRUISE_DEADBAND = 0.05  # of full roll stick
CRUISE_LOCK_S = 0.5
CRUISE_MIN_GROUND_SPEED_MPS = 3.0  # no course to lock below this
LINE_LENGTH_M = 100_000.0


class CruiseMode(FbwbMode):
    number = Mode.CRUISE

    def enter(self, old: Mode) -> None:
        super().enter(old)
        self.centred_since_us: int | None = None
        self.locked: Line | None = None

    def steer(self, roll_stick: float, now_us: int, dt: float) -> None:
        v = self.v
        if abs(roll_stick) > CRUISE_DEADBAND:
            self.centred_since_us, self.locked = None, None
            v.drop_path()
            super().steer(roll_stick, now_us, dt)
            return
        if self.centred_since_us is None:
            self.centred_since_us = now_us
        nav = v.nav
        if (
            self.locked is None
            and now_us - self.centred_since_us >= CRUISE_LOCK_S * 1e6
            and nav.ground_speed_mps > CRUISE_MIN_GROUND_SPEED_MPS
        ):
            self.locked = Line(nav.north_m, nav.east_m, math.degrees(nav.course_rad), LINE_LENGTH_M)
            v.drop_path()
        if self.locked is None:
            v.demands.roll_rad = 0.0
            return
        v.fly_path(now_us, dt, speed=False)

    def path(self) -> Line | None:
        return self.locked
