"""The paper's law: a virtual particle on the path and a weighted Lyapunov kinematic law.

Theory of operation (docs/law.md, sections 2-3a; Flores et al. 2013 eqs. 14-21)
------------------------------------------------------------------------------------
A particle sits at parameter t on the path. In its Serret-Frenet frame the aircraft has
along-track error e_s, cross-track error e_d (+ right) and course error psi~ = chi - psi_f.
With an approach angle delta(e_d) (odd, e_d sin delta <= 0, |delta| <= psi_a) and

    V = 1/2 e_d^2 + 1/2 e_s^2 + 1/(2 gamma) a^2,    a = psi~ - delta - 2 pi k,

the particle speed s' = Vg cos psi~ + k_s e_s and the course-rate demand

    omega_d = kappa s' + delta'(e_d) e_d' - gamma Vg e_d [sin psi~ - sin delta]/a - k_omega a

give V' = -k_s e_s^2 - (k_omega/gamma) a^2 + Vg e_d sin delta <= 0. The ratio is evaluated
as cos((a+b)/2) sinc((a-b)/2), never by dividing. The particle parameter advances by
t' = s'/|q'| and is wrapped (closed path) or clamped (open path: it stops at the end, e_s
then grows and the mission layer takes over).

Where the particle starts (the branch of the path)
--------------------------------------------------
The particle closes its along-track error, so it settles on a foot point of the path (a
local minimum of the distance) and follows the path in order from there. A path that
crosses itself has more than one branch facing the aircraft: pointing back along one branch
of the figure eight beside its crossing, the nearest point asks for a half turn while the
other branch, past the crossing, runs the way the aircraft points (a join 2.84 times the
Dubins bound became 1.16). So on a closed path (a pattern flown round and round, where
joining it anywhere skips nothing) ``start`` reads the path's foot points; with one (a
circle, most starts) it is the nearest point; with several it finds where the shortest
Dubins path (the tightest turn, still air) lands among BRANCH_SEARCH_POINTS path points and
puts the particle on the foot point below that landing, the one a particle there would slide
down to. An open path (a mission's legs, a survey line) starts at its nearest point, as
before, so that no leg is skipped. This runs once, at acquisition: about 100 Dubins words
and two scans of the path's sample table (4 ms on the development laptop).

Turning the short way (the branch k)
------------------------------------
psi~ and delta are angles, so the angle term may use any branch a = psi~ - delta - 2 pi k:
sin psi~ is the same on every branch, the law above is the same law, and V' <= 0 holds on
each. The paper's (k = 0) can ask for a turn of up to pi + psi_a the long way round (300 m
right of a north line on course 172 deg it turned left through 229 deg). So:
  * at acquisition a is taken with |a| <= pi, the shorter turn; except when a full-rate
    turn that way (radius Va^2 / (g tan phi_max) at the fastest ground speed) would carry
    the aircraft across the path by more than CROSSING_TOLERANCE_M, or at any point of the
    turn deeper into a curve than INSIDE_CURVE_FRACTION of its radius, while the other way
    would not: then the other branch, which turns away first (a start near the path
    pointing back along it; a start on a circle pointing back along it or at its centre,
    where the inward turn would end near the centre, where no turn is tight enough);
  * afterwards a is kept continuous (a wrap of psi~ from pi to -pi changes nothing), and
    moves by one turn only when |a| grows past pi + BRANCH_HYSTERESIS_RAD from below, which
    lowers |a| from pi + h to pi - h: V jumps down, never up, so V stays non-increasing. The
    hysteresis keeps an error near pi from flipping the turn direction each step. A longer
    turn chosen at acquisition (|a| up to 3 pi / 2) is kept while the wind or the roll-in
    widen it a little at first, and moved only past 3 pi / 2 + h.

Joining without overshoot (the shape of delta)
----------------------------------------------
Following delta(e_d) while approaching asks for a course rate Vg |delta'(e_d)| sin|delta|.
The paper's tanh asks for up to 0.37 psi_a k_delta Vg, 0.25 rad/s with the default
gains: more than the 0.18 rad/s a 17-degree bank gives at 17 m/s, so the turn onto the
path saturates and the aircraft overshoots (17.5 m in the paper's scenario). Here delta
is shaped so that its own demand never exceeds Vg / R_j, with the join radius
R_j = LYA_JOIN_MARGIN (Va + |w|)^2 / (g tan phi_max), the tightest turn at the fastest
ground speed the wind allows, times a margin:
  * |e_d| <= e_1: delta = -k_0 e_d, k_0 = psi_a k_delta (the paper's slope at the path,
    so the linear dynamics below are unchanged), up to |delta_1| = asin(1 / (k_0 R_j));
  * e_1 < |e_d| <= e_2: an arc of radius R_j, cos|delta| = cos delta_1 - (|e_d| - e_1)/R_j,
    whose demand is exactly Vg / R_j (the slope matches k_0 at e_1);
  * beyond e_2 = e_1 + R_j (cos delta_1 - cos psi_a): delta = -psi_a sign(e_d).
delta stays odd with e_d sin delta <= 0, so the Lyapunov argument is untouched. R_j follows
the airspeed and the wind estimate, which change slowly; the law neglects dR_j/dt.

Joining from inside a curve
---------------------------
On the side of the path's centre of curvature the frame itself turns the same way as the
join: the course rate is kappa s' + delta' e_d', both of one sign, and the parallel curve
through the aircraft (curvature |kappa| / (1 - kappa e_d)) is tighter than the path. Two
changes keep that join flyable (a lobe of the figure eight, 104 m curves against a 96 m
tightest turn, was crossed by 40 m):
  * beyond the linear part (unchanged, so small errors are corrected alike on both sides)
    the arc of delta is drawn with radius 1 / (1/R_j - |kappa|), so that arc and frame
    together ask for Vg / R_j; where the curve is tighter than R_j the arc is capped at
    INSIDE_JOIN_RADIUS_MAX R_j (a shallow join: the aircraft spirals out onto the path).
    delta is then not odd (each side has its own arc, and d delta / d e_d steps down where
    the longer one begins), but e_d sin delta <= 0 still holds and the slope at the path is
    k_0 on both sides, which is all the argument uses;
  * the airspeed asked for is at most the one at which the parallel curve through the
    aircraft takes INSIDE_BANK_FRACTION of the preview's bank fraction (the preview reads
    the path; this reads where the aircraft is), blended in over the first
    INSIDE_DEPTH_FULL of the curve's radius so that the demand does not step each time a
    small tracking error changes sign.

Wind up to and beyond airspeed
------------------------------
The commanded course chi_d = psi_f + delta needs, with the wind w split along and across it,
an airspeed of at least hypot(w_cross, max(LYA_GSP_MIN - w_along, 0)) to move along it at
LYA_GSP_MIN. The law asks for that (plus FEASIBILITY_BUFFER_MPS) as ``airspeed_ref_mps``,
the least airspeed it needs; the vehicle flies the larger of it and the cruise airspeed,
capped at ARSPD_MAX. A tight curve flown downwind asks for the opposite: the path's
curvature ahead (read every PREVIEW_PERIOD_S, at points PREVIEW_SPACING_S of flight apart,
walked along the path at the ground speed, so that a curve's tightest stretch is not stepped
over) caps the airspeed asked for at the speed whose turn takes at most a fraction of the
bank limit in this wind, never below what the wind needs. The plan is one the airframe can
fly: the speed loop slows at dV/dt = -c V^2 (``slowing_per_m``: TECS's share of the idle
drag at today's density, the same c TECS limits its demand to), so the cap now is, over the
points ahead, the fastest airspeed from which each point's airspeed is reached SPEED_LEAD_S
before it, V_i / (1 - c V_i (tau_i - SPEED_LEAD_S)); the preview reads as far ahead as
slowing from the flown airspeed to the least takes, plus the lead (PREVIEW_S where the
airspeed follows at once, the kinematic ground). A step down to ARSPD_MIN 8 s before a lobe,
which the aircraft could not fly (from a 2800 m field TECS cut the throttle, the aircraft
climbed 14 m and dived it back into speed, and flew the lobe at 17.5-18.7 m/s), is so never
asked. The airspeed limits are equivalent airspeeds: the vehicle gives the law ARSPD_MIN as
a true airspeed at today's density (12.7 m/s at 2800 m). The rest of the bank is the margin
for what the plan does not know: the airspeed behind its demand and the gusts in the wind it
was planned with. While the law's turn takes the whole bank a fresh preview may lower that
cap but not raise it (speeding up mid-curve widens the turn: in the lemniscate scenario's
gusts the aircraft sped up from 14.5 to 17 m/s in a lobe's tight end as the curve ahead
turned upwind, and drifted 7.7 m out). When the wind is faster than the airspeed the
aircraft flies now, only courses within asin(Va / |w|) of downwind are reachable; the law
keeps its own course demand while the airspeed rises (holding the edge of that cone instead
was measured off and bought nothing: the kinematic bench's 64 starts in 18 m/s all held with
it and without it, worst join 11.9 times the Dubins bound both ways, and a start 200 m off a
line in 30 m/s beyond ARSPD_MAX drifted 3058 m in 300 s with it, 3026 m without; in the
campaign's winds, at most 10 m/s, it never acted). When the ground speed is below
LYA_GSP_MIN, the airspeed asked is also at least what brings it back along the heading
(PX4's ground-speed undershoot): heading into a wind as fast as the airspeed, the aircraft
stood still over the ground, its course (the direction of a vanishing ground velocity)
matched the command by chance, and nothing turned it (a start 300 m off the figure eight in
18 m/s stayed 63 m off for 400 s). LYA_GSP_MIN is 5 m/s, PX4's FW_GND_SPD_MIN: at 3 m/s a
start 1 km downwind of the path in 18 m/s took over 400 s to come back. If even ARSPD_MAX is
below the wind, the aircraft drifts downwind of the path for as long as the wind lasts, as
every law must, and the Lyapunov decrease does not hold (no law can hold a path the wind
makes unreachable).

Where even the whole bank is not enough (a bank shortfall ahead)
---------------------------------------------------------------
A tight curve flown downwind in a strong wind may need more than the whole bank even at
the slowest airspeed the vehicle flies (``least_airspeed_mps``, ARSPD_MIN): the bench's
250 m circle in an 18 m/s wind needs 3.4 m/s^2 downwind at 11 m/s, the 17-degree bank gives
3.0. Elsewhere the airspeed helps a crabbed turn (the ground velocity turns at
g tan(phi) cos(crab) + dVa/dt sin(crab): the law slows into the downwind curve and speeds up
out of it), but on that stretch it sits on its floor, and the aircraft is carried out (from
on the path: 12.5 m outside, against the 10 m bound). So whenever the curvature preview's
airspeed falls below the airspeed the aircraft can reach there (the floor, or what the flown
airspeed slows to at dV/dt = -c V^2 by then, whichever is faster: a plan not met, the aircraft
still faster than planned, is seen at once at the flown airspeed), the law walks the path ahead (SHORTFALL_STEP_S, up to
SHORTFALL_HORIZON_S) for the first stretch where, at the floor, the lateral acceleration
lacking D = Vg^2 |kappa| - g tan(phi_max) cos(crab) is positive, and integrates over its time
    S = double integral of D (how far it carries an aircraft that enters it on the path),
    c = double integral of Vg^2 kappa^2 (how much further per metre entered inside it, where
        the parallel curve is tighter: d kappa / dX = kappa^2),
then tracks the parallel curve X = S / max(2 - c, 1) toward the curve's centre: inward X and
outward S + c X - X are equal, the swing centred on the path. The offset moves at
OFFSET_RATE_MPS, from OFFSET_LEAD_S before the stretch (or from as long before as reaching it
at that rate takes, if longer: on the high-field figure eight a 12 m offset begun 5 s ahead
was 4 m in when the bank saturated, seed 3's RMS 9.2 m, 6.3 m begun in time); it is kept through the stretch (the
one entered with) and moved back after it. The aircraft so enters still moving inward, which
the walk leaves out, and that is why the slow move matters: on the bench's circle (16 starts)
the worst excursion after joining is 5.7 m (12.5 m without), within 10 m for leads of 3 to
8 s and rates of 0.5 to 1 m/s, but at 2 m/s the whole offset is reached before the stretch
and the aircraft is 11.7 m inside when it begins. The walk's S is 0.4 to 1.2 times the swing
flown on circles of 150 to 300 m in 12 to 20 m/s: an estimate, not a bound. While X moves,
the curve the argument above is about moves sideways at up to 1 m/s, a disturbance it does
not cover; with X held it is the argument for the parallel curve, with the path's curvature
standing in for that curve's (an error of X |kappa|, 2 % on that circle).

What each mechanism buys (measured off, the rest kept)
-----------------------------------------------------
On the campaign's first 8 seeds of the figure eight (``minave bench campaign``: start, wind
0-10 m/s, light or moderate turbulence, field 0-3000 m; 6-DoF on truth), with the mechanism
and without it, the others unchanged:
  * the curvature preview (and the speed plan it carries): held (never past 5 m after
    joining) 5 of 8 with it, 0 without; mean cross-track RMS 1.05 m against 8.88 m, worst
    17.2 m against 76.3 m. The plan within the airframe's reach (the deceleration it slows at,
    the preview as long as that slowing, TECS's speed first) against the plan stepped to its
    floor 8 s ahead: the RMS p95 4.81 to 2.79 m on the figure eight, 7.23 to 4.14 m on the
    box, held unchanged (5 and 6 of 8), the sinusoid and the circle alike;
  * the bank-shortfall offset: held 5 of 8 both ways; mean RMS 1.05 m against 1.18 m, worst
    17.2 m against 19.7 m (the high fields in moderate turbulence, where no airspeed above
    ARSPD_MIN turns the lobes); on the kinematic bench's circle in 18 m/s, 5.7 m against 12.5;
  * the ground-speed undershoot rule: it acts where the wind nearly matches the airspeed, in
    the campaign seldom (below 5 m/s over the ground on one of 32 flights); off, the
    kinematic bench's 64 starts in 18 m/s joined 60 (64 with it), worst join 24.6 times the
    Dubins bound (11.9 with it), two figure-eight joins 30 s and 27 s became 290 s and 216 s;
  * the wind-cone edges bought nothing and were taken out (the section above).

Why the default gains (the paper's unit weight cannot fly in SI units)
----------------------------------------------------------------------
Near a straight path, with delta ~ -psi_a k_delta e_d and e_d' = Vg psi~, the law gives
    e_d'' + (k_omega + psi_a k_delta Vg) e_d' + Vg (gamma Vg + k_omega psi_a k_delta) e_d = 0.
With gamma = 1 the stiffness is ~Vg^2 = 289 s^-2 (17 rad/s), a heading-rate demand of
17 rad/s per metre: 100x what a 17-degree bank gives (0.176 rad/s), so the saturated loop
circles for ever. The default set (Vg = 17 m/s):
  * gamma = 4e-5 /m^2 keeps the cross term Vg sqrt(gamma) ~ 0.1 rad/s under the turn rate;
  * psi_a = 1.0 rad: a 57-degree approach far from the path (distance flown 1/sin(57 deg)
    = 1.19x the perpendicular);
  * k_delta = 0.04 /m: the slope at the path k_0 = 0.04 rad/m;
  * k_omega = 1.0 /s: with psi_a k_delta Vg = 0.68 /s, total damping 1.68 /s;
  * k_s = 1.5 /s (the paper's): the particle closes e_s with a 0.7 s time constant;
  -> natural frequency sqrt(17 (6.8e-4 + 0.04)) = 0.83 rad/s, damping ratio 1.01, so a
     2 m error halves in about 1.2 s without overshoot. Measured on the kinematic ground
     (``minave bench guidance``).
The paper's own table (psi_a 0.048, k_delta 0.143) is kept as ``PAPER_GAINS`` with gamma=1;
a regression test shows that it does not converge in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from autopilot.guidance.common import (
    COMMON_PARAMS,
    GRAVITY_MPS2,
    GuidanceOutput,
    GuidanceState,
    bank_for_course_rate,
    wrap_pi,
)
from autopilot.guidance.dubins import dubins_length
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
    "approach_angle",
    "join_radius_m",
    "lyapunov_value",
]

PARAMS = (
    ParamSpec("LYA_GAMMA", 4e-5, 1e-8, 10.0, "1/m^2", "Lyapunov weight on the angle term"),
    ParamSpec("LYA_PSI_A", 1.0, 0.01, 1.55, "rad", "approach angle far from the path"),
    ParamSpec("LYA_K_DELTA", 0.04, 1e-4, 10.0, "1/m", "approach-angle slope at the path (over psi_a)"),
    ParamSpec("LYA_K_OMEGA", 1.0, 0.01, 10.0, "1/s", "course-error gain"),
    ParamSpec("LYA_K_S", 1.5, 0.01, 20.0, "1/s", "particle along-track gain"),
    ParamSpec(
        "LYA_JOIN_MARGIN", 1.6, 1.0, 5.0, "", "join-turn radius over the tightest turn at the fastest ground speed"
    ),
    ParamSpec("LYA_GSP_MIN", 5.0, 0.0, 10.0, "m/s", "least ground speed along the commanded course and the heading"),
)


MIN_PARAM_SPEED = 1e-9  # m per unit t below which the parameter rate s'/|q'| is not defined
BRANCH_SEARCH_POINTS = 96  # path points the acquisition's Dubins search reads (several branches)
STATIONARY_STEP = 1e-6  # fraction of the domain the particle steps past a stationary point
BRANCH_HYSTERESIS_RAD = 0.2  # how far past pi the angle error goes before the branch turns
FEASIBILITY_BUFFER_MPS = 1.5  # airspeed asked above the least that holds the course
CROSSING_TOLERANCE_M = 2.0  # how far past the path a predicted acquisition turn may carry
INSIDE_CURVE_FRACTION = 0.5  # of a curve's radius a predicted acquisition turn may carry inward
INSIDE_JOIN_RADIUS_MAX = 4.0  # the longest inside join arc, in join radii (the curve is too tight)
MIN_PARALLEL_FRACTION = 0.05  # of the curve's radius left to the parallel one (near its centre)
INSIDE_BANK_FRACTION = 0.8  # of the curvature preview's bank fraction, for the curve the aircraft is inside...
INSIDE_DEPTH_FULL = 0.1  # ...from this depth (e_d over the curve's radius), blended in from the path
PREVIEW_S = 8.0  # how far ahead (in time at the ground speed) the path's curvature is read
PREVIEW_SPACING_S = 1.0  # between the path points read over that preview...
PREVIEW_PERIOD_S = 0.5  # how often the preview is read (the airspeed moves in seconds)
PREVIEW_MAX_S = 30.0  # the longest preview, where the airspeed slows at a finite rate...
SPEED_LEAD_S = 2.0  # ...which reaches a curve's airspeed this long before the curve
SHORTFALL_STEP_S = 1.0  # spacing (in time at the ground speed) of the walk ahead for a bank shortfall...
SHORTFALL_HORIZON_S = 16.0  # ...and how far it reads
OFFSET_LEAD_S = 5.0  # how long before a shortfall stretch the inward offset starts to move
OFFSET_RATE_MPS = 1.0  # how fast the offset moves sideways (slow against the tracking loop)
# of the bank limit a curve may take at the airspeed asked for: in calm air most of it (the
# airspeed's lag and gusts take the rest); in wind less, since every correction of the course
# then swings the ground speed by up to |w|
SPEED_BANK_FRACTION_CALM = 0.90
SPEED_BANK_FRACTION_PER_WIND = 0.25  # removed per unit of |w| / Va


@dataclass(frozen=True, slots=True)
class LyapunovGains:
    gamma: float
    psi_a_rad: float
    k_delta_1pm: float
    k_omega_1ps: float
    k_s_1ps: float
    bank_max_rad: float
    join_margin: float = 1.6
    min_ground_speed_mps: float = 3.0

    @classmethod
    def from_params(cls, p: ParamRegistry) -> LyapunovGains:
        return cls(
            p["LYA_GAMMA"],
            p["LYA_PSI_A"],
            p["LYA_K_DELTA"],
            p["LYA_K_OMEGA"],
            p["LYA_K_S"],
            math.radians(p["NAV_BANK_MAX"]),
            p["LYA_JOIN_MARGIN"],
            p["LYA_GSP_MIN"],
        )


DEFAULT_GAINS = LyapunovGains.from_params(ParamRegistry(COMMON_PARAMS + PARAMS))  # the specs' defaults
PAPER_GAINS = replace(DEFAULT_GAINS, gamma=1.0, psi_a_rad=0.048, k_delta_1pm=0.143, k_omega_1ps=0.405, k_s_1ps=1.5)


@dataclass(frozen=True, slots=True)
class ParticleMemory:
    t: float
    angle_rad: float | None = None  # the angle term a on its branch; None until acquisition
    curve_airspeed_mps: float = math.inf  # the curvature preview's airspeed limit ...
    preview_in_s: float = 0.0  # ... read again when this runs out
    offset_target_m: float = 0.0  # the parallel curve tracked for a bank shortfall ahead (+ right) ...
    offset_m: float = 0.0  # ... and where the tracked one is now, moving toward it


def start(state: GuidanceState, path: Path, g: LyapunovGains) -> ParticleMemory:
    """Put the particle on the branch the aircraft can join soonest. On an open path, or
    one with a single branch facing the aircraft: the nearest point. On a closed path with
    several: the foot point below the point where the shortest Dubins path (tightest turn,
    still air) lands, among BRANCH_SEARCH_POINTS path points."""
    n, e = state.north_m, state.east_m
    feet = path.foot_points(n, e) if path.closed else []
    if len(feet) < 2:
        return ParticleMemory(path.nearest(n, e))
    airspeed = flown_airspeed(state)
    radius = airspeed * airspeed / (GRAVITY_MPS2 * math.tan(g.bank_max_rad))
    pose = (n, e, state.course_rad)
    span = path.t_end - path.t_start
    samples = [path.at(path.t_start + span * i / BRANCH_SEARCH_POINTS) for i in range(BRANCH_SEARCH_POINTS)]
    landing = min(
        range(BRANCH_SEARCH_POINTS),
        key=lambda i: dubins_length(pose, (samples[i].north_m, samples[i].east_m, samples[i].tangent_rad), radius),
    )
    return ParticleMemory(path.foot_below(path.t_start + span * landing / BRANCH_SEARCH_POINTS, n, e))


def _sin_ratio(a: float, b: float) -> float:
    """[sin a - sin b] / (a - b) without dividing by a - b."""
    half = 0.5 * (a - b)
    sinc = math.sin(half) / half if abs(half) > 1e-6 else 1.0 - half * half / 6.0
    return math.cos(0.5 * (a + b)) * sinc


def flown_airspeed(state: GuidanceState) -> float:
    """The airspeed the wind terms assume: the measured one, but never below the cruise
    airspeed the speed loop holds. A pitot that reads nothing (blocked, or not yet sampled
    after a restart) must not make the law think the wind beats the aircraft."""
    cruise = state.cruise_airspeed_mps if math.isfinite(state.cruise_airspeed_mps) else 1.0
    return max(state.airspeed_mps, cruise, 1.0)


def join_radius_m(state: GuidanceState, g: LyapunovGains) -> float:
    """R_j: the margin times the tightest turn at the fastest ground speed (Va + |w|)."""
    fastest = flown_airspeed(state) + math.hypot(state.wind_north_mps, state.wind_east_mps)
    return g.join_margin * fastest * fastest / (GRAVITY_MPS2 * math.tan(g.bank_max_rad))


def approach_angle(
    ed: float, g: LyapunovGains, radius_m: float, arc_radius_m: float | None = None
) -> tuple[float, float]:
    """(delta, d delta / d e_d): linear at the path, an arc, then psi_a. The linear part ends
    where its demand reaches Vg / radius_m; the arc beyond it has radius ``arc_radius_m``
    (radius_m when None; longer on the inside of a curve)."""
    k0 = g.psi_a_rad * g.k_delta_1pm
    sign = 1.0 if ed >= 0.0 else -1.0
    x = abs(ed)
    if k0 * radius_m * math.sin(g.psi_a_rad) <= 1.0:  # gentle enough: no arc needed
        if k0 * x < g.psi_a_rad:
            return -k0 * ed, -k0
        return -sign * g.psi_a_rad, 0.0
    delta1 = math.asin(1.0 / (k0 * radius_m))
    x1 = delta1 / k0
    if x <= x1:
        return -k0 * ed, -k0
    arc = radius_m if arc_radius_m is None else arc_radius_m
    cos_delta = math.cos(delta1) - (x - x1) / arc
    if cos_delta <= math.cos(g.psi_a_rad):
        return -sign * g.psi_a_rad, 0.0
    d = math.acos(cos_delta)
    return -sign * d, -1.0 / (arc * math.sin(d))


def lyapunov_value(es: float, ed: float, angle_rad: float, g: LyapunovGains) -> float:
    """V for the errors and the angle term a (``ParticleMemory.angle_rad``) on its branch."""
    return 0.5 * ed * ed + 0.5 * es * es + 0.5 / g.gamma * angle_rad * angle_rad


def _cos_extremes(lo: float, hi: float) -> tuple[float, float]:
    """(min, max) of cos over [lo, hi]."""
    has_top = math.floor(hi / math.tau) >= math.ceil(lo / math.tau)
    has_bottom = math.floor((hi - math.pi) / math.tau) >= math.ceil((lo - math.pi) / math.tau)
    ends = (math.cos(lo), math.cos(hi))
    return (-1.0 if has_bottom else min(ends)), (1.0 if has_top else max(ends))


def _acquire(raw: float, psi_e: float, ed: float, radius_m: float, kappa: float) -> float:
    """The angle term at acquisition: the shorter turn, unless a full-rate turn that way
    would carry the aircraft across the path (by more than CROSSING_TOLERANCE_M) or deep
    into a curve (past INSIDE_CURVE_FRACTION of its radius, toward its centre, at any point
    of the turn) and the other way would not: then the longer turn, away first."""
    a = wrap_pi(raw)
    if abs(a) < 0.5 * math.pi:
        return a

    # turning from psi~ to psi~ - turn at radius R moves e_d by R (cos end - cos start) for a
    # left turn (turn > 0), by the opposite for a right one
    def unwanted(turn: float) -> bool:
        way = 1.0 if turn > 0 else -1.0
        end = ed + way * radius_m * (math.cos(psi_e - turn) - math.cos(psi_e))
        crosses = abs(ed) > CROSSING_TOLERANCE_M and ed * end < 0.0 and abs(end) > CROSSING_TOLERANCE_M
        lowest, highest = _cos_extremes(min(psi_e - turn, psi_e), max(psi_e - turn, psi_e))
        toward_centre = math.copysign(1.0, kappa) * way  # the sign of cos that moves e_d inward
        swing = radius_m * ((highest if toward_centre > 0 else -lowest) - toward_centre * math.cos(psi_e))
        deepest = math.copysign(1.0, kappa) * ed + swing  # the most inward e_d over the turn
        return crosses or abs(kappa) * deepest > INSIDE_CURVE_FRACTION

    longer = a - math.copysign(math.tau, a)
    if unwanted(a) and not unwanted(longer):
        return longer
    return a


def _angle_term(raw: float, previous: float | None, psi_e: float, ed: float, radius_m: float, kappa: float) -> float:
    """a = psi~ - delta on its branch: chosen at acquisition, then continuous (a wrap of
    psi~ changes nothing) and moved by one turn only when |a| grows past pi + h from below,
    or past the longest acquisition turn (3 pi / 2) + h: a longer turn chosen at acquisition
    is kept while wind or the roll-in delay first widen it a little."""
    if previous is None:
        return _acquire(raw, psi_e, ed, radius_m, kappa)
    a = raw + math.tau * round((previous - raw) / math.tau)
    turn_limit = math.pi + BRANCH_HYSTERESIS_RAD
    grew_past = abs(a) > turn_limit >= abs(previous)
    if grew_past or abs(a) > 1.5 * math.pi + BRANCH_HYSTERESIS_RAD:
        a -= math.copysign(math.tau, a)
    return a


def _wind_along_across(state: GuidanceState, course_rad: float) -> tuple[float, float]:
    """The wind along ``course_rad`` and across it (+ blowing to its right)."""
    wn, we = state.wind_north_mps, state.wind_east_mps
    c, s = math.cos(course_rad), math.sin(course_rad)
    return wn * c + we * s, -wn * s + we * c


def _course_airspeed(w_along: float, w_cross: float, g: LyapunovGains) -> float:
    """The least airspeed the law asks for to move along a course with this wind along and
    across it: LYA_GSP_MIN over the ground, plus FEASIBILITY_BUFFER_MPS."""
    return math.hypot(w_cross, max(g.min_ground_speed_mps - w_along, 0.0)) + FEASIBILITY_BUFFER_MPS


def _curve_airspeed(state: GuidanceState, kappa: float, tangent_rad: float, bank_rad: float) -> float:
    """The fastest airspeed at which a curve of curvature ``kappa`` along ``tangent_rad`` is
    flown at a fraction of the bank limit in the current wind. On the curve the ground speed
    is w_along + sqrt(Va^2 - w_cross^2) and the bank atan(Vg^2 kappa / g) (the crab term is
    left out: it lowers Va)."""
    wind_ratio = min(math.hypot(state.wind_north_mps, state.wind_east_mps) / flown_airspeed(state), 1.0)
    fraction = SPEED_BANK_FRACTION_CALM - SPEED_BANK_FRACTION_PER_WIND * wind_ratio
    lateral = GRAVITY_MPS2 * math.tan(fraction * bank_rad)
    w_along, w_cross = _wind_along_across(state, tangent_rad)
    ground = math.sqrt(lateral / kappa)  # the fastest ground speed round this curve
    return math.hypot(max(ground - w_along, 0.0), w_cross)


def _slowed_airspeed(airspeed: float, seconds: float, c: float) -> float:
    """The airspeed ``seconds`` after slowing from ``airspeed`` at dV/dt = -c V^2 (0 where
    it follows at once, c inf: the floor then stands alone)."""
    if math.isinf(c):
        return 0.0
    return airspeed / (1.0 + c * airspeed * max(seconds, 0.0))


def _airspeed_before(target: float, seconds: float, c: float) -> float:
    """The fastest airspeed from which ``target`` is reached in ``seconds`` at dV/dt = -c V^2."""
    if math.isinf(c) or seconds <= 0.0:
        return target
    left = 1.0 - c * target * seconds
    return target / left if left > 0.0 else math.inf


def _preview_seconds(state: GuidanceState) -> float:
    """How far ahead the preview reads: PREVIEW_S where the airspeed follows at once, else the
    time to slow from the flown airspeed to the least, plus SPEED_LEAD_S (capped)."""
    c = state.slowing_per_m
    if math.isinf(c):
        return PREVIEW_S
    least = max(state.least_airspeed_mps, 1.0) if math.isfinite(state.least_airspeed_mps) else 1.0
    airspeed = max(flown_airspeed(state), least)
    braking = (1.0 / least - 1.0 / airspeed) / c if c > 0.0 else PREVIEW_MAX_S
    return min(max(braking + SPEED_LEAD_S, PREVIEW_S), PREVIEW_MAX_S)


def _curvature_airspeed(state: GuidanceState, path: Path, t: float, speed_m_per_t: float, g: LyapunovGains) -> float:
    """The fastest airspeed to fly now so that the path ahead is flown within its
    ``_curve_airspeed`` at each previewed point: the speed loop slows at dV/dt = -c V^2
    (``slowing_per_m``) and reaches each point's airspeed SPEED_LEAD_S before it; where it
    follows at once (c inf), each point's own airspeed. The points are walked along the path
    at the ground speed (a parameter step read at the particle alone under-reached the
    figure eight's tight ends by a fifth). inf on a straight path."""
    horizon = _preview_seconds(state)
    points = max(round(horizon / PREVIEW_SPACING_S), 1)
    step = max(state.ground_speed_mps, 1.0) * horizon / points  # metres of path between points
    c = state.slowing_per_m
    fastest = math.inf
    q = path.at(t)
    for i in range(points + 1):
        kappa = abs(q.curvature_1pm)
        if kappa >= 1e-9:
            curve = _curve_airspeed(state, kappa, q.tangent_rad, g.bank_max_rad)
            fastest = min(fastest, _airspeed_before(curve, horizon * i / points - SPEED_LEAD_S, c))
        t = path.bound(t + step / max(q.speed_m_per_t, MIN_PARAM_SPEED))
        q = path.at(t)
    return fastest


def _bank_shortfall_ahead(state: GuidanceState, path: Path, t: float, g: LyapunovGains) -> tuple[float, float] | None:
    """The first stretch within SHORTFALL_HORIZON_S ahead that the whole bank cannot turn at
    the least airspeed, as (seconds until it begins, 0 when the particle is in it; the offset
    that centres the swing it causes, signed as e_d), or None. The airspeed there is the least,
    or what the flown airspeed slows to by then where that is faster (a plan not met is seen
    here). See the module docstring."""
    floor, flown, c = state.least_airspeed_mps, state.airspeed_mps, state.slowing_per_m
    lateral_max = GRAVITY_MPS2 * math.tan(g.bank_max_rad)
    ground = max(state.ground_speed_mps, 1.0)
    begins, side = -1.0, 0.0
    swing_rate = swing = growth_rate = growth = 0.0
    for i in range(int(SHORTFALL_HORIZON_S / SHORTFALL_STEP_S) + 1):
        q = path.at(t)
        least = max(floor, _slowed_airspeed(flown, i * SHORTFALL_STEP_S, c))
        w_along, w_cross = _wind_along_across(state, q.tangent_rad)
        kappa = abs(q.curvature_1pm)
        deficit = 0.0
        if kappa > 0.0 and least > abs(w_cross) and _course_airspeed(w_along, w_cross, g) <= least:
            along = math.sqrt(least * least - w_cross * w_cross)  # the airspeed on its floor, along the path
            ground = w_along + along
            deficit = ground * ground * kappa - lateral_max * along / least
        if deficit > 0.0:
            if begins < 0.0:
                begins, side = i * SHORTFALL_STEP_S, math.copysign(1.0, q.curvature_1pm)
            swing_rate += deficit * SHORTFALL_STEP_S
            swing += swing_rate * SHORTFALL_STEP_S
            growth_rate += ground * ground * kappa * kappa * SHORTFALL_STEP_S
            growth += growth_rate * SHORTFALL_STEP_S
        elif begins >= 0.0:
            break
        t = path.bound(t + ground * SHORTFALL_STEP_S / max(q.speed_m_per_t, MIN_PARAM_SPEED))
    if begins < 0.0:
        return None
    return begins, side * swing / max(2.0 - growth, 1.0)


def _offset_target(shortfall: tuple[float, float] | None, previous: float) -> float:
    """The offset to move toward: the shortfall's from OFFSET_LEAD_S before its stretch (or as
    long before as it takes to reach it at OFFSET_RATE_MPS, if longer), the one it entered
    with while in it, none otherwise."""
    if shortfall is None:
        return 0.0
    begins, offset = shortfall
    if begins <= 0.0:
        return previous if previous != 0.0 else offset
    return offset if begins <= max(OFFSET_LEAD_S, abs(offset) / OFFSET_RATE_MPS) else 0.0


def guide(
    state: GuidanceState, path: Path, g: LyapunovGains, mem: ParticleMemory, dt: float
) -> tuple[GuidanceOutput, ParticleMemory]:
    p = path.at(mem.t)
    c, s = math.cos(p.tangent_rad), math.sin(p.tangent_rad)
    dn, de = state.north_m - p.north_m, state.east_m - p.east_m
    es = c * dn + s * de
    path_ed = -s * dn + c * de
    step = OFFSET_RATE_MPS * dt
    offset = mem.offset_m + max(-step, min(step, mem.offset_target_m - mem.offset_m))
    ed = path_ed - offset  # the error to the parallel curve the law tracks
    psi_e = wrap_pi(state.course_rad - p.tangent_rad)
    vg = state.ground_speed_mps
    kappa = p.curvature_1pm

    s_dot = vg * math.cos(psi_e) + g.k_s_1ps * es
    radius = join_radius_m(state, g)
    inside = kappa * ed > 0.0  # on the side of the path's centre of curvature
    arc_radius = radius / max(1.0 - radius * abs(kappa), 1.0 / INSIDE_JOIN_RADIUS_MAX) if inside else radius
    delta, d_delta = approach_angle(ed, g, radius, arc_radius)
    angle = _angle_term(psi_e - delta, mem.angle_rad, psi_e, ed, radius / g.join_margin, kappa)
    airspeed_needed = _course_airspeed(*_wind_along_across(state, p.tangent_rad + delta), g)
    ed_dot = vg * math.sin(psi_e) - kappa * es * s_dot
    ratio = _sin_ratio(delta + angle, delta)  # sin(delta + angle) = sin psi~ on every branch
    beta = -kappa * s_dot - d_delta * ed_dot + g.gamma * vg * ed * ratio
    omega = -beta - g.k_omega_1ps * angle

    cruise = state.cruise_airspeed_mps if math.isfinite(state.cruise_airspeed_mps) else state.airspeed_mps
    curve_limit, preview_in = mem.curve_airspeed_mps, mem.preview_in_s - dt
    offset_target = mem.offset_target_m
    if preview_in <= 0.0:
        curve_limit, preview_in = _curvature_airspeed(state, path, mem.t, p.speed_m_per_t, g), PREVIEW_PERIOD_S
        # not faster while the turn already takes the whole bank: that would widen it
        if abs(bank_for_course_rate(omega, state, math.pi / 2 - 1e-6)) >= g.bank_max_rad:
            curve_limit = min(curve_limit, mem.curve_airspeed_mps)
        # a curve ahead flown below the airspeed the aircraft can reach there (the least, or
        # what the flown airspeed slows to by then) may need more than the whole bank there
        floor = max(state.least_airspeed_mps, state.airspeed_mps if math.isfinite(state.slowing_per_m) else 0.0)
        shortfall = _bank_shortfall_ahead(state, path, mem.t, g) if curve_limit < floor else None
        offset_target = _offset_target(shortfall, offset_target)
    flyable = curve_limit
    if inside:  # the curve through the aircraft, parallel to the path's, is tighter still
        parallel_kappa = abs(kappa) / max(1.0 - kappa * ed, MIN_PARALLEL_FRACTION)
        depth = min(kappa * ed / INSIDE_DEPTH_FULL, 1.0)  # 0 on the path: no step as e_d changes sign
        bank = (1.0 - (1.0 - INSIDE_BANK_FRACTION) * depth) * g.bank_max_rad
        flyable = min(flyable, _curve_airspeed(state, parallel_kappa, p.tangent_rad, bank))
    want = max(min(cruise, flyable), airspeed_needed)
    # and never so slow that the wind along the heading holds the aircraft still: there the
    # course is noise, and a course that matches the command by chance turns nothing
    if state.ground_speed_mps < g.min_ground_speed_mps:
        headwind = -(
            state.wind_north_mps * math.cos(state.heading_rad) + state.wind_east_mps * math.sin(state.heading_rad)
        )
        want = max(want, g.min_ground_speed_mps + headwind)
    ask = want if want != cruise else math.nan

    if p.speed_m_per_t > MIN_PARAM_SPEED:
        t_next = path.bound(mem.t + s_dot / p.speed_m_per_t * dt)
    else:  # a stationary point of a parametric curve (q'(t) = 0): step off it along s'
        t_next = path.bound(mem.t + math.copysign(STATIONARY_STEP * (path.t_end - path.t_start), s_dot))
    out = GuidanceOutput(
        bank_rad=bank_for_course_rate(omega, state, g.bank_max_rad),
        course_rate_rps=omega,
        track_error_m=path_ed,
        along_error_m=es,
        course_error_rad=psi_e,
        reference_t=mem.t,
        reference_rate=s_dot,
        curvature_1pm=kappa,
        airspeed_ref_mps=ask,
    )
    return out, ParticleMemory(t_next, angle, curve_limit, preview_in, offset_target, offset)
