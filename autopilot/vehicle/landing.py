"""A landing, as ArduPlane's glide-slope landing (``AP_Landing_Slope``): AUTO's NAV_LAND.

Theory of operation
-------------------
The approach is the line from the previous waypoint (the start) through the land point,
flown on by OVERRUN_M so the heading holds after touchdown; the altitude demand slides down
the glide slope from the start's altitude to the land point's. The stages:

* **NORMAL**: toward the land point at the cruise airspeed; **APPROACH** once lined up
  (within 10 degrees of the line's bearing and 5 m of it) or past half the leg: the airspeed
  demand becomes TECS_LAND_ARSPD (-1: halfway between ARSPD_MIN and TRIM_ARSPD), raised by
  LAND_WIND_COMP of the head wind along the approach up to TRIM_ARSPD. The flare starts at a
  fixed point on the slope and, the throttle cut, lasts about as long in any wind: in a head
  wind at the bare approach airspeed its ground speed, and so the ground it covers, shrinks
  and the aircraft comes down short; the added airspeed gives it back ground speed and energy.
* **FINAL** (the flare) at LAND_FLARE_ALT above the land point, or LAND_FLARE_SEC from it at
  the sink of the moment past half the leg, or past the land point: the throttle is cut, the
  roll held within LEVEL_ROLL_LIMIT, and the pitch demand turns up while the aircraft sinks
  faster than TECS_LAND_SINK (FLARE_PITCH_GAIN), between LAND_PITCH_DEG and TECS_LAND_PMAX.
  The belly touches and slides on the line; a forward deceleration of IMPACT_DECEL_MPS2 within
  IMPACT_HEIGHT_M of the ground is reported as an impact (``flying``). The landing never
  completes: the vehicle disarms LAND_DISARMDELAY after it stops flying.
* **ABORT** (a go-around: MAV_CMD_DO_GO_AROUND, the throttle stick above 90 % with
  LAND_ABORT_THR): the takeoff throttle (TKOFF_THR_MAX, 0: THR_MAX), a pitch of at least the
  takeoff pitch, along the line, up to the abort altitude (NAV_LAND's param1, else the last
  takeoff's altitude, else 30 m); there ``aborted`` says the mission goes on. A go-around is
  refused once the aircraft no longer flies.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import TYPE_CHECKING

from autopilot.guidance.paths import Line
from autopilot.params import ParamSpec
from autopilot.vehicle.modes.base import Severity

if TYPE_CHECKING:
    from autopilot.vehicle.core import Vehicle
    from autopilot.vehicle.flying import FlyingDetector

__all__ = ["PARAMS", "Landing", "Stage", "DEFAULT_ABORT_ALT_M", "DEFAULT_ABORT_PITCH_DEG", "ABORT_THROTTLE_STICK"]

PARAMS = (
    ParamSpec("LAND_FLARE_ALT", 3.0, 0.0, 30.0, "m", "flare at this height above the land point"),
    ParamSpec("LAND_FLARE_SEC", 2.0, 0.0, 10.0, "s", "or this long before touchdown at the sink of the moment"),
    ParamSpec("LAND_PITCH_DEG", 0.0, -20.0, 20.0, "deg", "minimum pitch in the flare"),
    ParamSpec("LAND_DISARMDELAY", 20.0, 0.0, 127.0, "s", "disarm this long after the landing stops flying (0: never)"),
    ParamSpec("LAND_ABORT_THR", 0, 0, 1, "", "1: the throttle stick above 90 % aborts a landing", integer=True),
    ParamSpec("TECS_LAND_ARSPD", -1.0, -1.0, 30.0, "m/s", "approach airspeed (-1: between ARSPD_MIN and TRIM_ARSPD)"),
    ParamSpec("LAND_WIND_COMP", 50, 0, 100, "%", "share of the head wind added to the approach airspeed", integer=True),
    ParamSpec("TECS_LAND_SINK", 0.25, 0.0, 2.0, "m/s", "sink rate held in the flare"),
    ParamSpec("TECS_LAND_PMAX", 10.0, 0.0, 30.0, "deg", "pitch limit in the flare"),
    ParamSpec(
        "RTL_AUTOLAND",
        0,
        0,
        2,
        "",
        "RTL lands at the nearest DO_LAND_START: 1 once home at the RTL altitude, 2 at once (0: never)",
        integer=True,
    ),
)
OVERRUN_M = 200.0  # the line goes on past the land point
LINED_UP_DEG = 10.0
LINED_UP_M = 5.0
FLARE_PITCH_GAIN = 0.2  # rad/s of pitch demand per m/s of sink above TECS_LAND_SINK
IMPACT_DECEL_MPS2 = 3.5
IMPACT_HEIGHT_M = 3.0
ABORT_MARGIN_M = 2.0  # the go-around's climb ends this far below its altitude
DEFAULT_ABORT_ALT_M = 30.0
DEFAULT_ABORT_PITCH_DEG = 10.0
ABORT_THROTTLE_STICK = 0.9


class Stage(IntEnum):
    NORMAL = 0
    APPROACH = 1
    FINAL = 2
    ABORT = 3


class Landing:
    """One landing at ``land_ne``, ``land_alt_m`` above home, approached from ``start_ne`` at
    ``start_alt_m``."""

    def __init__(
        self,
        vehicle: Vehicle,
        land_ne: tuple[float, float],
        land_alt_m: float,
        start_ne: tuple[float, float],
        start_alt_m: float,
        abort_alt_m: float,
        abort_pitch_deg: float,
    ) -> None:
        self.v = vehicle
        self.land_ne, self.land_alt_m = land_ne, land_alt_m
        dn, de = land_ne[0] - start_ne[0], land_ne[1] - start_ne[1]
        self.leg_m = max(math.hypot(dn, de), 1.0)
        self.bearing_rad = math.atan2(de, dn)
        self.line = Line(start_ne[0], start_ne[1], math.degrees(self.bearing_rad), self.leg_m + OVERRUN_M)
        self.start_alt_m = max(start_alt_m, land_alt_m)
        self.slope = (self.start_alt_m - land_alt_m) / self.leg_m
        self.abort_alt_m = abort_alt_m
        self.abort_pitch_rad = math.radians(abort_pitch_deg)
        self.stage = Stage.NORMAL
        self.aborted = False  # the go-around's climb is done: the mission goes on
        self.impact = False
        self.flare_pitch_rad = 0.0
        vehicle.say(Severity.INFO, f"Landing glide slope {math.degrees(math.atan(self.slope)):.1f} degrees")

    @property
    def path(self) -> Line:
        return self.line

    @property
    def attitude_control(self) -> bool:
        """The flare flies attitude (throttle cut, the pitch demand set here)."""
        return self.stage == Stage.FINAL

    def _along(self) -> tuple[float, float]:
        """(metres along the line from the start, metres across it)."""
        nav, line = self.v.nav, self.line
        dn, de = nav.north_m - line.n0, nav.east_m - line.e0
        c, s = math.cos(self.bearing_rad), math.sin(self.bearing_rad)
        return dn * c + de * s, -dn * s + de * c

    def land_airspeed(self) -> float:
        """TECS_LAND_ARSPD raised by LAND_WIND_COMP of the head wind along the approach, never
        above the cruise airspeed (ArduPlane's ``type_slope_get_target_airspeed_cm``)."""
        p = self.v.params
        if p["TECS_LAND_ARSPD"] >= 0.0:
            base = min(max(p["TECS_LAND_ARSPD"], p["ARSPD_MIN"]), p["ARSPD_MAX"])
        else:
            base = (p["ARSPD_MIN"] + p["TRIM_ARSPD"]) / 2.0
        wn, we = self.v.nav.wind_ne_mps
        head_wind = max(-(wn * math.cos(self.bearing_rad) + we * math.sin(self.bearing_rad)), 0.0)
        return max(base, min(base + 0.01 * p["LAND_WIND_COMP"] * head_wind, p["TRIM_ARSPD"]))

    def go_around(self, alt_rel_m: float | None) -> tuple[bool, str]:
        if self.stage == Stage.ABORT:
            return False, "already going around"
        if not self.v.is_flying():
            return False, "landed: no go-around"
        if alt_rel_m is not None and alt_rel_m > 0.0:
            self.abort_alt_m = alt_rel_m
        self.stage = Stage.ABORT
        self.v.say(Severity.NOTICE, f"Landing aborted: climbing to {self.abort_alt_m:.0f} m")
        return True, "go-around"

    def update(self, now_us: int, dt: float) -> None:
        v, p, nav, d = self.v, self.v.params, self.v.nav, self.v.demands
        along, across = self._along()
        to_go = self.leg_m - along
        height = nav.alt_rel_m - self.land_alt_m
        sink = nav.vel_ned_mps[2]
        if self.stage == Stage.ABORT:
            self._climb_out(now_us, dt)
            return
        if self.stage == Stage.NORMAL:
            off = abs(math.remainder(nav.course_rad - self.bearing_rad, math.tau))
            lined_up = off < math.radians(LINED_UP_DEG) and abs(across) < LINED_UP_M
            if lined_up or along > 0.5 * self.leg_m:
                self.stage = Stage.APPROACH
        if self.stage == Stage.APPROACH and (
            height <= p["LAND_FLARE_ALT"]
            or (height <= sink * p["LAND_FLARE_SEC"] and along > 0.5 * self.leg_m)
            or to_go <= 0.0
        ):
            self.stage = Stage.FINAL
            self.flare_pitch_rad = self._pitch_clip(nav.pitch_rad)
            v.say(Severity.INFO, f"Flare {height:.1f} m, {nav.airspeed_mps:.1f} m/s, sink {sink:.1f} m/s")
        if self.stage != Stage.FINAL:
            v.fly_path(now_us, dt)
            d.alt_rel_m = self.land_alt_m + self.slope * min(max(to_go, 0.0), self.leg_m)
            d.throttle = d.pitch_min_rad = None
            if self.stage == Stage.APPROACH:
                d.airspeed_mps = self.land_airspeed()
            return
        v.fly_path(now_us, dt, speed=False)
        limit = math.radians(p["LEVEL_ROLL_LIMIT"])
        d.roll_rad = min(max(d.roll_rad, -limit), limit)
        self.flare_pitch_rad = self._pitch_clip(
            self.flare_pitch_rad + FLARE_PITCH_GAIN * (sink - p["TECS_LAND_SINK"]) * dt
        )
        d.pitch_rad, d.throttle, d.pitch_min_rad = self.flare_pitch_rad, 0.0, None
        d.alt_rel_m = self.land_alt_m
        decel = -nav.accel_mps2[0]
        if decel > IMPACT_DECEL_MPS2 and height < IMPACT_HEIGHT_M and not self.impact:
            self.impact = True
            v.say(Severity.INFO, f"Touchdown {along - self.leg_m:+.0f} m from the land point")

    def disarm_due(self, now_us: int, flying: FlyingDetector) -> bool:
        """ArduPlane's disarm_if_autoland_complete: in the flare, not flying for
        LAND_DISARMDELAY (0: never), with ARMING_REQUIRE set."""
        p, last = self.v.params, flying.last_flying_us
        delay_s = p["LAND_DISARMDELAY"]
        if self.stage != Stage.FINAL or flying.flying or last is None or delay_s <= 0.0 or not p["ARMING_REQUIRE"]:
            return False
        return (now_us - last) * 1e-6 >= delay_s

    def _pitch_clip(self, pitch_rad: float) -> float:
        p = self.v.params
        return min(max(pitch_rad, math.radians(p["LAND_PITCH_DEG"])), math.radians(p["TECS_LAND_PMAX"]))

    def _climb_out(self, now_us: int, dt: float) -> None:
        v, p, nav, d = self.v, self.v.params, self.v.nav, self.v.demands
        v.fly_path(now_us, dt)
        d.alt_rel_m = self.abort_alt_m
        d.throttle = p["TKOFF_THR_MAX"] or p["THR_MAX"]
        d.pitch_min_rad = self.abort_pitch_rad
        if nav.alt_rel_m >= self.abort_alt_m - ABORT_MARGIN_M:
            self.aborted = True
            d.throttle = d.pitch_min_rad = None
            v.say(Severity.INFO, f"Go-around done at {nav.alt_rel_m:.0f} m")
