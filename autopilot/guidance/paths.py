"""Desired paths in the local north/east frame, in their own parameter t.

Theory of operation
-------------------
Every path maps a parameter ``t`` in ``[t_start, t_end]`` to a :class:`PathPoint`: position
(north, east metres), tangent angle ``atan2(east', north')`` (a course, clockwise from north),
signed curvature (positive = bending right, i.e. clockwise seen from above) and parameter
speed ``|dq/dt|`` in metres per unit t, which turns the particle's arc-length rate into
``dt/dtime``. Lines, circles, sinusoids and the lemniscate are analytic. Waypoint lists are
straight legs joined by tangent arcs, parametrised by arc length. A user-given parametric
curve takes its derivatives by a five-point central difference (error O(h^4); a test
compares it with the analytic circle).

Closed paths (circle, lemniscate, closed parametric) wrap t; open paths clamp it, so a
virtual particle that reaches an end stops there and the mission layer decides what follows.
``nearest`` finds the closest point (global over a sample table, or locally around a hint),
which the L1, NPFG and vector-field baselines need. ``foot_points`` lists every local nearest
point (one per branch facing the aircraft: a figure eight beside its crossing has two) and
``foot_below`` the one a particle slides down to from a given t; the Lyapunov law reads them
to choose the branch it starts on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from autopilot.guidance.expr import ExpressionError, compile_expression

__all__ = [
    "PathPoint",
    "Path",
    "Line",
    "Circle",
    "Sinusoid",
    "Lemniscate",
    "Waypoints",
    "Parametric",
    "PathSpecError",
    "path_from_spec",
    "path_types",
]

_SAMPLES = 2000
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class PathSpecError(ValueError):
    """A path description is incomplete or inconsistent; the message names the field."""


@dataclass(frozen=True, slots=True)
class PathPoint:
    north_m: float
    east_m: float
    tangent_rad: float
    curvature_1pm: float
    speed_m_per_t: float


class Path:
    """Base of all paths: parameter domain, wrapping/clamping and nearest-point search."""

    t_start: float = 0.0
    t_end: float = 1.0
    closed: bool = False

    def at(self, t: float) -> PathPoint:
        raise NotImplementedError

    def position(self, t: float) -> tuple[float, float]:
        p = self.at(t)
        return p.north_m, p.east_m

    def bound(self, t: float) -> float:
        """Wrap t on a closed path, clamp it on an open one."""
        if self.closed:
            span = self.t_end - self.t_start
            return self.t_start + (t - self.t_start) % span
        return min(max(t, self.t_start), self.t_end)

    def at_end(self, t: float) -> bool:
        return not self.closed and t >= self.t_end

    def sample_table(self) -> list[tuple[float, float, float]]:
        """(t, north, east) at _SAMPLES even steps of t (the last one too on an open path)."""
        table = getattr(self, "_table", None)
        if table is None:
            span = self.t_end - self.t_start
            n = _SAMPLES
            table = [
                (t, *self.position(t))
                for t in (self.t_start + span * i / n for i in range(n + (0 if self.closed else 1)))
            ]
            object.__setattr__(self, "_table", table)
        return table

    def nearest(self, north_m: float, east_m: float, t_hint: float | None = None) -> float:
        """Parameter of the closest path point: global over the sample table, or (given a
        hint) over a window around the hint that widens with the distance from the path."""
        if t_hint is None:
            best = min(self.sample_table(), key=lambda s: (s[1] - north_m) ** 2 + (s[2] - east_m) ** 2)
            return self.nearest_around(best[0], north_m, east_m)
        hint = self.at(t_hint)
        speed = max(hint.speed_m_per_t, 1e-9)
        reach = max(60.0, 0.6 * math.hypot(hint.north_m - north_m, hint.east_m - east_m))
        half = min(reach / speed, (self.t_end - self.t_start) / 4)
        candidates = [self.bound(t_hint + half * (k / 6.0)) for k in range(-6, 7)]
        centre = min(candidates, key=lambda t: self.distance2(t, north_m, east_m))
        return self._golden(centre - half / 6.0, centre + half / 6.0, north_m, east_m)

    def foot_points(self, north_m: float, east_m: float) -> list[float]:
        """Parameters of every local minimum of the distance to a point (the foot of a
        perpendicular, or an end of an open path): one per branch the point faces, the
        global nearest among them. From the sample table, each refined like ``nearest``."""
        d2 = self._table_dist2(north_m, east_m)
        return [self._refine(i, north_m, east_m) for i in range(len(d2)) if self._is_table_minimum(d2, i)]

    def foot_below(self, t: float, north_m: float, east_m: float) -> float:
        """The foot point reached by walking down the distance from the point along the path
        from ``t``: the one a particle at ``t`` that closes its along-track error settles on."""
        d2 = self._table_dist2(north_m, east_m)
        n = len(d2)
        span = self.t_end - self.t_start
        i = round((self.bound(t) - self.t_start) / span * _SAMPLES)
        i = i % n if self.closed else min(i, n - 1)
        for _ in range(n):
            if self._is_table_minimum(d2, i):
                break
            left, right = (i - 1) % n, (i + 1) % n
            if not self.closed:
                left, right = max(i - 1, 0), min(i + 1, n - 1)
            i = left if d2[left] < d2[right] else right
        return self._refine(i, north_m, east_m)

    def _table_dist2(self, north_m: float, east_m: float) -> list[float]:
        return [(n - north_m) ** 2 + (e - east_m) ** 2 for _, n, e in self.sample_table()]

    def _is_table_minimum(self, d2: list[float], i: int) -> bool:
        last = len(d2) - 1
        before = d2[i - 1] if i > 0 else (d2[last] if self.closed else math.inf)
        after = d2[i + 1] if i < last else (d2[0] if self.closed else math.inf)
        return d2[i] < before and d2[i] <= after

    def _refine(self, i: int, north_m: float, east_m: float) -> float:
        return self.nearest_around(self.sample_table()[i][0], north_m, east_m)

    def nearest_around(self, t: float, north_m: float, east_m: float) -> float:
        """The closest point within one sample-table step of ``t``."""
        step = (self.t_end - self.t_start) / _SAMPLES
        return self._golden(t - step, t + step, north_m, east_m)

    def distance2(self, t: float, north_m: float, east_m: float) -> float:
        """Squared distance from the path point at ``t`` (wrapped or clamped) to a point."""
        n, e = self.position(self.bound(t))
        return (n - north_m) ** 2 + (e - east_m) ** 2

    def _golden(self, a: float, b: float, north_m: float, east_m: float) -> float:
        c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        fc, fd = self.distance2(c, north_m, east_m), self.distance2(d, north_m, east_m)
        for _ in range(30):
            if fc < fd:
                b, d, fd = d, c, fc
                c = b - _GOLDEN * (b - a)
                fc = self.distance2(c, north_m, east_m)
            else:
                a, c, fc = c, d, fd
                d = a + _GOLDEN * (b - a)
                fd = self.distance2(d, north_m, east_m)
        return self.bound(0.5 * (a + b))


def _curve_point(n: float, e: float, dn: float, de: float, ddn: float, dde: float) -> PathPoint:
    speed2 = dn * dn + de * de
    speed = math.sqrt(speed2)
    kappa = (dn * dde - de * ddn) / (speed2 * speed) if speed > 1e-12 else 0.0
    return PathPoint(n, e, math.atan2(de, dn), kappa, speed)


class Line(Path):
    """Straight line from an origin along a bearing; t is the distance along it in metres."""

    def __init__(
        self, north_m: float = 0.0, east_m: float = 0.0, bearing_deg: float = 0.0, length_m: float = 10_000.0
    ) -> None:
        if not length_m > 0:
            raise PathSpecError(f"line length_m must be positive, got {length_m}")
        self.n0, self.e0 = float(north_m), float(east_m)
        self.bearing = math.radians(bearing_deg)
        self._c, self._s = math.cos(self.bearing), math.sin(self.bearing)
        self.t_start, self.t_end = 0.0, float(length_m)

    def at(self, t: float) -> PathPoint:
        return PathPoint(self.n0 + t * self._c, self.e0 + t * self._s, self.bearing, 0.0, 1.0)

    def position(self, t: float) -> tuple[float, float]:
        return self.n0 + t * self._c, self.e0 + t * self._s

    def nearest(self, north_m: float, east_m: float, t_hint: float | None = None) -> float:
        return self.bound((north_m - self.n0) * self._c + (east_m - self.e0) * self._s)


class Circle(Path):
    """Circle about a centre; t is the angle from north of the radius vector."""

    closed = True

    def __init__(
        self, north_m: float = 0.0, east_m: float = 0.0, radius_m: float = 200.0, clockwise: bool = True
    ) -> None:
        if not radius_m > 0:
            raise PathSpecError(f"circle radius_m must be positive, got {radius_m}")
        self.cn, self.ce, self.radius = float(north_m), float(east_m), float(radius_m)
        self.sign = 1.0 if clockwise else -1.0
        self.t_start, self.t_end = 0.0, 2.0 * math.pi

    def at(self, t: float) -> PathPoint:
        c, s, r, k = math.cos(t), math.sin(t), self.radius, self.sign
        return PathPoint(self.cn + r * c, self.ce + k * r * s, math.atan2(k * c, -s), k / r, r)

    def position(self, t: float) -> tuple[float, float]:
        return self.cn + self.radius * math.cos(t), self.ce + self.sign * self.radius * math.sin(t)

    def nearest(self, north_m: float, east_m: float, t_hint: float | None = None) -> float:
        return self.bound(math.atan2(self.sign * (east_m - self.ce), north_m - self.cn))

    def foot_points(self, north_m: float, east_m: float) -> list[float]:
        return [self.nearest(north_m, east_m)]


class _AxisCurve(Path):
    """A curve (u(t), v(t)) drawn in axes rotated to a bearing: u along it, v to its right."""

    def __init__(self, north_m: float, east_m: float, bearing_deg: float) -> None:
        self.n0, self.e0 = float(north_m), float(east_m)
        b = math.radians(bearing_deg)
        self._c, self._s = math.cos(b), math.sin(b)

    def _uv(self, t: float) -> tuple[float, float, float, float, float, float]:
        raise NotImplementedError

    def at(self, t: float) -> PathPoint:
        u, v, du, dv, ddu, ddv = self._uv(t)
        c, s = self._c, self._s
        return _curve_point(
            self.n0 + u * c - v * s,
            self.e0 + u * s + v * c,
            du * c - dv * s,
            du * s + dv * c,
            ddu * c - ddv * s,
            ddu * s + ddv * c,
        )

    def position(self, t: float) -> tuple[float, float]:
        u, v = self._uv(t)[:2]
        return self.n0 + u * self._c - v * self._s, self.e0 + u * self._s + v * self._c


class Sinusoid(_AxisCurve):
    """v = A sin(2 pi u / wavelength) along an axis of the given bearing; t = u in metres."""

    def __init__(
        self,
        amplitude_m: float = 100.0,
        wavelength_m: float = 1200.0,
        length_m: float = 4800.0,
        bearing_deg: float = 0.0,
        north_m: float = 0.0,
        east_m: float = 0.0,
    ) -> None:
        super().__init__(north_m, east_m, bearing_deg)
        if not wavelength_m > 0 or not length_m > 0:
            raise PathSpecError("sinusoid wavelength_m and length_m must be positive")
        self.amplitude, self.k = float(amplitude_m), 2.0 * math.pi / wavelength_m
        self.t_start, self.t_end = 0.0, float(length_m)

    def _uv(self, t: float) -> tuple[float, float, float, float, float, float]:
        a, k = self.amplitude, self.k
        s, c = math.sin(k * t), math.cos(k * t)
        return t, a * s, 1.0, a * k * c, 0.0, -a * k * k * s


class Lemniscate(_AxisCurve):
    """Lemniscate of Gerono (a figure eight): u = a sin t, v = a sin t cos t."""

    closed = True

    def __init__(
        self, size_m: float = 400.0, bearing_deg: float = 0.0, north_m: float = 0.0, east_m: float = 0.0
    ) -> None:
        super().__init__(north_m, east_m, bearing_deg)
        if not size_m > 0:
            raise PathSpecError(f"lemniscate size_m must be positive, got {size_m}")
        self.size = float(size_m)
        self.t_start, self.t_end = 0.0, 2.0 * math.pi

    def _uv(self, t: float) -> tuple[float, float, float, float, float, float]:
        a = self.size
        s, c, s2, c2 = math.sin(t), math.cos(t), math.sin(2 * t), math.cos(2 * t)
        return a * s, 0.5 * a * s2, a * c, a * c2, -a * s, -2.0 * a * s2


class Parametric(Path):
    """north = x(t), east = y(t) from safe expressions; derivatives by 5-point differences."""

    def __init__(self, x: str, y: str, t0: float = 0.0, t1: float = 1.0, closed: bool = False) -> None:
        if not t1 > t0:
            raise PathSpecError(f"parametric path needs t1 > t0, got t0={t0}, t1={t1}")
        try:
            self._x, self._y = compile_expression(x), compile_expression(y)
        except ExpressionError as err:
            raise PathSpecError(f"parametric path: {err}") from None
        self.t_start, self.t_end, self.closed = float(t0), float(t1), bool(closed)
        self._h = (t1 - t0) * 1e-4
        for i in range(11):
            t = t0 + (t1 - t0) * i / 10
            try:
                self.at(t)
            except ExpressionError as err:
                raise PathSpecError(f"parametric path: {err}") from None

    def position(self, t: float) -> tuple[float, float]:
        return self._x(t), self._y(t)

    def at(self, t: float) -> PathPoint:
        h = self._h
        xs = [self._x(t + k * h) for k in (-2, -1, 0, 1, 2)]
        ys = [self._y(t + k * h) for k in (-2, -1, 0, 1, 2)]

        def d1(f: list[float]) -> float:
            return (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * h)

        def d2(f: list[float]) -> float:
            return (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * h * h)

        return _curve_point(xs[2], ys[2], d1(xs), d1(ys), d2(xs), d2(ys))


@dataclass(frozen=True, slots=True)
class _Segment:
    s0: float  # arc length at the segment start
    length: float
    n0: float  # start point (line) or centre (arc)
    e0: float
    angle0: float  # bearing (line) or start angle of the radius vector (arc)
    radius: float  # 0 for a line
    turn: float  # +1 right, -1 left (arc only)

    def at(self, s: float) -> PathPoint:
        if self.radius == 0.0:
            return PathPoint(
                self.n0 + s * math.cos(self.angle0), self.e0 + s * math.sin(self.angle0), self.angle0, 0.0, 1.0
            )
        a = self.angle0 + self.turn * s / self.radius
        n = self.n0 + self.radius * math.cos(a)
        e = self.e0 + self.radius * math.sin(a)
        tangent = math.remainder(a + self.turn * math.pi / 2, math.tau)
        return PathPoint(n, e, tangent, self.turn / self.radius, 1.0)


class Waypoints(Path):
    """Straight legs between waypoints joined by tangent arcs of ``radius_m``; t = arc length."""

    def __init__(self, points: Sequence[Sequence[float]], radius_m: float = 100.0) -> None:
        pts = [(float(p[0]), float(p[1])) for p in points]
        if len(pts) < 2:
            raise PathSpecError("a waypoint path needs at least two waypoints")
        for a, b in zip(pts, pts[1:], strict=False):
            if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:
                raise PathSpecError(f"waypoints {a} and {b} coincide")
        if not radius_m > 0:
            raise PathSpecError(f"waypoint turn radius_m must be positive, got {radius_m}")
        self.waypoints = pts
        self.segments: list[_Segment] = []
        bearings = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in zip(pts, pts[1:], strict=False)]
        lengths = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:], strict=False)]
        cut = [0.0] * len(pts)  # tangent distance taken off the legs at each waypoint
        turns = [0.0] * len(pts)
        for i in range(1, len(pts) - 1):
            turn = math.remainder(bearings[i] - bearings[i - 1], math.tau)
            turns[i] = turn
            cut[i] = radius_m * math.tan(abs(turn) / 2)
        for i in range(len(lengths)):
            if cut[i] + cut[i + 1] > lengths[i] + 1e-9:
                raise PathSpecError(f"leg {i + 1} ({lengths[i]:.1f} m) is too short for {radius_m:.0f} m turns")
        s = 0.0
        for i, (a, brg, length) in enumerate(zip(pts, bearings, lengths, strict=False)):
            start_n = a[0] + cut[i] * math.cos(brg)
            start_e = a[1] + cut[i] * math.sin(brg)
            straight = length - cut[i] - cut[i + 1]
            if straight > 1e-9:
                self.segments.append(_Segment(s, straight, start_n, start_e, brg, 0.0, 0.0))
                s += straight
            turn = turns[i + 1] if i + 1 < len(pts) - 1 else 0.0
            if abs(turn) > 1e-9:
                side = 1.0 if turn > 0 else -1.0
                tn = pts[i + 1][0] - cut[i + 1] * math.cos(brg)
                te = pts[i + 1][1] - cut[i + 1] * math.sin(brg)
                normal = brg + side * math.pi / 2
                cn, ce = tn + radius_m * math.cos(normal), te + radius_m * math.sin(normal)
                arc = radius_m * abs(turn)
                self.segments.append(_Segment(s, arc, cn, ce, normal + math.pi, radius_m, side))
                s += arc
        self.t_start, self.t_end = 0.0, s

    def segment_index(self, t: float) -> int:
        t = self.bound(t)
        lo, hi = 0, len(self.segments) - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if self.segments[mid].s0 <= t:
                lo = mid
            else:
                hi = mid - 1
        return lo

    def at(self, t: float) -> PathPoint:
        seg = self.segments[self.segment_index(t)]
        return seg.at(self.bound(t) - seg.s0)


_REQUIRED = {
    "line": {"bearing_deg"},
    "circle": {"radius_m"},
    "sinusoid": {"amplitude_m", "wavelength_m", "length_m"},
    "lemniscate": {"size_m"},
    "waypoints": {"points"},
    "parametric": {"x", "y", "t0", "t1"},
}
_OPTIONAL = {
    "line": {"north_m", "east_m", "length_m"},
    "circle": {"north_m", "east_m", "clockwise"},
    "sinusoid": {"bearing_deg", "north_m", "east_m"},
    "lemniscate": {"bearing_deg", "north_m", "east_m"},
    "waypoints": {"radius_m"},
    "parametric": {"closed"},
}
_BUILDERS: dict[str, Any] = {
    "line": Line,
    "circle": Circle,
    "sinusoid": Sinusoid,
    "lemniscate": Lemniscate,
    "waypoints": Waypoints,
    "parametric": Parametric,
}


def path_types() -> dict[str, tuple[frozenset[str], frozenset[str], type]]:
    """Each ``[path]`` type: its required keys, its optional keys and the class it builds."""
    return {kind: (frozenset(_REQUIRED[kind]), frozenset(_OPTIONAL[kind]), cls) for kind, cls in _BUILDERS.items()}


def path_from_spec(spec: Mapping[str, Any]) -> Path:
    """Build a path from a ``[path]`` table; unknown or missing keys are a PathSpecError."""
    if "type" not in spec:
        raise PathSpecError(f"[path] needs 'type', one of {', '.join(_BUILDERS)}")
    kind = spec["type"]
    if kind not in _BUILDERS:
        raise PathSpecError(f"[path] type {kind!r} unknown; expected one of {', '.join(_BUILDERS)}")
    fields = {k: v for k, v in spec.items() if k != "type"}
    missing = _REQUIRED[kind] - fields.keys()
    if missing:
        raise PathSpecError(f"[path] type {kind} needs {', '.join(sorted(missing))}")
    unknown = fields.keys() - _REQUIRED[kind] - _OPTIONAL[kind]
    if unknown:
        allowed = ", ".join(sorted(_REQUIRED[kind] | _OPTIONAL[kind]))
        raise PathSpecError(f"[path] unknown key(s) {', '.join(sorted(unknown))} for {kind}; allowed: {allowed}")
    for key, value in fields.items():
        expected_str = kind == "parametric" and key in ("x", "y")
        if key in ("points", "clockwise", "closed") or expected_str:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise PathSpecError(f"[path] {key} must be a finite number, got {value!r}")
    if kind == "waypoints":
        pts = fields["points"]
        if not isinstance(pts, list) or not all(
            isinstance(p, list | tuple)
            and len(p) == 2
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in p)
            for p in pts
        ):
            raise PathSpecError("[path] points must be a list of [north_m, east_m] pairs")
    try:
        return _BUILDERS[kind](**fields)
    except TypeError as err:
        raise PathSpecError(f"[path] {kind}: {err}") from None
