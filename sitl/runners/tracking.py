"""What "joined", "held" and "overshoot" mean, once, for the kinematic and the 6-DoF grounds.

Every figure is computed from a sampled cross-track error x(t) (+ right of the path) over
path-following time only: the caller cuts the series at ``path_end_s`` (the end of an open
path, after which the mission layer loiters) before asking. x is the distance from the
nearest point of the whole path (``cross_track``, ``sitl.sim.path_distance``), so a flight
that joins another branch of a figure eight is measured from the branch it flies.

* joined: the first time after which |x| stays within ``JOIN_TOLERANCE_M`` for
  ``JOIN_HOLD_S`` (``join_time``).
* held: joined, and after the join |x| never exceeds the bound for the wind the flight had
  (``held_bound_m``: 5 m up to 5 m/s, 10 m at 10 m/s and above, linear between).
* overshoot: the largest excursion past the path on the crossing that ends the approach.
  The approach starts at the farthest sample from the path before the join (a start far off, or the far
  end of an acquisition turn from a start on the path: a turn away that drifts a few
  metres over first is not an overshoot); the overshoot is the largest distance reached on
  the other side after it, before the aircraft is back on the approach side by more than
  the join tolerance (or the series ends). A flight that never crosses has none. Read
  against the branch joined (``branch_errors``, given the positions): the nearest point's
  side flips where it moves to another branch, far from both, which is not a crossing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from autopilot.guidance.common import GRAVITY_MPS2, path_errors, wrap_pi
from autopilot.guidance.paths import Path
from sitl.sim.path_distance import cross_track, project

__all__ = [
    "JOIN_TOLERANCE_M",
    "JOIN_HOLD_S",
    "join_time",
    "held_bound_m",
    "overshoot_m",
    "least_overshoot_m",
    "track_figures",
    "cross_track",
    "branch_errors",
]

JOIN_TOLERANCE_M = 2.0
JOIN_HOLD_S = 10.0
HELD_BOUND_CALM_M = 5.0  # up to HELD_CALM_WIND_MPS
HELD_BOUND_WINDY_M = 10.0  # from HELD_WINDY_WIND_MPS
HELD_CALM_WIND_MPS = 5.0
HELD_WINDY_WIND_MPS = 10.0


def join_time(
    t_s: Sequence[float],
    xtrack_m: Sequence[float],
    tolerance_m: float = JOIN_TOLERANCE_M,
    hold_s: float = JOIN_HOLD_S,
) -> float | None:
    """First time after which |cross-track| stays within the tolerance for ``hold_s``."""
    candidate = None
    for t, x in zip(t_s, xtrack_m, strict=True):
        if abs(x) <= tolerance_m:
            if candidate is None:
                candidate = t
            if t - candidate >= hold_s:
                return candidate
        else:
            candidate = None
    return None


def held_bound_m(wind_mps: float) -> float:
    """The cross-track bound a joined flight must keep in this wind."""
    if wind_mps <= HELD_CALM_WIND_MPS:
        return HELD_BOUND_CALM_M
    if wind_mps >= HELD_WINDY_WIND_MPS:
        return HELD_BOUND_WINDY_M
    frac = (wind_mps - HELD_CALM_WIND_MPS) / (HELD_WINDY_WIND_MPS - HELD_CALM_WIND_MPS)
    return HELD_BOUND_CALM_M + frac * (HELD_BOUND_WINDY_M - HELD_BOUND_CALM_M)


def overshoot_m(
    xtrack_m: Sequence[float], tolerance_m: float = JOIN_TOLERANCE_M, approach_samples: int | None = None
) -> float:
    """The largest excursion past the path on the crossing that ends the approach (0.0 when
    it does not cross): from the farthest of the first ``approach_samples`` samples (those
    before the join; all when None), on its side."""
    searched = len(xtrack_m) if approach_samples is None else min(approach_samples, len(xtrack_m))
    if searched == 0:
        return 0.0
    far = max(range(searched), key=lambda i: abs(xtrack_m[i]))
    if abs(xtrack_m[far]) <= tolerance_m:
        return 0.0
    side = math.copysign(1.0, xtrack_m[far])
    worst = 0.0
    for x in xtrack_m[far + 1 :]:
        past = -side * x  # > 0 on the far side
        if worst > 0.0 and past < -tolerance_m:
            break
        worst = max(worst, past)
    return worst


def track_figures(
    t_s: Sequence[float],
    xtrack_m: Sequence[float],
    wind_mps: float,
    positions: tuple[Path, Sequence[float], Sequence[float]] | None = None,
) -> dict:
    """join time, held, RMS / max after the join and overshoot of one path-following series.
    ``positions`` (the path and the samples' north, east): the overshoot is then read against
    the branch joined (``branch_errors``), not the nearest one, whose side flips where the
    nearest point moves to another branch of a figure eight, far from both."""
    jt = join_time(t_s, xtrack_m)
    after = [x for t, x in zip(t_s, xtrack_m, strict=True) if jt is not None and t >= jt]
    before = len(xtrack_m) - len(after) if jt is not None else None
    max_after = max((abs(x) for x in after), default=None)
    signed = xtrack_m
    if positions is not None and before is not None:
        signed = branch_errors(*positions, joined_index=before)
    return {
        "join_time_s": jt,
        "held": max_after is not None and max_after <= held_bound_m(wind_mps),
        "xtrack_rms_m": math.sqrt(sum(x * x for x in after) / len(after)) if after else None,
        "xtrack_max_after_join_m": max_after,
        "overshoot_m": overshoot_m(signed, approach_samples=before),
    }


def branch_errors(path: Path, north_m: Sequence[float], east_m: Sequence[float], joined_index: int) -> list[float]:
    """Cross-track error against one branch: the nearest point at sample ``joined_index``,
    followed back to the first sample and on to the last by projecting from the last one
    (``sitl.sim.path_distance.project``), never checked against the rest of the path."""
    errors = [0.0] * len(north_m)
    if not errors:
        return errors
    joined_index = min(joined_index, len(errors) - 1)
    first = cross_track(path, [north_m[joined_index]], [east_m[joined_index]])[1][0]
    for order in (range(joined_index, -1, -1), range(joined_index, len(errors))):
        hint = first
        for i in order:
            hint = project(path, north_m[i], east_m[i], hint)
            p = path.at(hint)
            errors[i] = path_errors(north_m[i], east_m[i], p.north_m, p.east_m, p.tangent_rad)[1]
    return errors


LEAST_OVERSHOOT_STEP_S = 0.05  # integration step of the full-bank turns
LEAST_OVERSHOOT_MAX_S = 120.0  # longest turn followed (a full turn takes under 40 s)


def least_overshoot_m(
    path: Path,
    start: tuple[float, float, float],
    airspeed_mps: float,
    bank_max_rad: float,
    wind_north_mps: float = 0.0,
    wind_east_mps: float = 0.0,
) -> float:
    """The overshoot no law can avoid from ``start`` (north, east, heading): the smaller, over
    a full-bank turn each way begun at once, of the distance the turn carries the aircraft past
    the path before its ground course is along the path's tangent at the nearest point (from
    there it could roll out and fly alongside). Waiting before turning only brings the
    aircraft nearer, so a turn begun at once is the best each way (roll-in taken as
    instantaneous, airspeed held). A start within the join tolerance has none."""
    north, east, heading = start
    first, _ = cross_track(path, [north], [east])
    if abs(first[0]) <= JOIN_TOLERANCE_M:
        return 0.0
    side = math.copysign(1.0, first[0])
    rate = GRAVITY_MPS2 * math.tan(bank_max_rad) / airspeed_mps
    steps = int(LEAST_OVERSHOOT_MAX_S / LEAST_OVERSHOOT_STEP_S)
    least = math.inf
    for turn in (1.0, -1.0):  # right, left
        n, e, psi, hint = north, east, heading, None
        worst, previous_error = 0.0, None
        for _ in range(steps):
            vn = airspeed_mps * math.cos(psi) + wind_north_mps
            ve = airspeed_mps * math.sin(psi) + wind_east_mps
            hint = path.nearest(n, e) if hint is None else project(path, n, e, hint)
            p = path.at(hint)
            worst = max(worst, -side * path_errors(n, e, p.north_m, p.east_m, p.tangent_rad)[1])
            course_error = wrap_pi(math.atan2(ve, vn) - p.tangent_rad)
            if previous_error is not None and turn * previous_error < 0.0 <= turn * course_error:
                break  # the course has turned onto the tangent
            previous_error = course_error
            n, e = n + vn * LEAST_OVERSHOOT_STEP_S, e + ve * LEAST_OVERSHOOT_STEP_S
            psi += turn * rate * LEAST_OVERSHOOT_STEP_S
        least = min(least, worst)
    return least
