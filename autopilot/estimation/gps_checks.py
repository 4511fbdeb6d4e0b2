"""GPS checks: whether the fixes are good enough to become home, the local frame's origin.

Theory of operation
-------------------
As ArduPilot's EKF (its GPS checks, EK3_GPS_CHECK) the origin and home wait for a fix that
passes the checks and keeps passing them for SETTLE_S: a 3-D fix, at least AHRS_GPS_MINSATS
satellites, a horizontal accuracy within 5 m times EK3_CHECK_SCALE. A first fix from 4
satellites at 80 m is never home; a fix that fails starts the settling again. ``problem``
names the failing check, or how long the fix has settled; pre-arm reports it and refuses.
A receiver that does not report its satellites (255) or its accuracy (NaN), as the MNAV's
does not, is checked on what it reports. An aircraft already flying (a fix moving faster than
MOVING_MPS) does not wait to settle (ArduPilot's EKF aligns a plane in flight at once, so it
is not left without navigation); the other checks stand.
"""

from __future__ import annotations

import math

from autopilot.params import ParamRegistry, ParamSpec
from hal.contracts import GnssSample

__all__ = ["GpsChecks", "PARAMS", "SETTLE_S", "H_ACC_LIMIT_M"]

SETTLE_S = 10.0  # ArduPilot's EKF wants its GPS checks passing this long
H_ACC_LIMIT_M = 5.0  # ArduPilot's horizontal accuracy limit at EK3_CHECK_SCALE 100 %
MOVING_MPS = 5.0
SATS_UNKNOWN = 255

PARAMS = (
    ParamSpec("AHRS_GPS_MINSATS", 6, 0, 10, "", "satellites a fix needs to set home and pass pre-arm", integer=True),
    ParamSpec("EK3_CHECK_SCALE", 100.0, 50.0, 200.0, "%", "scales the GPS accuracy limit (5 m horizontal)"),
)


class GpsChecks:
    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.passing_since_us: int | None = None
        self.problem = "GPS: no fix"

    def _failing(self, g: GnssSample) -> str:
        if g.fix_type < 3:
            return "GPS: no 3-D fix"
        need = int(self.p["AHRS_GPS_MINSATS"])
        if g.num_sats != SATS_UNKNOWN and g.num_sats < need:
            return f"GPS: {g.num_sats} satellites (need {need})"
        limit = H_ACC_LIMIT_M * self.p["EK3_CHECK_SCALE"] / 100.0
        if math.isfinite(g.h_acc_m) and g.h_acc_m > limit:
            return f"GPS: accuracy {g.h_acc_m:.1f} m (need {limit:.1f})"
        return ""

    def update(self, g: GnssSample) -> None:
        """Check one fix (the estimator has refused a non-finite one already)."""
        failing = self._failing(g)
        if failing:
            self.passing_since_us, self.problem = None, failing
            return
        if self.passing_since_us is None:
            self.passing_since_us = g.t_us
        held_s = (g.t_us - self.passing_since_us) * 1e-6
        moving = math.hypot(g.vel_ned_mps[0], g.vel_ned_mps[1]) > MOVING_MPS
        self.problem = "" if held_s >= SETTLE_S or moving else f"GPS: settling ({held_s:.0f} of {SETTLE_S:.0f} s)"
