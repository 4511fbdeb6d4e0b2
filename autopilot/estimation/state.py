"""The navigation state every filter of the estimator writes and the vehicle reads."""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.estimation.geodesy import LocalFrame
from hal.atmosphere import GRAVITY_MPS2, P0_PA

__all__ = ["NavState"]


@dataclass(slots=True)
class NavState:
    t_us: int = 0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    rates_rads: tuple[float, float, float] = (0.0, 0.0, 0.0)
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    airspeed_mps: float = 0.0
    wind_ne_mps: tuple[float, float] = (0.0, 0.0)
    wind_learnt_s: float = 0.0  # how long the wind estimate has been learning
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_msl_m: float = 0.0
    home: LocalFrame | None = None
    attitude_ok: bool = False
    gps_ok: bool = False
    gps_glitch: bool = False
    dead_reckoning: bool = False
    airspeed_ok: bool = True
    baro_ok: bool = False  # a baro sample passed every gate lately (air_data.BARO_TIMEOUT_S)
    baro_glitch: bool = False  # baro samples refused lately
    last_gps_us: int = -(10**12)
    last_imu_us: int = -(10**12)
    last_baro_us: int = -(10**12)
    last_airspeed_us: int = -(10**12)
    gps_fix_type: int = 0
    gps_num_sats: int = 0
    gps_problem: str = "GPS: no fix"  # the failing GPS check ("" when the fixes pass them)
    accel_mps2: tuple[float, float, float] = (0.0, 0.0, -GRAVITY_MPS2)
    pressure_pa: float = P0_PA
    temp_c: float = 15.0
    mag_gauss: tuple[float, float, float] | None = None

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def course_rad(self) -> float:
        vn, ve, _ = self.vel_ned_mps
        return math.atan2(ve, vn) if vn * vn + ve * ve > 0.25 else self.yaw_rad

    @property
    def alt_rel_m(self) -> float:
        return -self.down_m
