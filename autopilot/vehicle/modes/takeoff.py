"""TAKEOFF (13), as ArduPlane's mode_takeoff: a takeoff (``vehicle.takeoff``: idle throttle
until the launch, then the climb) to TKOFF_ALT above home at a pitch of at least
TKOFF_LVL_PITCH, on the course the launch gives. The climb ends at TKOFF_ALT less
TKOFF_ALT_MARGIN_M, or TKOFF_DIST from the start; the mode then orbits (LOITER_RAD) the point
TKOFF_DIST from the start along the way it went (the heading at entry if it has not moved).
Entered already flying (moving over the ground and flying), it orbits where it is and climbs
to TKOFF_ALT if lower. MAV_CMD_NAV_TAKEOFF enters it with its own altitude (``start``)."""

from __future__ import annotations

import math

from autopilot.guidance.paths import Circle, Path
from autopilot.params import ParamSpec
from autopilot.vehicle.modes.base import FlightMode, Mode, ModeReason, Severity
from autopilot.vehicle.takeoff import Takeoff

PARAMS = (
    ParamSpec("TKOFF_ALT", 50.0, 0.0, 500.0, "m", "TAKEOFF mode: altitude above home to climb to"),
    ParamSpec("TKOFF_DIST", 200.0, 0.0, 2000.0, "m", "TAKEOFF mode: distance from the start of the orbit"),
    ParamSpec("TKOFF_LVL_PITCH", 15.0, 0.0, 30.0, "deg", "TAKEOFF mode: minimum climb pitch"),
)
TKOFF_ALT_MARGIN_M = 2.0  # ArduPlane ends the climb this far below TKOFF_ALT
AIRBORNE_GROUND_SPEED_MPS = 3.0  # entered moving faster than this (and flying): already airborne


class TakeoffMode(FlightMode):
    number = Mode.TAKEOFF
    needs_position = True
    autonomous = True
    takeoff: Takeoff | None = None
    requested_alt_m: float | None = None

    def start(self, alt_rel_m: float | None, text: str) -> tuple[bool, str]:
        """Enter TAKEOFF climbing to ``alt_rel_m`` above home (None: TKOFF_ALT)."""
        if self.v.mode == Mode.TAKEOFF:
            return False, "already in TAKEOFF"
        self.requested_alt_m = alt_rel_m
        ok, why = self.v.set_mode(Mode.TAKEOFF, text, ModeReason.GCS_COMMAND)
        self.requested_alt_m = None
        return ok, why

    def enter(self, old: Mode) -> None:
        v, p, nav = self.v, self.v.params, self.v.nav
        self.alt_rel_m = self.requested_alt_m if self.requested_alt_m is not None else p["TKOFF_ALT"]
        self.start_ne = v.here_ne()
        self.heading_rad = nav.yaw_rad
        airborne = nav.ground_speed_mps > AIRBORNE_GROUND_SPEED_MPS and v.is_flying()
        if airborne:
            self.takeoff = None
            self.target_ne = self.start_ne
            v.demands.alt_rel_m = max(self.alt_rel_m, nav.alt_rel_m)
        else:
            self.takeoff = Takeoff(v, self.alt_rel_m, p["TKOFF_LVL_PITCH"])
            self.target_ne = self._ahead(self.heading_rad)
            v.demands.alt_rel_m = self.alt_rel_m

    def exit(self, new: Mode) -> None:
        self.takeoff = None

    def _ahead(self, bearing_rad: float) -> tuple[float, float]:
        dist = self.v.params["TKOFF_DIST"]
        return self.start_ne[0] + dist * math.cos(bearing_rad), self.start_ne[1] + dist * math.sin(bearing_rad)

    @property
    def control(self) -> str:
        return "attitude" if self.takeoff is not None and not self.takeoff.launched else "tecs"

    @property
    def taking_off(self) -> bool:
        return self.takeoff is not None

    @property
    def waiting_for_launch(self) -> bool:
        return self.takeoff is not None and not self.takeoff.launched

    def path(self) -> Path | None:
        if self.takeoff is not None:
            return self.takeoff.path
        return Circle(*self.target_ne, self.v.params["LOITER_RAD"], True)

    def update(self, now_us: int, dt: float) -> None:
        v, p, nav = self.v, self.v.params, self.v.nav
        takeoff = self.takeoff
        if takeoff is None:
            v.fly_path(now_us, dt)
            return
        takeoff.update(now_us, dt)
        if takeoff.failed:
            self.takeoff = Takeoff(v, self.alt_rel_m, p["TKOFF_LVL_PITCH"])  # waits for the next launch
            return
        gone_ne = (nav.north_m - self.start_ne[0], nav.east_m - self.start_ne[1])
        gone = math.hypot(*gone_ne)
        if takeoff.launched and (
            takeoff.done or nav.alt_rel_m >= self.alt_rel_m - TKOFF_ALT_MARGIN_M or gone >= p["TKOFF_DIST"]
        ):
            self.takeoff = None
            if gone > 1.0:
                self.target_ne = self._ahead(math.atan2(gone_ne[1], gone_ne[0]))
            v.say(Severity.INFO, f"Takeoff done at {nav.alt_rel_m:.1f} m: loiter")
            d = v.demands
            d.pitch_min_rad, d.throttle = None, None
            d.alt_rel_m = max(self.alt_rel_m, nav.alt_rel_m)
            v.drop_path()

    def shown_target(self) -> tuple[float, float] | None:
        return self.target_ne
