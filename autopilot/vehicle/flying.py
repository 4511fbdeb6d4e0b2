"""Is the aircraft flying? ArduPlane's ``is_flying.cpp``, at 5 Hz.

Armed, a sample counts as flying when the airspeed is at least 0.75 ARSPD_MIN or the GPS
ground speed at least 1.5 m/s, unless the landing reports an impact (``landing``: the belly
on the ground in the flare); disarmed, when the instantaneous
test (``arming.is_flying``) says so. The samples are low-passed into a probability (0.85 old,
0.15 new); the aircraft is flying while it is at least 0.1 armed, 0.9 disarmed.
``last_flying_us`` is the last time it was (the landing's auto-disarm counts from there).
"""

from __future__ import annotations

from autopilot.estimation.state import NavState
from autopilot.params import ParamRegistry
from autopilot.vehicle import arming

__all__ = ["FlyingDetector"]

PERIOD_US = 200_000
ARMED_AIRSPEED_SHARE = 0.75  # of ARSPD_MIN
ARMED_GROUND_SPEED_MPS = 1.5
KEEP = 0.85
ARMED_THRESHOLD, DISARMED_THRESHOLD = 0.1, 0.9


class FlyingDetector:
    def __init__(self) -> None:
        self.probability = 0.0
        self.flying = False
        self.last_flying_us: int | None = None
        self._last_us: int | None = None

    def update(self, now_us: int, nav: NavState, params: ParamRegistry, armed: bool, impact: bool) -> None:
        if self._last_us is not None and now_us - self._last_us < PERIOD_US:
            return
        self._last_us = now_us
        if armed:
            moving = (nav.airspeed_ok and nav.airspeed_mps >= ARMED_AIRSPEED_SHARE * params["ARSPD_MIN"]) or (
                nav.gps_ok and nav.ground_speed_mps >= ARMED_GROUND_SPEED_MPS
            )
            moving = moving and not impact
        else:
            moving = arming.is_flying(nav, params)
        self.probability = KEEP * self.probability + (1.0 - KEEP) * float(moving)
        self.flying = self.probability >= (ARMED_THRESHOLD if armed else DISARMED_THRESHOLD)
        if self.flying:
            self.last_flying_us = now_us

    def start_flying(self, now_us: int) -> None:
        """Taken as flying from now (a daemon resumed in the air)."""
        self.probability, self.flying, self.last_flying_us = 1.0, True, now_us
