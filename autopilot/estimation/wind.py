"""Wind: ground velocity less air velocity, low-passed, learnt while the pitot is healthy.

The air velocity is the true airspeed along the heading, levelled by the pitch. The estimate
moves toward each sample with the time constant WIND_TAU_S (long against a gust, short against
a change of heading), and only above WIND_MIN_TAS_MPS and with GPS, where the difference means
something. Dead reckoning and the guidance laws' wind terms read it, and the pitot's health
check once it has learnt for WIND_SETTLED_S (``NavState.wind_learnt_s``).
"""

from __future__ import annotations

import math

from autopilot.estimation.state import NavState

__all__ = ["learn_wind", "WIND_SETTLED_S"]

WIND_MIN_TAS_MPS = 5.0  # the wind is learnt only above this airspeed
WIND_TAU_S = 10.0  # time constant of the wind estimate
WIND_SETTLED_S = 2.0 * WIND_TAU_S  # learnt this long, it holds all but 14 % of a steady wind


def learn_wind(s: NavState, tas_mps: float, dt: float, vel_ned: tuple[float, float, float]) -> None:
    if not (s.gps_ok and tas_mps > WIND_MIN_TAS_MPS):
        return
    vn, ve, _ = vel_ned
    cp = math.cos(s.pitch_rad)
    wn = vn - tas_mps * cp * math.cos(s.yaw_rad)
    we = ve - tas_mps * cp * math.sin(s.yaw_rad)
    k = dt / WIND_TAU_S
    s.wind_learnt_s += dt
    s.wind_ne_mps = (s.wind_ne_mps[0] + k * (wn - s.wind_ne_mps[0]), s.wind_ne_mps[1] + k * (we - s.wind_ne_mps[1]))
