"""Types shared by every path-following law: what the law reads and what it returns.

Conventions: north/east metres in the local frame, angles clockwise from north, positive
curvature and positive bank mean a right turn. Every law is a pure function
``guide(state, path, gains, memory, dt) -> (GuidanceOutput, memory)``; ``memory`` is the
law's small frozen state (the virtual particle, the nearest-point hint, L1's last Nu).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.params import ParamSpec
from hal.atmosphere import GRAVITY_MPS2

__all__ = [
    "COMMON_PARAMS",
    "GRAVITY_MPS2",
    "GuidanceState",
    "GuidanceOutput",
    "wrap_pi",
    "bank_for_course_rate",
    "path_errors",
]


COMMON_PARAMS = (ParamSpec("NAV_BANK_MAX", 17.0, 5.0, 45.0, "deg", "bank limit of every law"),)


@dataclass(frozen=True, slots=True)
class GuidanceState:
    """Horizontal state the laws need. Course/ground speed are ground-referenced (GPS);
    heading/airspeed are air-referenced. In still air they coincide."""

    north_m: float
    east_m: float
    course_rad: float
    ground_speed_mps: float
    heading_rad: float
    airspeed_mps: float
    wind_north_mps: float = 0.0
    wind_east_mps: float = 0.0
    cruise_airspeed_mps: float = math.nan  # the airspeed the vehicle flies unless a law asks
    least_airspeed_mps: float = math.nan  # the slowest it flies whatever a law asks (ARSPD_MIN, as TAS)
    slowing_per_m: float = math.inf  # c in dV/dt = -c V^2, how fast the speed loop slows (inf: at once)


@dataclass(frozen=True, slots=True)
class GuidanceOutput:
    bank_rad: float  # bank demand, saturated to the law's limit
    course_rate_rps: float  # course-rate demand before saturation
    track_error_m: float  # signed error to the law's reference point, + = right of path
    along_error_m: float  # along-track error to the reference point (Lyapunov: e_s)
    course_error_rad: float  # course minus path tangent, wrapped
    reference_t: float  # path parameter of the reference point (particle or nearest)
    reference_rate: float  # particle arc-length rate s' (m/s); ground speed otherwise
    curvature_1pm: float  # path curvature at the reference point
    airspeed_ref_mps: float = math.nan  # the airspeed the law asks for; NaN: the cruise airspeed


def wrap_pi(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    a = math.remainder(angle, math.tau)
    return math.pi if a == -math.pi else a


def bank_for_course_rate(course_rate_rps: float, state: GuidanceState, bank_max_rad: float) -> float:
    """Coordinated-turn bank for a course rate in steady wind (docs/law.md, section 3a):
    chi' = g tan(phi) cos(chi - psi) / Vg. cos(chi - psi) is kept at least 0.25 in magnitude
    (sign kept) so a crab angle near 90 degrees cannot ask for an unbounded bank."""
    crab = math.cos(state.course_rad - state.heading_rad)
    if abs(crab) < 0.25:
        crab = 0.25 if crab >= 0 else -0.25
    bank = math.atan(state.ground_speed_mps * course_rate_rps / (GRAVITY_MPS2 * crab))
    return max(-bank_max_rad, min(bank_max_rad, bank))


def path_errors(
    north_m: float, east_m: float, ref_north_m: float, ref_east_m: float, tangent_rad: float
) -> tuple[float, float]:
    """(along, cross) errors of a position in the path frame at a reference point:
    along = e_s, cross = e_d, positive to the right of the path direction."""
    dn, de = north_m - ref_north_m, east_m - ref_east_m
    c, s = math.cos(tangent_rad), math.sin(tangent_rad)
    return c * dn + s * de, -s * dn + c * de
