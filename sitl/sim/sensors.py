"""Sensor models: what the MNAV100CA (and the CHR-6d variant) would report for a truth state.

Theory of operation
-------------------
Each model takes the JSBSim truth (SI, body FRD) and returns engineering values, which the
bus then quantises through the real MNAV codec. Noise is white Gaussian per sample plus a
constant bias per run drawn from the seed; GPS position adds a first-order Gauss-Markov
wander. GPS is sampled at 4 Hz and reported ``gps_latency_s`` late (a ring of past truth).
With ``noise=False`` every value equals the truth exactly (before quantisation).
The magnetometer sees a fixed Earth field (NED, Gauss) rotated into the body.
The figures below are typical of the sensor class (MEMS gyros of the MNAV/CHR-6d era,
u-blox 6 GPS); the device notes (docs/devices.md) give no noise figures, so they are parameters, not facts.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hal.atmosphere import pressure_altitude_m
from sitl.sim.jsbsim_model import Truth

__all__ = ["SensorConfig", "ImuReading", "GpsReading", "SensorSuite"]


@dataclass(frozen=True)
class SensorConfig:
    noise: bool = True
    gyro_noise_rads: float = math.radians(0.05)
    gyro_bias_rads: float = math.radians(0.3)
    accel_noise_mps2: float = 0.03
    accel_bias_mps2: float = 0.05
    mag_noise_gauss: float = 0.002
    baro_noise_m: float = 0.25
    pitot_noise_mps: float = 0.15
    gps_rate_hz: float = 4.0
    gps_latency_s: float = 0.1
    gps_pos_wander_m: float = 1.0
    gps_wander_tau_s: float = 60.0
    gps_pos_noise_m: float = 0.3
    gps_vel_noise_mps: float = 0.08
    gps_alt_noise_m: float = 0.8
    earth_field_ned_gauss: tuple[float, float, float] = (0.27, 0.02, 0.30)
    ahrs_noise_rad: float = math.radians(0.3)


class ImuReading(NamedTuple):
    t_s: float
    accel_mps2: tuple[float, float, float]
    gyro_rads: tuple[float, float, float]
    mag_gauss: tuple[float, float, float]
    temp_c: tuple[float, float, float]
    pressure_alt_m: float
    airspeed_mps: float
    ahrs_roll_rad: float
    ahrs_pitch_rad: float


class GpsReading(NamedTuple):
    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_mps: tuple[float, float, float]
    tow_ms: int


def body_from_ned(roll: float, pitch: float, yaw: float, n: float, e: float, d: float) -> tuple[float, float, float]:
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    x = cp * cy * n + cp * sy * e - sp * d
    y = (sr * sp * cy - cr * sy) * n + (sr * sp * sy + cr * cy) * e + sr * cp * d
    z = (cr * sp * cy + sr * sy) * n + (cr * sp * sy - sr * cy) * e + cr * cp * d
    return x, y, z


class SensorSuite:
    """Stateful sensor models for one run (biases, GPS wander, latency buffer)."""

    def __init__(
        self, config: SensorConfig = SensorConfig(), seed: int = 0, gps_week_start_ms: int = 345_600_000
    ) -> None:
        self.cfg = config
        self.rng = random.Random(seed)
        self._normals = np.random.default_rng(seed)
        self._pool: list[float] = []
        g = self.rng.gauss
        on = 1.0 if config.noise else 0.0
        self.gyro_bias = tuple(on * g(0, config.gyro_bias_rads) for _ in range(3))
        self.accel_bias = tuple(on * g(0, config.accel_bias_mps2) for _ in range(3))
        self.wander = [0.0, 0.0]
        self.history: deque[Truth] = deque(maxlen=256)
        self.next_gps_s = 0.0
        self.tow0_ms = gps_week_start_ms
        self.m_per_deg_lat = 111_320.0

    def _n(self, sigma: float) -> float:
        """A zero-mean Gaussian sample (see ``_standard_normals``)."""
        return sigma * self._standard_normals(1)[0]

    def _standard_normals(self, k: int) -> list[float]:
        """k standard normal samples (zeros with noise off), from a seeded pool refilled 4096 at a
        time: numpy draws the arrays; one Python gauss() per sample costs more than a frame."""
        if not self.cfg.noise:
            return [0.0] * k
        pool = self._pool
        if len(pool) < k:
            pool = self._pool = self._normals.standard_normal(4096).tolist()
        drawn = pool[-k:]
        del pool[-k:]
        return drawn

    def imu(self, t: Truth) -> ImuReading:
        c = self.cfg
        mn, me, md = c.earth_field_ned_gauss
        mx, my, mz = body_from_ned(t.roll_rad, t.pitch_rad, t.yaw_rad, mn, me, md)
        temp = t.temperature_k - 273.15
        ax, ay, az = t.specific_force_mps2
        gx, gy, gz = t.rates_rads
        bax, bay, baz = self.accel_bias
        bgx, bgy, bgz = self.gyro_bias
        n = self._standard_normals(13)
        sa, sg, sm = c.accel_noise_mps2, c.gyro_noise_rads, c.mag_noise_gauss
        return ImuReading(
            t.t_s,
            (ax + bax + sa * n[0], ay + bay + sa * n[1], az + baz + sa * n[2]),
            (gx + bgx + sg * n[3], gy + bgy + sg * n[4], gz + bgz + sg * n[5]),
            (mx + sm * n[6], my + sm * n[7], mz + sm * n[8]),
            (temp, temp, temp),
            pressure_altitude_m(t.pressure_pa) + c.baro_noise_m * n[9],
            max(0.0, t.eas_mps + c.pitot_noise_mps * n[10]),
            t.roll_rad + c.ahrs_noise_rad * n[11],
            t.pitch_rad + c.ahrs_noise_rad * n[12],
        )

    def gps(self, t: Truth) -> GpsReading | None:
        """A fix when one is due (4 Hz), describing the truth ``gps_latency_s`` ago."""
        self.history.append(t)
        if t.t_s + 1e-9 < self.next_gps_s:
            return None
        self.next_gps_s += 1.0 / self.cfg.gps_rate_hz
        c = self.cfg
        target = t.t_s - c.gps_latency_s + 1e-9
        past = self.history[0]
        for h in reversed(self.history):
            if h.t_s <= target:
                past = h
                break
        if c.noise:
            decay = math.exp(-1.0 / (c.gps_rate_hz * c.gps_wander_tau_s))
            scale = c.gps_pos_wander_m * math.sqrt(1 - decay * decay)
            self.wander = [decay * w + self._n(scale) for w in self.wander]
        dn = self.wander[0] + self._n(c.gps_pos_noise_m)
        de = self.wander[1] + self._n(c.gps_pos_noise_m)
        lat = past.lat_deg + dn / self.m_per_deg_lat
        lon = past.lon_deg + de / (self.m_per_deg_lat * math.cos(math.radians(past.lat_deg)))
        return GpsReading(
            t_s=t.t_s,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=past.alt_msl_m + self._n(c.gps_alt_noise_m),
            vel_ned_mps=tuple(v + self._n(c.gps_vel_noise_mps) for v in past.vel_ned_mps),
            tow_ms=self.tow0_ms + int(round(past.t_s * 1000.0)),
        )
