"""The kinematic proving ground: docs/law.md, section 1, with wind and a roll lag.

    north' = V cos(psi) + w_n     east' = V sin(psi) + w_e     psi' = g tan(phi) / V
    phi'   = (phi_cmd - phi) / tau_roll   (tau_roll = 0: phi = phi_cmd)
    V'     = (V_cmd - V) / tau_speed      (V_cmd: cruise, or what the law asks for)

Bank is limited to +-phi_max, airspeed to [v_min, v_max]. Fixed step, explicit Euler, an
optional seeded gust process (first-order Gauss-Markov on each wind component). ``fly``
runs one law on one path and returns the trajectory plus the benchmark's figures.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field

from autopilot.guidance import GuidanceState, PathFollower
from autopilot.guidance.common import GRAVITY_MPS2
from autopilot.guidance.paths import Path
from sitl.sim.path_distance import cross_track

__all__ = ["KinematicConfig", "FlightResult", "fly"]


@dataclass(frozen=True)
class KinematicConfig:
    airspeed_mps: float = 17.0
    bank_max_deg: float = 17.0
    roll_tau_s: float = 0.2
    wind_north_mps: float = 0.0
    wind_east_mps: float = 0.0
    gust_sigma_mps: float = 0.0
    gust_tau_s: float = 5.0
    airspeed_min_mps: float = 11.0
    airspeed_max_mps: float = 25.0
    airspeed_tau_s: float = 2.0
    dt_s: float = 0.01
    seed: int = 0


@dataclass
class FlightResult:
    t_s: list[float] = field(default_factory=list)
    north_m: list[float] = field(default_factory=list)
    east_m: list[float] = field(default_factory=list)
    heading_rad: list[float] = field(default_factory=list)
    bank_rad: list[float] = field(default_factory=list)
    xtrack_m: list[float] = field(default_factory=list)
    bank_cmd_rad: list[float] = field(default_factory=list)
    course_rate_cmd_rps: list[float] = field(default_factory=list)
    law_calls: int = 0
    law_call_us: list[float] = field(default_factory=list)
    path_end_s: float | None = None  # when the nearest point reached the end of an open path


def fly(
    law: str,
    path: Path,
    start: tuple[float, float, float],
    duration_s: float,
    config: KinematicConfig = KinematicConfig(),
    gains=None,
    record_every: int = 10,
    time_calls: bool = False,
) -> FlightResult:
    """Fly ``law`` on ``path`` from start (north_m, east_m, heading_rad)."""
    rng = random.Random(config.seed)
    follower = PathFollower(law, path, gains)
    bank_max = math.radians(config.bank_max_deg)
    north, east, psi = start
    phi, airspeed = 0.0, config.airspeed_mps
    gust_n = gust_e = 0.0
    dt = config.dt_s
    steps = int(round(duration_s / dt))
    res = FlightResult()
    decay = math.exp(-dt / config.gust_tau_s)
    gust_scale = config.gust_sigma_mps * math.sqrt(1.0 - decay * decay)
    for k in range(steps + 1):
        wn, we = config.wind_north_mps + gust_n, config.wind_east_mps + gust_e
        vn, ve = airspeed * math.cos(psi) + wn, airspeed * math.sin(psi) + we
        state = GuidanceState(
            north,
            east,
            math.atan2(ve, vn),
            math.hypot(vn, ve),
            psi,
            airspeed,
            config.wind_north_mps,
            config.wind_east_mps,
            config.airspeed_mps,
            config.airspeed_min_mps,
        )
        if time_calls:
            t0 = time.perf_counter()
            out = follower.step(state, dt)
            spent = time.perf_counter() - t0
            res.law_call_us.append(spent * 1e6)  # every call: a stride would alias the law's periodic work
        else:
            out = follower.step(state, dt)
        res.law_calls += 1
        if k % record_every == 0:
            res.t_s.append(k * dt)
            res.north_m.append(north)
            res.east_m.append(east)
            res.heading_rad.append(psi)
            res.bank_rad.append(phi)
            res.bank_cmd_rad.append(out.bank_rad)
            res.course_rate_cmd_rps.append(out.course_rate_rps)
        bank_cmd = max(-bank_max, min(bank_max, out.bank_rad))
        if config.roll_tau_s > 0:
            phi += (bank_cmd - phi) * min(dt / config.roll_tau_s, 1.0)
        else:
            phi = bank_cmd
        target = config.airspeed_mps  # the cruise airspeed, or what the law asks within the envelope
        if not math.isnan(out.airspeed_ref_mps):
            target = min(max(out.airspeed_ref_mps, config.airspeed_min_mps), config.airspeed_max_mps)
        airspeed += (target - airspeed) * dt / config.airspeed_tau_s
        north += vn * dt
        east += ve * dt
        psi = math.remainder(psi + GRAVITY_MPS2 * math.tan(phi) / airspeed * dt, math.tau)
        if gust_scale > 0:
            gust_n = decay * gust_n + gust_scale * rng.gauss(0.0, 1.0)
            gust_e = decay * gust_e + gust_scale * rng.gauss(0.0, 1.0)
    res.xtrack_m, nearest = cross_track(path, res.north_m, res.east_m)
    res.path_end_s = next((t for t, p in zip(res.t_s, nearest, strict=True) if path.at_end(p)), None)
    return res
