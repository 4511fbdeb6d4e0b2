"""The paper's law: a virtual particle on the path and a weighted Lyapunov kinematic law.

Theory of operation (guidance.md sections 2-3a; Flores et al. 2013 eqs. 14-21)
------------------------------------------------------------------------------
A particle sits at parameter t on the path. In its Serret-Frenet frame the aircraft has
along-track error e_s, cross-track error e_d (+ right) and course error psi~ = chi - psi_f.
With the approach angle delta(e_d) = -psi_a tanh(k_delta e_d) and

    V = 1/2 e_d^2 + 1/2 e_s^2 + 1/(2 gamma) (psi~ - delta)^2,

the particle speed s' = Vg cos psi~ + k_s e_s and the course-rate demand

    omega_d = kappa s' + delta'(e_d) e_d' - gamma Vg e_d [sin psi~ - sin delta]/(psi~ - delta)
              - k_omega (psi~ - delta)

give V' = -k_s e_s^2 - (k_omega/gamma)(psi~ - delta)^2 + Vg e_d sin delta <= 0.
The ratio is evaluated as cos((a+b)/2) sinc((a-b)/2), never by dividing. The particle
parameter advances by t' = s'/|q'| and is wrapped (closed path) or clamped (open path: it
stops at the end, e_s then grows and the mission layer takes over).

Why the default gains (the paper's unit weight cannot fly in SI units)
----------------------------------------------------------------------
Near a straight path, with delta ~ -psi_a k_delta e_d and e_d' = Vg psi~, the law gives
    e_d'' + (k_omega + psi_a k_delta Vg) e_d' + Vg (gamma Vg + k_omega psi_a k_delta) e_d = 0.
With gamma = 1 the stiffness is ~Vg^2 = 289 s^-2 (17 rad/s), a heading-rate demand of
17 rad/s per metre: 100x what a 17-degree bank gives (0.176 rad/s), so the saturated loop
circles for ever. The default set (Vg = 17 m/s):
  * gamma = 4e-5 /m^2 keeps the cross term Vg sqrt(gamma) ~ 0.1 rad/s under the turn rate;
  * psi_a = 1.0 rad: a 57-degree approach far from the path (distance flown 1/sin(57 deg)
    = 1.19x the perpendicular), so the join is within ~1.1x the Dubins bound, while the
    turn onto the path at the bank limit needs R (1 - cos psi_a) = 44 m of room;
  * k_delta = 0.04 /m: delta saturates beyond ~50 m, giving that room;
  * k_omega = 1.0 /s: with psi_a k_delta Vg = 0.68 /s, total damping 1.68 /s;
  * k_s = 1.5 /s (the paper's): the particle closes e_s with a 0.7 s time constant;
  -> natural frequency sqrt(17 (6.8e-4 + 0.04)) = 0.83 rad/s, damping ratio 1.01, so a
     2 m error halves in about 1.2 s without overshoot. Measured on the kinematic ground
     (``minave bench guidance``); guidance.md's 0.8 / 0.02 / 0.405 set also converges but
     joins in ~1.29x the Dubins bound and settles 2x slower.
The paper's own table (psi_a 0.048, k_delta 0.143) is kept as ``PAPER_GAINS`` with gamma=1;
a regression test shows that it does not converge in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from autopilot.guidance.common import (
    COMMON_PARAMS,
    GuidanceOutput,
    GuidanceState,
    bank_for_course_rate,
    wrap_pi,
)
from autopilot.guidance.paths import Path
from autopilot.params import ParamRegistry, ParamSpec

__all__ = [
    "LyapunovGains",
    "ParticleMemory",
    "DEFAULT_GAINS",
    "PAPER_GAINS",
    "PARAMS",
    "guide",
    "start",
    "lyapunov_value",
]

PARAMS = (
    ParamSpec("LYA_GAMMA", 4e-5, 1e-8, 10.0, "1/m^2", "Lyapunov weight on the angle term"),
    ParamSpec("LYA_PSI_A", 1.0, 0.01, 1.55, "rad", "approach angle far from the path"),
    ParamSpec("LYA_K_DELTA", 0.04, 1e-4, 10.0, "1/m", "approach-angle slope"),
    ParamSpec("LYA_K_OMEGA", 1.0, 0.01, 10.0, "1/s", "course-error gain"),
    ParamSpec("LYA_K_S", 1.5, 0.01, 20.0, "1/s", "particle along-track gain"),
)


MIN_PARAM_SPEED = 1e-9  # m per unit t below which the parameter rate s'/|q'| is not defined
STATIONARY_STEP = 1e-6  # fraction of the domain the particle steps past a stationary point


@dataclass(frozen=True, slots=True)
class LyapunovGains:
    gamma: float
    psi_a_rad: float
    k_delta_1pm: float
    k_omega_1ps: float
    k_s_1ps: float
    bank_max_rad: float

    @classmethod
    def from_params(cls, p: ParamRegistry) -> LyapunovGains:
        return cls(
            p["LYA_GAMMA"],
            p["LYA_PSI_A"],
            p["LYA_K_DELTA"],
            p["LYA_K_OMEGA"],
            p["LYA_K_S"],
            math.radians(p["NAV_BANK_MAX"]),
        )


DEFAULT_GAINS = LyapunovGains.from_params(ParamRegistry(COMMON_PARAMS + PARAMS))  # the specs' defaults
PAPER_GAINS = replace(DEFAULT_GAINS, gamma=1.0, psi_a_rad=0.048, k_delta_1pm=0.143, k_omega_1ps=0.405, k_s_1ps=1.5)


@dataclass(frozen=True, slots=True)
class ParticleMemory:
    t: float


def start(state: GuidanceState, path: Path) -> ParticleMemory:
    """Put the particle at the path point nearest to the aircraft."""
    return ParticleMemory(path.nearest(state.north_m, state.east_m))


def _sin_ratio(a: float, b: float) -> float:
    """[sin a - sin b] / (a - b) without dividing by a - b."""
    half = 0.5 * (a - b)
    sinc = math.sin(half) / half if abs(half) > 1e-6 else 1.0 - half * half / 6.0
    return math.cos(0.5 * (a + b)) * sinc


def lyapunov_value(es: float, ed: float, course_err: float, g: LyapunovGains) -> float:
    delta = -g.psi_a_rad * math.tanh(g.k_delta_1pm * ed)
    return 0.5 * ed * ed + 0.5 * es * es + 0.5 / g.gamma * (course_err - delta) ** 2


def guide(
    state: GuidanceState, path: Path, g: LyapunovGains, mem: ParticleMemory, dt: float
) -> tuple[GuidanceOutput, ParticleMemory]:
    p = path.at(mem.t)
    c, s = math.cos(p.tangent_rad), math.sin(p.tangent_rad)
    dn, de = state.north_m - p.north_m, state.east_m - p.east_m
    es = c * dn + s * de
    ed = -s * dn + c * de
    psi_e = wrap_pi(state.course_rad - p.tangent_rad)
    vg = state.ground_speed_mps
    kappa = p.curvature_1pm

    s_dot = vg * math.cos(psi_e) + g.k_s_1ps * es
    th = math.tanh(g.k_delta_1pm * ed)
    delta = -g.psi_a_rad * th
    d_delta = -g.psi_a_rad * g.k_delta_1pm * (1.0 - th * th)
    ed_dot = vg * math.sin(psi_e) - kappa * es * s_dot
    beta = -kappa * s_dot - d_delta * ed_dot + g.gamma * vg * ed * _sin_ratio(psi_e, delta)
    omega = -beta - g.k_omega_1ps * (psi_e - delta)

    if p.speed_m_per_t > MIN_PARAM_SPEED:
        t_next = path.bound(mem.t + s_dot / p.speed_m_per_t * dt)
    else:  # a stationary point of a parametric curve (q'(t) = 0): step off it along s'
        t_next = path.bound(mem.t + math.copysign(STATIONARY_STEP * (path.t_end - path.t_start), s_dot))
    out = GuidanceOutput(
        bank_rad=bank_for_course_rate(omega, state, g.bank_max_rad),
        course_rate_rps=omega,
        track_error_m=ed,
        along_error_m=es,
        course_error_rad=psi_e,
        reference_t=mem.t,
        reference_rate=s_dot,
        curvature_1pm=kappa,
    )
    return out, ParticleMemory(t_next)
