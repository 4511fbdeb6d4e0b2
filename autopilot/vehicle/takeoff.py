"""A takeoff, as ArduPlane's (``takeoff.cpp``, ``verify_takeoff``): AUTO's NAV_TAKEOFF and
the TAKEOFF mode fly one :class:`Takeoff` each.

Theory of operation
-------------------
**Waiting for the launch** the throttle is held at idle (0), the wings level and the pitch
demand at the takeoff pitch; the control task flies attitude, so TECS winds nothing up on
the hand. The launch check is ArduPlane's ``auto_takeoff_check``, run each navigate cycle:
disarmed, or a gap of more than 200 ms since the last check, starts it again; without a GPS
fix it waits. With TKOFF_THR_MINACC set, the forward acceleration (the IMU's body-x specific
force less gravity's part, low-passed over ACCEL_TAU_S) must reach it; then, after
TKOFF_THR_DELAY, the attitude must be sane — pitch inside (-30, 45) degrees, roll within 30 —
or it is a "Bad launch" and the check starts again; and the ground speed must reach
TKOFF_THR_MINSPD (0: none), within 0.1 s after the delay, or it is a "Timeout" and the check
starts again. With TKOFF_THR_MINACC and TKOFF_THR_MINSPD both 0 the launch is detected at
once (a runway or a hand that lets the motor start). An aircraft that already flies — flying
for at least max(TKOFF_THR_DELAY + 2 s, 5 s), more than 5 m above home, pitch within 30
degrees, ground speed at least 5 m/s — is taken as launched (a restart or a mode change in
the air).

**The climb**: full takeoff throttle (TKOFF_THR_MAX, 0: THR_MAX) for TKOFF_THR_MAX_T after
the trigger, then TECS's throttle; TECS's pitch demand never below the takeoff pitch;
the wings level until the course is held, once the GPS ground speed has been above 5 m/s for
2 s (the course of that moment, flown as a line by the guidance law); the roll within
LEVEL_ROLL_LIMIT below TKOFF_LVL_ALT, the limit then growing linearly to NAV_BANK_MAX at
min(3 TKOFF_LVL_ALT, the takeoff altitude). **Level-off**: above 10 m, once the climb would
reach the takeoff altitude within TKOFF_PLIM_SEC, the pitch floor shrinks linearly to 0 at
the altitude. The takeoff is **done** above its altitude, or once a level-off has lasted
TKOFF_PLIM_SEC; it has **failed** when, TKOFF_TIMEOUT (0: never) after the trigger, the
ground speed has stayed below 4 m/s that long: the vehicle disarms.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from autopilot.guidance.paths import Line
from autopilot.params import ParamSpec
from autopilot.vehicle.modes.base import Severity
from hal.atmosphere import GRAVITY_MPS2

if TYPE_CHECKING:
    from autopilot.vehicle.core import Vehicle

__all__ = ["PARAMS", "Takeoff", "DEFAULT_PITCH_DEG"]

PARAMS = (
    ParamSpec("TKOFF_THR_MINSPD", 0.0, 0.0, 30.0, "m/s", "GPS ground speed before the takeoff throttle (0: none)"),
    ParamSpec("TKOFF_THR_MINACC", 0.0, 0.0, 30.0, "m/s^2", "forward acceleration that detects a launch (0: none)"),
    ParamSpec("TKOFF_THR_DELAY", 0.2, 0.0, 12.7, "s", "wait after the acceleration before the throttle"),
    ParamSpec("TKOFF_THR_MAX", 0.0, 0.0, 1.0, "", "takeoff throttle (0: THR_MAX)"),
    ParamSpec("TKOFF_THR_MAX_T", 4.0, 0.0, 10.0, "s", "full takeoff throttle this long after the launch"),
    ParamSpec("TKOFF_TIMEOUT", 0.0, 0.0, 120.0, "s", "disarm if still below 4 m/s this long after launch (0: off)"),
    ParamSpec("TKOFF_PLIM_SEC", 2.0, 0.0, 10.0, "s", "level off this long before the takeoff altitude"),
    ParamSpec("TKOFF_LVL_ALT", 10.0, 0.0, 50.0, "m", "below this height the roll stays within LEVEL_ROLL_LIMIT"),
    ParamSpec("LEVEL_ROLL_LIMIT", 5.0, 0.0, 45.0, "deg", "roll limit near the ground (takeoff and flare)"),
)
DEFAULT_PITCH_DEG = 4.0  # a NAV_TAKEOFF pitch of 0 or less
ACCEL_TAU_S = 0.3
STALE_CHECK_US = 200_000
TRIGGER_GRACE_US = 100_000
BAD_PITCH_DEG = (-30.0, 45.0)
BAD_ROLL_DEG = 30.0
COURSE_SPEED_MPS = 5.0
COURSE_HOLD_S = 2.0
AIRBORNE_ALT_M = 5.0
AIRBORNE_SPEED_MPS = 5.0
AIRBORNE_PITCH_DEG = 30.0
AIRBORNE_MIN_S = 5.0
LEVEL_OFF_MIN_ALT_M = 10.0
TIMEOUT_SPEED_MPS = 4.0
LINE_LENGTH_M = 100_000.0


class Takeoff:
    """One takeoff to ``alt_rel_m`` above home at a pitch of at least ``pitch_deg``."""

    def __init__(self, vehicle: Vehicle, alt_rel_m: float, pitch_deg: float) -> None:
        self.v = vehicle
        self.alt_rel_m = alt_rel_m
        self.pitch_min_rad = math.radians(pitch_deg if pitch_deg > 0.0 else DEFAULT_PITCH_DEG)
        self.launched = False
        self.done = False
        self.failed = False
        self.path: Line | None = None  # the held course, once held
        self.triggered_us: int | None = None
        self._gate_us: int | None = None
        self._last_check_us: int | None = None
        self._vx_dot = 0.0
        self._flying_since_us: int | None = None
        self._moving_since_us: int | None = None
        self._slow_since_us: int | None = None
        self._level_off_us: int | None = None
        self._level_off_from_m = 0.0

    # --- before the launch ----------------------------------------------------------------------
    def _restart_check(self) -> None:
        self._gate_us = None
        self._vx_dot = 0.0

    def _looks_airborne(self, now_us: int) -> bool:
        v, nav = self.v, self.v.nav
        if not v.is_flying():
            self._flying_since_us = None
            return False
        if self._flying_since_us is None:
            self._flying_since_us = now_us
        need_s = max(v.params["TKOFF_THR_DELAY"] + 2.0, AIRBORNE_MIN_S)
        return (
            (now_us - self._flying_since_us) * 1e-6 >= need_s
            and nav.alt_rel_m > AIRBORNE_ALT_M
            and abs(nav.pitch_rad) < math.radians(AIRBORNE_PITCH_DEG)
            and nav.ground_speed_mps >= AIRBORNE_SPEED_MPS
        )

    def launch_check(self, now_us: int, dt: float) -> bool:
        """ArduPlane's ``auto_takeoff_check`` (see the module); True once launched."""
        v, p, nav = self.v, self.v.params, self.v.nav
        if not v.armed:
            self._restart_check()
            self._last_check_us = None
            return False
        if self._last_check_us is not None and now_us - self._last_check_us > STALE_CHECK_US:
            self._restart_check()
        self._last_check_us = now_us
        if self._looks_airborne(now_us):
            v.say(Severity.INFO, f"Takeoff: flying at {nav.alt_rel_m:.0f} m, climbing")
            return self._trigger(now_us)
        if not nav.gps_ok:
            return False
        self._vx_dot += min(dt / ACCEL_TAU_S, 1.0) * (
            nav.accel_mps2[0] - GRAVITY_MPS2 * math.sin(nav.pitch_rad) - self._vx_dot
        )
        min_acc, delay_s = p["TKOFF_THR_MINACC"], p["TKOFF_THR_DELAY"]
        if self._gate_us is None:
            if min_acc > 0.0 and self._vx_dot < min_acc:
                return False
            self._gate_us = now_us
            if min_acc > 0.0:
                v.say(Severity.INFO, f"Armed {v.mode.name}, xaccel = {self._vx_dot:.1f} m/s/s, waiting {delay_s:.1f} s")
        waited_us = now_us - self._gate_us
        if waited_us <= delay_s * 1e6:
            return False
        lo, hi = BAD_PITCH_DEG
        if not (
            math.radians(lo) < nav.pitch_rad < math.radians(hi) and abs(nav.roll_rad) <= math.radians(BAD_ROLL_DEG)
        ):
            v.say(Severity.WARNING, f"Bad launch {v.mode.name}")
            self._restart_check()
            return False
        min_speed = p["TKOFF_THR_MINSPD"]
        if min_speed <= 0.0 or nav.ground_speed_mps >= min_speed:
            v.say(Severity.INFO, f"Triggered {v.mode.name}. GPS speed = {nav.ground_speed_mps:.1f}")
            return self._trigger(now_us)
        if waited_us > delay_s * 1e6 + TRIGGER_GRACE_US:
            v.say(Severity.WARNING, f"Timeout {v.mode.name}")
            self._restart_check()
        return False

    def _trigger(self, now_us: int) -> bool:
        self.launched = True
        self.triggered_us = now_us
        return True

    # --- each cycle --------------------------------------------------------------------------
    def update(self, now_us: int, dt: float) -> None:
        """Fly this cycle of the takeoff: set the vehicle's demands."""
        v, p, nav, d = self.v, self.v.params, self.v.nav, self.v.demands
        if not self.launched and not self.launch_check(now_us, dt):
            d.roll_rad, d.pitch_rad, d.throttle = 0.0, self.pitch_min_rad, 0.0
            d.pitch_min_rad = None
            d.alt_rel_m = self.alt_rel_m
            return
        self._hold_course(now_us)
        if self.path is not None:
            v.fly_path(now_us, dt)
        else:
            d.roll_rad, d.throttle, d.airspeed_mps = 0.0, None, v.airspeed_target
        limit = self.roll_limit_rad()
        d.roll_rad = min(max(d.roll_rad, -limit), limit)
        d.alt_rel_m = self.alt_rel_m
        d.pitch_min_rad = self._pitch_floor(now_us)
        assert self.triggered_us is not None
        if (now_us - self.triggered_us) * 1e-6 < p["TKOFF_THR_MAX_T"]:
            d.throttle = p["TKOFF_THR_MAX"] or p["THR_MAX"]
        else:
            d.throttle = None
        self._check_timeout(now_us)
        if nav.alt_rel_m > self.alt_rel_m and not self.done:
            self.done = True
            v.say(Severity.INFO, f"Takeoff complete at {nav.alt_rel_m:.1f} m")

    def _hold_course(self, now_us: int) -> None:
        nav = self.v.nav
        if self.path is not None:
            return
        if not (nav.gps_ok and nav.ground_speed_mps > COURSE_SPEED_MPS):
            self._moving_since_us = None
            return
        if self._moving_since_us is None:
            self._moving_since_us = now_us
        if (now_us - self._moving_since_us) * 1e-6 >= COURSE_HOLD_S:
            course_deg = math.degrees(nav.course_rad) % 360.0
            self.path = Line(nav.north_m, nav.east_m, course_deg, LINE_LENGTH_M)
            self.v.say(Severity.INFO, f"Holding course {course_deg:.0f} at {nav.ground_speed_mps:.1f} m/s")
            self.v.drop_follower()

    def roll_limit_rad(self) -> float:
        """LEVEL_ROLL_LIMIT below TKOFF_LVL_ALT, growing to NAV_BANK_MAX at min(3 TKOFF_LVL_ALT,
        the takeoff altitude)."""
        p, alt = self.v.params, self.v.nav.alt_rel_m
        level, full = math.radians(p["LEVEL_ROLL_LIMIT"]), math.radians(p["NAV_BANK_MAX"])
        lo = p["TKOFF_LVL_ALT"]
        hi = min(3.0 * lo, self.alt_rel_m)
        if alt <= lo or hi <= lo:
            return level if alt <= lo else full
        return level + (full - level) * min((alt - lo) / (hi - lo), 1.0)

    def _pitch_floor(self, now_us: int) -> float:
        p, nav = self.v.params, self.v.nav
        left = self.alt_rel_m - nav.alt_rel_m
        climb = -nav.vel_ned_mps[2]
        if self._level_off_us is None:
            if nav.alt_rel_m >= LEVEL_OFF_MIN_ALT_M and climb > 0.0 and left <= climb * p["TKOFF_PLIM_SEC"]:
                self._level_off_us = now_us
                self._level_off_from_m = max(left, 1e-3)
                self.v.say(Severity.INFO, f"Takeoff level-off starting at {nav.alt_rel_m:.1f} m")
            else:
                return self.pitch_min_rad
        if (now_us - self._level_off_us) * 1e-6 > p["TKOFF_PLIM_SEC"] and not self.done:
            self.done = True
            self.v.say(Severity.INFO, f"Takeoff complete at {nav.alt_rel_m:.1f} m (level-off)")
        return self.pitch_min_rad * min(max(left / self._level_off_from_m, 0.0), 1.0)

    def _check_timeout(self, now_us: int) -> None:
        v, timeout_s = self.v, self.v.params["TKOFF_TIMEOUT"]
        if timeout_s <= 0.0 or self.failed:
            return
        if v.nav.ground_speed_mps >= TIMEOUT_SPEED_MPS:
            self._slow_since_us = None
            return
        if self._slow_since_us is None:
            self._slow_since_us = now_us
        if (now_us - self._slow_since_us) * 1e-6 >= timeout_s:
            self.failed = True
            v.say(Severity.CRITICAL, f"Takeoff timeout at {v.nav.ground_speed_mps:.1f} m/s")
            v.disarm(force=True)
