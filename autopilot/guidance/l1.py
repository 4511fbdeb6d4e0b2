"""L1 guidance as ArduPlane flies it (Park, Deyst & How 2004; ArduPlane's L1 documentation).

Theory of operation
-------------------
The reference point is the path point nearest the aircraft; the path is treated as the
straight line along its tangent there (for a waypoint path that is the current leg).
The L1 distance grows with ground speed, L1 = damping * period * Vg / pi, and the lateral
acceleration demand is a = K_L1 Vg^2 / L1 sin(Nu), K_L1 = 4 damping^2, where Nu is the angle
from the ground velocity to the L1 point: Nu = -(Nu1 + Nu2) with Nu2 the course error and
Nu1 = asin(e_d / L1), e_d / L1 capped at sin(45 deg) (the capture angle). Nu is capped to
+-90 degrees. Behind the start of an open path by more than L1, it flies straight at the
start point. Turn indecision: pointing nearly opposite to the reference (|Nu| > 0.9 pi) it
keeps the sign of the previous Nu instead of flipping between left and right turns.
On a circle it flies ArduPlane's loiter law: a PD on radius error plus the centripetal
term, switching to L1 capture while outside the circle whenever capture asks for less turn
in the loiter direction than the circle law does.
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
from autopilot.guidance.paths import Circle, Path
from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["L1Gains", "L1Memory", "PARAMS", "guide", "start"]

PARAMS = (
    ParamSpec("L1_PERIOD", 17.0, 1.0, 60.0, "s", "L1 tracking period"),
    ParamSpec("L1_DAMPING", 0.75, 0.6, 1.0, "", "L1 damping ratio"),
)

_CAPTURE_SIN = math.sin(math.radians(45.0))
_INDECISION_NU = 0.9 * math.pi


@dataclass(frozen=True, slots=True)
class L1Gains:
    period_s: float
    damping: float
    bank_max_rad: float

    @classmethod
    def from_params(cls, p: ParamRegistry) -> L1Gains:
        return cls(p["L1_PERIOD"], p["L1_DAMPING"], math.radians(p["NAV_BANK_MAX"]))


@dataclass(frozen=True, slots=True)
class L1Memory:
    t_hint: float
    last_nu: float = 0.0


def start(state: GuidanceState, path: Path, g: L1Gains) -> L1Memory:
    """The nearest path point (the published law tracks it from there)."""
    return L1Memory(path.nearest(state.north_m, state.east_m))


def _output(
    accel: float, state: GuidanceState, g: L1Gains, ed: float, es: float, psi_e: float, t: float, kappa: float
) -> GuidanceOutput:
    vg = max(state.ground_speed_mps, 0.1)
    bank = max(-g.bank_max_rad, min(g.bank_max_rad, math.atan(accel / GRAVITY_MPS2)))
    return GuidanceOutput(bank, accel / vg, ed, es, psi_e, t, state.ground_speed_mps, kappa)


def guide(state: GuidanceState, path: Path, g: L1Gains, mem: L1Memory, dt: float) -> tuple[GuidanceOutput, L1Memory]:
    t = path.nearest(state.north_m, state.east_m, mem.t_hint)
    p = path.at(t)
    es, ed = path_errors(state.north_m, state.east_m, p.north_m, p.east_m, p.tangent_rad)
    psi_e = wrap_pi(state.course_rad - p.tangent_rad)
    vg = max(state.ground_speed_mps, 0.1)
    l1_dist = max(g.damping * g.period_s * vg / math.pi, 0.1)
    k_l1 = 4.0 * g.damping * g.damping

    if isinstance(path, Circle):
        return _loiter(state, path, g, t, p.curvature_1pm, ed, es, psi_e, l1_dist, k_l1)

    behind_start = not path.closed and t <= path.t_start and es < 0.0
    if behind_start and math.hypot(es, ed) > l1_dist:
        bearing = math.atan2(p.east_m - state.east_m, p.north_m - state.north_m)
        nu = wrap_pi(bearing - state.course_rad)
    else:
        nu1 = math.asin(max(-_CAPTURE_SIN, min(_CAPTURE_SIN, ed / l1_dist)))
        nu = wrap_pi(-(nu1 + psi_e))
    if abs(nu) > _INDECISION_NU and abs(mem.last_nu) > _INDECISION_NU and nu * mem.last_nu < 0:
        nu = mem.last_nu
    last_nu = nu
    nu = max(-math.pi / 2, min(math.pi / 2, nu))
    accel = k_l1 * vg * vg / l1_dist * math.sin(nu)
    return _output(accel, state, g, ed, es, psi_e, t, p.curvature_1pm), L1Memory(t, last_nu)


def _loiter(
    state: GuidanceState,
    circle: Circle,
    g: L1Gains,
    t: float,
    kappa: float,
    ed: float,
    es: float,
    psi_e: float,
    l1_dist: float,
    k_l1: float,
) -> tuple[GuidanceOutput, L1Memory]:
    omega = 2.0 * math.pi / g.period_s
    kx, kv = omega * omega, 2.0 * g.damping * omega
    dn, de = state.north_m - circle.cn, state.east_m - circle.ce
    dist = math.hypot(dn, de)
    radial_err = dist - circle.radius
    vn = state.ground_speed_mps * math.cos(state.course_rad)
    ve = state.ground_speed_mps * math.sin(state.course_rad)
    ur_n, ur_e = (dn / dist, de / dist) if dist > 1e-6 else (1.0, 0.0)
    radial_vel = vn * ur_n + ve * ur_e
    tangent_vel = -vn * ur_e + ve * ur_n
    centripetal = tangent_vel * tangent_vel / max(0.5 * circle.radius, circle.radius + radial_err)
    direction = circle.sign
    accel_circle = direction * (centripetal + kx * radial_err + kv * radial_vel)

    vg = max(state.ground_speed_mps, 0.1)
    to_centre = math.atan2(-de, -dn)
    nu = max(-math.pi / 2, min(math.pi / 2, wrap_pi(to_centre - state.course_rad)))
    accel_capture = k_l1 * vg * vg / l1_dist * math.sin(nu)
    outside = radial_err > 0.0
    accel = accel_capture if outside and accel_capture * direction < accel_circle * direction else accel_circle
    return _output(accel, state, g, ed, es, psi_e, t, kappa), L1Memory(t, nu)
