"""NPFG, the nonlinear path-following guidance PX4 flies (Stastny & Siegwart, IROS 2019).

Theory of operation
-------------------
From the nearest path point with unit tangent T and unit normal N toward the path:
  * track-error bound e_b = Vg * T_c with T_c = period * damping (for Vg > 1 m/s);
  * normalised error e_n = min(|e_d| / e_b, 1), look-ahead angle theta = pi/2 (1 - e_n)^2;
  * bearing b = N cos(theta) + T sin(theta): straight at the path when far, along it on it.
Wind is handled in the air frame. With airspeed V and wind w split along b and across it,
the bearing is feasible while the cross component is below V (and, when |w| > V, only
with a tailwind component). A smooth feasibility factor in [0, 1] blends the air-velocity
reference from "crab so the ground velocity lies along b" to "point into the wind", so the
demand degrades gracefully instead of jumping when the wind approaches or exceeds the
airspeed. A minimum forward ground speed (NPFG_GSP_MIN) is kept by raising the airspeed
reference, up to NPFG_ASP_MAX; that reference is an output for the speed controller.
The lateral acceleration is a = k_p V sin(eta) (|eta| capped at 90 degrees), k_p =
4 pi damping / period, eta the angle from the air velocity to its reference, plus the
curvature feed-forward kappa Vg^2 weighted by on-track proximity and feasibility.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.guidance.common import (
    GRAVITY_MPS2,
    GuidanceOutput,
    GuidanceState,
    path_errors,
    wrap_pi,
)
from autopilot.guidance.paths import Path
from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["NpfgGains", "NpfgMemory", "PARAMS", "guide", "start", "bearing_feasibility"]

PARAMS = (
    ParamSpec("NPFG_PERIOD", 10.0, 1.0, 100.0, "s", "NPFG period"),
    ParamSpec("NPFG_DAMPING", 0.7071, 0.1, 1.0, "", "NPFG damping ratio"),
    ParamSpec("NPFG_GSP_MIN", 3.0, 0.0, 10.0, "m/s", "minimum forward ground speed"),
    ParamSpec("NPFG_ASP_MAX", 24.0, 10.0, 30.0, "m/s", "airspeed NPFG may ask for"),
)

_FEAS_BUFFER_MPS = 1.5


@dataclass(frozen=True, slots=True)
class NpfgGains:
    period_s: float
    damping: float
    min_ground_speed_mps: float
    airspeed_max_mps: float
    bank_max_rad: float

    @classmethod
    def from_params(cls, p: ParamRegistry) -> NpfgGains:
        return cls(
            p["NPFG_PERIOD"], p["NPFG_DAMPING"], p["NPFG_GSP_MIN"], p["NPFG_ASP_MAX"], math.radians(p["NAV_BANK_MAX"])
        )


@dataclass(frozen=True, slots=True)
class NpfgMemory:
    t_hint: float


def start(state: GuidanceState, path: Path, g: NpfgGains) -> NpfgMemory:
    """The nearest path point (the published law tracks it from there)."""
    return NpfgMemory(path.nearest(state.north_m, state.east_m))


def bearing_feasibility(wind_cross: float, wind_along: float, airspeed: float) -> float:
    """1 when a ground track along the bearing can be held, falling smoothly to 0."""
    wind_speed = math.hypot(wind_cross, wind_along)
    if wind_speed <= 1e-6:
        return 1.0
    cross = abs(wind_cross) if wind_along >= 0.0 or wind_speed < airspeed else wind_speed
    margin = airspeed - cross
    if margin >= _FEAS_BUFFER_MPS:
        return 1.0
    if margin <= 0.0:
        return 0.0
    return math.sin(0.5 * math.pi * margin / _FEAS_BUFFER_MPS) ** 2


def guide(
    state: GuidanceState, path: Path, g: NpfgGains, mem: NpfgMemory, dt: float
) -> tuple[GuidanceOutput, NpfgMemory]:
    t = path.nearest(state.north_m, state.east_m, mem.t_hint)
    p = path.at(t)
    es, ed = path_errors(state.north_m, state.east_m, p.north_m, p.east_m, p.tangent_rad)
    psi_e = wrap_pi(state.course_rad - p.tangent_rad)
    vg = state.ground_speed_mps
    airspeed = max(state.airspeed_mps, 1.0)
    time_const = g.period_s * g.damping
    bound = vg * time_const if vg > 1.0 else 0.5 * time_const * (vg * vg + 1.0)
    e_n = min(abs(ed) / max(bound, 0.1), 1.0)
    theta = 0.5 * math.pi * (1.0 - e_n) ** 2
    toward = p.tangent_rad - math.copysign(0.5 * math.pi, ed) if ed != 0.0 else p.tangent_rad
    tn, te = math.cos(p.tangent_rad), math.sin(p.tangent_rad)
    nn, ne = math.cos(toward), math.sin(toward)
    bn, be = nn * math.cos(theta) + tn * math.sin(theta), ne * math.cos(theta) + te * math.sin(theta)
    norm = math.hypot(bn, be)
    bn, be = bn / norm, be / norm

    wn, we = state.wind_north_mps, state.wind_east_mps
    w_along = wn * bn + we * be
    w_cross = -wn * be + we * bn  # + = wind from left (blowing right of the bearing)
    feas = bearing_feasibility(w_cross, w_along, airspeed)
    feas_on_track = bearing_feasibility(-wn * te + we * tn, wn * tn + we * te, airspeed)

    airspeed_ref = math.nan  # no need beyond cruise unless the bearing asks for more
    if feas > 0.0:
        along_air = math.sqrt(max(airspeed * airspeed - w_cross * w_cross, 0.0))
        ground_fwd = along_air + w_along
        if ground_fwd < g.min_ground_speed_mps:
            needed = math.hypot(w_cross, g.min_ground_speed_mps - w_along)
            airspeed_ref = min(max(airspeed, needed), g.airspeed_max_mps)
            along_air = math.sqrt(max(airspeed_ref * airspeed_ref - w_cross * w_cross, 0.0))
        ref_n = along_air * bn + w_cross * be
        ref_e = along_air * be - w_cross * bn
    else:
        ref_n, ref_e = bn * airspeed, be * airspeed
    wind_speed = math.hypot(wn, we)
    if feas < 1.0 and wind_speed > 1e-6:
        into_n, into_e = -wn / wind_speed * airspeed, -we / wind_speed * airspeed
        ref_n = feas * ref_n + (1.0 - feas) * into_n
        ref_e = feas * ref_e + (1.0 - feas) * into_e
        base = airspeed if math.isnan(airspeed_ref) else airspeed_ref
        airspeed_ref = feas * base + (1.0 - feas) * g.airspeed_max_mps
    heading_ref = math.atan2(ref_e, ref_n)
    eta = max(-0.5 * math.pi, min(0.5 * math.pi, wrap_pi(heading_ref - state.heading_rad)))
    p_gain = 4.0 * math.pi * g.damping / g.period_s
    accel = p_gain * airspeed * math.sin(eta)
    accel += p.curvature_1pm * vg * vg * math.sin(theta) ** 2 * feas_on_track
    bank = max(-g.bank_max_rad, min(g.bank_max_rad, math.atan(accel / GRAVITY_MPS2)))
    out = GuidanceOutput(
        bank, accel / max(vg, 0.1), ed, es, psi_e, t, vg, p.curvature_1pm, airspeed_ref_mps=airspeed_ref
    )
    return out, NpfgMemory(t)
