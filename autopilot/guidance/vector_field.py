"""The Nelson-Beard vector field (Nelson, Barber, McLain & Beard, IEEE T-RO 2007).

Theory of operation
-------------------
Straight line: the commanded course is chi_c = chi_q - chi_inf (2/pi) atan(k_path e_d),
turning at most chi_inf toward the line far from it and flowing onto it near it.
Orbit of radius rho, direction lambda (+1 clockwise): chi_c = gamma + lambda (pi/2 +
atan(k_orbit (d - rho)/rho)), gamma the bearing of the aircraft from the centre.
A general curve is flown as the line along the tangent at the nearest point.
A proportional course loop (VF_K_CHI) plus the path's curvature feed-forward
(lambda Vg / rho on an orbit, kappa Vg elsewhere) gives the course-rate demand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.guidance.common import (
    GuidanceOutput,
    GuidanceState,
    bank_for_course_rate,
    path_errors,
    wrap_pi,
)
from autopilot.guidance.paths import Circle, Path
from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["VectorFieldGains", "VfMemory", "PARAMS", "guide", "start"]

PARAMS = (
    ParamSpec("VF_CHI_INF", 60.0, 5.0, 90.0, "deg", "vector-field entry angle"),
    ParamSpec("VF_K_PATH", 0.025, 1e-4, 1.0, "1/m", "vector-field line gain"),
    ParamSpec("VF_K_ORBIT", 4.0, 0.1, 20.0, "", "vector-field orbit gain"),
    ParamSpec("VF_K_CHI", 0.6, 0.05, 5.0, "1/s", "course-loop gain for the field"),
)


@dataclass(frozen=True, slots=True)
class VectorFieldGains:
    chi_inf_rad: float
    k_path_1pm: float
    k_orbit: float
    k_chi_1ps: float
    bank_max_rad: float

    @classmethod
    def from_params(cls, p: ParamRegistry) -> VectorFieldGains:
        return cls(
            math.radians(p["VF_CHI_INF"]),
            p["VF_K_PATH"],
            p["VF_K_ORBIT"],
            p["VF_K_CHI"],
            math.radians(p["NAV_BANK_MAX"]),
        )


@dataclass(frozen=True, slots=True)
class VfMemory:
    t_hint: float


def start(state: GuidanceState, path: Path, g: VectorFieldGains) -> VfMemory:
    """The nearest path point (the published law tracks it from there)."""
    return VfMemory(path.nearest(state.north_m, state.east_m))


def guide(
    state: GuidanceState, path: Path, g: VectorFieldGains, mem: VfMemory, dt: float
) -> tuple[GuidanceOutput, VfMemory]:
    t = path.nearest(state.north_m, state.east_m, mem.t_hint)
    p = path.at(t)
    es, ed = path_errors(state.north_m, state.east_m, p.north_m, p.east_m, p.tangent_rad)
    psi_e = wrap_pi(state.course_rad - p.tangent_rad)
    vg = state.ground_speed_mps
    if isinstance(path, Circle):
        dn, de = state.north_m - path.cn, state.east_m - path.ce
        gamma = math.atan2(de, dn)
        d = math.hypot(dn, de)
        lam = path.sign
        chi_c = gamma + lam * (0.5 * math.pi + math.atan(g.k_orbit * (d - path.radius) / path.radius))
        feed_forward = lam * vg / max(d, 0.5 * path.radius)
    else:
        chi_c = p.tangent_rad - g.chi_inf_rad * (2.0 / math.pi) * math.atan(g.k_path_1pm * ed)
        feed_forward = p.curvature_1pm * vg
    course_rate = g.k_chi_1ps * wrap_pi(chi_c - state.course_rad) + feed_forward
    bank = bank_for_course_rate(course_rate, state, g.bank_max_rad)
    return GuidanceOutput(bank, course_rate, ed, es, psi_e, t, vg, p.curvature_1pm), VfMemory(t)
