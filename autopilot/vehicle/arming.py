"""Arming, the in-flight test, and home.

Pre-arm checks (ARMING_CHECK) name every problem in one "PreArm:" STATUSTEXT, as ArduPlane
does. With ARMING_REQUIRE = 0 the vehicle arms itself (after the same checks) once it has
initialised, a home and an attitude, as ArduPlane does; ArduPlane's 2 (no throttle pulses
while disarmed) is not offered, since the servo backends always drive a pulse. The vehicle
counts as flying at once (``is_flying``) when its airspeed is above three quarters of the stall
speed or its GPS ground speed above 5 m/s at more than 5 m over home: a daemon restarted so
resumes armed; the vehicle's filtered test (``flying``) uses it while disarmed, and a plain
disarm is refused while that test says flying. Home is the estimator's local
frame origin (the first fix that passes the GPS checks, or the restored one); while the GPS
fails them pre-arm names the check. DO_SET_HOME moves it, after the same position checks as
every commanded position.
"""

from __future__ import annotations

from autopilot.estimation.state import NavState
from autopilot.mission import position_problem
from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["PARAMS", "prearm_failures", "is_flying", "home_problem", "FORCE_MAGIC", "ThrottleRelease"]

FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: force
FLYING_GROUND_SPEED_MPS = 5.0
FLYING_ALT_M = 5.0
THROTTLE_RELEASE_ALT_M = 10.0  # ArduPlane's suppress_throttle
THROTTLE_RELEASE_SPEED_MPS = 5.0

PARAMS = (
    ParamSpec("ARMING_CHECK", 1, 0, 1, "", "run pre-arm checks", integer=True),
    ParamSpec(
        "ARMING_REQUIRE",
        1,
        0,
        1,
        "",
        "1: arm before flight (throttle at minimum while disarmed); 0: arms itself once initialised",
        integer=True,
    ),
)


def prearm_failures(nav: NavState, stale: frozenset[str], recent_faults: int) -> list[str]:
    problems = []
    if nav.home is None:
        problems.append("no GPS home")
    if not nav.attitude_ok:
        problems.append("attitude not initialised")
    if not nav.gps_ok:
        problems.append("GPS not healthy")
    if nav.gps_problem:
        problems.append(nav.gps_problem)
    if stale:
        problems.append("stale " + ",".join(sorted(stale)))
    if not nav.baro_ok and "baro" not in stale:
        problems.append("baro not healthy")
    if recent_faults:
        problems.append(f"{recent_faults} internal fault(s)")
    return problems


def is_flying(nav: NavState, params: ParamRegistry) -> bool:
    if nav.airspeed_ok and nav.airspeed_mps > 0.75 * params["AIRSPEED_STALL"]:
        return True
    return nav.gps_ok and nav.ground_speed_mps > FLYING_GROUND_SPEED_MPS and nav.alt_rel_m > FLYING_ALT_M


def home_problem(lat_deg: float, lon_deg: float, alt_m: float) -> str | None:
    problem = position_problem(lat_deg, lon_deg, alt_m)
    return f"home {problem}" if problem else None


class ThrottleRelease:
    """ArduPlane's suppress_throttle outside a takeoff: after arming, an automatic mode keeps
    the throttle at idle until the aircraft is THROTTLE_RELEASE_ALT_M from home's altitude or
    moves at THROTTLE_RELEASE_SPEED_MPS over the ground (and through the air, with a pitot);
    released, it stays released until the next arming."""

    def __init__(self) -> None:
        self.released = False

    def rearm(self) -> None:
        self.released = False

    def update(self, nav: NavState) -> None:
        if self.released:
            return
        moving = nav.gps_ok and nav.ground_speed_mps >= THROTTLE_RELEASE_SPEED_MPS
        if moving and nav.airspeed_ok:
            moving = nav.airspeed_mps >= THROTTLE_RELEASE_SPEED_MPS
        self.released = abs(nav.alt_rel_m) >= THROTTLE_RELEASE_ALT_M or moving
