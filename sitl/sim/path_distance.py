"""The distance from the path, as every figure reads it: to the nearest point of the whole path.

Found afresh at each sample (numpy over the path's sample table, then the path's own
refinement within one table step), never by following the last nearest point: a track that
joins another branch of a figure eight is measured from the branch it flies along, not from
the one it started near (which a followed point would keep to until it lay 60 m or more
away). Near a crossing both branches are close, so the size of the error is continuous there;
its sign is that of the branch nearer at the moment.
"""

from __future__ import annotations

import numpy as np

from autopilot.guidance.common import path_errors
from autopilot.guidance.paths import Path

__all__ = ["PathDistance"]


class PathDistance:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._t, self._north, self._east = np.asarray(path.sample_table(), dtype=float).T

    def nearest(self, north_m: float, east_m: float) -> float:
        """Parameter of the nearest path point."""
        i = int(np.argmin((self._north - north_m) ** 2 + (self._east - east_m) ** 2))
        return self.path.nearest_around(float(self._t[i]), north_m, east_m)

    def cross_track(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(cross-track error, + right of the path, and the nearest point's parameter)."""
        t = self.nearest(north_m, east_m)
        p = self.path.at(t)
        return path_errors(north_m, east_m, p.north_m, p.east_m, p.tangent_rad)[1], t
