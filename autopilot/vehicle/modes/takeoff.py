"""TAKEOFF (13), as ArduPlane's mode_takeoff: climb along the heading the aircraft had when
the mode was entered, wings within LEVEL_ROLL_LIMIT below TKOFF_LVL_ALT and the pitch at least
TKOFF_LVL_PITCH, toward a point TKOFF_DIST ahead at TKOFF_ALT above home; the climb ends at
TKOFF_ALT less TKOFF_ALT_MARGIN_M or past TKOFF_DIST, and the mode then orbits that point
(LOITER_RAD). Entered already flying (above TKOFF_ALT or moving over the ground), it orbits
where it is and climbs to TKOFF_ALT if lower."""

from __future__ import annotations

import math

from autopilot.guidance.paths import Circle, Line, Path
from autopilot.params import ParamSpec
from autopilot.vehicle.modes.base import FlightMode, Mode, Severity

PARAMS = (
    ParamSpec("TKOFF_ALT", 50.0, 0.0, 500.0, "m", "TAKEOFF mode: altitude above home to climb to"),
    ParamSpec("TKOFF_DIST", 200.0, 0.0, 2000.0, "m", "TAKEOFF mode: distance ahead of the start to orbit"),
    ParamSpec("TKOFF_LVL_ALT", 10.0, 0.0, 50.0, "m", "below this height the roll stays within LEVEL_ROLL_LIMIT"),
    ParamSpec("TKOFF_LVL_PITCH", 15.0, 0.0, 30.0, "deg", "TAKEOFF mode: minimum climb pitch"),
    ParamSpec("LEVEL_ROLL_LIMIT", 5.0, 0.0, 45.0, "deg", "roll limit near the ground (takeoff and flare)"),
)
TKOFF_ALT_MARGIN_M = 2.0  # ArduPlane ends the climb this far below TKOFF_ALT
AIRBORNE_GROUND_SPEED_MPS = 3.0  # entered moving faster than this: already flying


class TakeoffMode(FlightMode):
    number = Mode.TAKEOFF
    needs_position = True
    autonomous = True

    def enter(self, old: Mode) -> None:
        v, p, nav = self.v, self.v.params, self.v.nav
        self.start_ne = v.here_ne()
        heading = nav.yaw_rad
        dist = p["TKOFF_DIST"]
        self.target_ne = (self.start_ne[0] + dist * math.cos(heading), self.start_ne[1] + dist * math.sin(heading))
        self.heading_deg = math.degrees(heading)
        airborne = nav.ground_speed_mps > AIRBORNE_GROUND_SPEED_MPS and v.is_flying()
        self.climbing = not airborne
        if airborne:
            self.target_ne = self.start_ne
        v.demands.alt_rel_m = max(p["TKOFF_ALT"], nav.alt_rel_m if airborne else 0.0)

    def path(self) -> Path:
        if self.climbing:
            return Line(*self.start_ne, self.heading_deg, max(self.v.params["TKOFF_DIST"], 1.0) + 1000.0)
        return Circle(*self.target_ne, self.v.params["LOITER_RAD"], True)

    def update(self, now_us: int, dt: float) -> None:
        v, p, nav, d = self.v, self.v.params, self.v.nav, self.v.demands
        if self.climbing:
            gone = math.dist(v.here_ne(), self.start_ne)
            if nav.alt_rel_m >= p["TKOFF_ALT"] - TKOFF_ALT_MARGIN_M or gone >= p["TKOFF_DIST"]:
                self.climbing = False
                v.say(Severity.INFO, f"Takeoff complete at {nav.alt_rel_m:.1f} m")
                v.drop_path()
        v.fly_path(now_us, dt)
        if self.climbing:
            if nav.alt_rel_m < p["TKOFF_LVL_ALT"]:
                lim = math.radians(p["LEVEL_ROLL_LIMIT"])
                d.roll_rad = min(max(d.roll_rad, -lim), lim)
            d.pitch_min_rad = math.radians(p["TKOFF_LVL_PITCH"])

    def exit(self, new: Mode) -> None:
        self.v.demands.pitch_min_rad = None

    def shown_target(self) -> tuple[float, float] | None:
        return self.target_ne
