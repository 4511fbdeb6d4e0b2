"""The distance from the path, as every figure reads it: to the nearest point of the whole path.

A flown track moves little between samples, so each nearest point is found by projecting
onto the path from the last one (``project``: Newton steps on the along-track residual, one
path evaluation each, converging while |curvature x distance| < 1; where that fails, the
path's own search around the last point). Followed alone, that point keeps to the branch it
started on: a track that joins another branch of a figure eight would be measured from the
first one until it lay 60 m or more away. So every GLOBAL_CHECK_EVERY samples the followed
point is checked against the path's whole sample table (numpy); when a table point is
nearer, the samples since the last check are searched afresh over the whole path. Near a
crossing both branches are close, so the size of the error is continuous there; its sign is
that of the branch nearer at the moment (``sitl.runners.tracking`` reads the overshoot
against the branch joined).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.guidance.common import path_errors
from autopilot.guidance.paths import Path

__all__ = ["cross_track", "project", "GLOBAL_CHECK_EVERY"]

GLOBAL_CHECK_EVERY = 10  # samples between checks of the followed point against the whole path
REFINED_SAMPLES = 8  # nearest table points refined when the whole path is searched
PROJECTION_STEPS = 8  # Newton steps along the tangent from the last sample's nearest point...
PROJECTION_TOL_M = 1e-4  # ...until the along-track residual is this small
PROJECTION_MAX_BEND = 0.5  # |curvature x distance| above which the path's own search is used


def project(path: Path, north_m: float, east_m: float, t: float) -> float:
    """The nearest point of the branch through ``t`` (the last sample's nearest point)."""
    for _ in range(PROJECTION_STEPS):
        p = path.at(t)
        dn, de = north_m - p.north_m, east_m - p.east_m
        c, s = math.cos(p.tangent_rad), math.sin(p.tangent_rad)
        along, cross = dn * c + de * s, de * c - dn * s
        if abs(p.curvature_1pm * cross) > PROJECTION_MAX_BEND:
            return path.nearest(north_m, east_m, t)
        if abs(along) < PROJECTION_TOL_M:
            return t
        t_next = path.bound(t + along / max(p.speed_m_per_t, 1e-9))
        if t_next == t:  # clamped at an open path's end
            return t
        t = t_next
    return t


class _Table:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.t, self.north, self.east = np.asarray(path.sample_table(), dtype=float).T

    def nearest_sample(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(parameter, squared distance) of the nearest table point."""
        d2 = (self.north - north_m) ** 2 + (self.east - east_m) ** 2
        i = int(np.argmin(d2))
        return float(self.t[i]), float(d2[i])

    def nearest(self, north_m: float, east_m: float) -> float:
        """The nearest path point: refined around each of the REFINED_SAMPLES nearest table
        points (beside a crossing the nearest sample may lie on the other branch than the
        nearest point)."""
        d2 = (self.north - north_m) ** 2 + (self.east - east_m) ** 2
        count = min(REFINED_SAMPLES, len(d2))
        candidates = [
            self.path.nearest_around(float(self.t[i]), north_m, east_m) for i in np.argpartition(d2, count - 1)[:count]
        ]
        return min(candidates, key=lambda t: self.path.distance2(t, north_m, east_m))


def cross_track(path: Path, north_m: Sequence[float], east_m: Sequence[float]) -> tuple[list[float], list[float]]:
    """(cross-track error, + right of the path, and the nearest point's parameter) at each
    sampled position."""
    table = _Table(path)
    hints: list[float] = []
    for i, (n, e) in enumerate(zip(north_m, east_m, strict=True)):
        if not hints:
            hints.append(table.nearest(n, e))
            continue
        hint = project(path, n, e, hints[-1])
        if i % GLOBAL_CHECK_EVERY == 0 and table.nearest_sample(n, e)[1] < path.distance2(hint, n, e) - 1e-9:
            first = max(i - GLOBAL_CHECK_EVERY + 1, 1)
            hints[first:] = [table.nearest(north_m[j], east_m[j]) for j in range(first, i)]
            hint = table.nearest(n, e)
        hints.append(hint)
    xtrack = []
    for n, e, t in zip(north_m, east_m, hints, strict=True):
        p = path.at(t)
        xtrack.append(path_errors(n, e, p.north_m, p.east_m, p.tangent_rad)[1])
    return xtrack, hints


def particle_end_s(
    path: Path, t_s: Sequence[float], particle_t: Sequence[float], following: Sequence[bool] | None = None
) -> float | None:
    """When the law's particle (its own place on the path, ``particle_t`` at ``t_s``) first
    reached the end of an open path, or the flight stopped following the path after it had
    begun (``following``: per sample, the daemon flies the path: its mission layer loiters at
    the end, between two log samples); None on a closed path followed to the last sample. The
    flight's progress, not the geometry's nearest point: a path whose end lies near its start
    (a closing box) is nearest its end at the start, yet the particle is at its beginning."""
    begun = False
    for i, (t, p) in enumerate(zip(t_s, particle_t, strict=True)):
        on_path = following is None or following[i]
        if begun and not on_path:
            return t
        begun = begun or on_path
        if on_path and math.isfinite(p) and path.at_end(p):
            return t
    return None
