"""Shortest Dubins paths: the time-optimal lower bound on joining a path (docs/law.md, section 7).

The six words (LSL, RSR, LSR, RSL, RLR, LRL) are evaluated in the normalised closed form
(turn radius 1); each candidate is then integrated segment by segment and kept only if it
really ends at the goal pose, so a slip in a formula can only drop a candidate, never
report a wrong length. Frame: x north, y east, heading from north toward east.
"""

from __future__ import annotations

import math

__all__ = ["dubins_length", "join_lower_bound"]

_TAU = 2.0 * math.pi


def _mod(a: float) -> float:
    return a % _TAU


def _words(alpha: float, beta: float, d: float) -> list[tuple[str, float, float, float]]:
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    cab = math.cos(alpha - beta)
    out: list[tuple[str, float, float, float]] = []
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)
    if p2 >= 0:
        tmp = math.atan2(cb - ca, d + sa - sb)
        out.append(("LSL", _mod(-alpha + tmp), math.sqrt(p2), _mod(beta - tmp)))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)
    if p2 >= 0:
        tmp = math.atan2(ca - cb, d - sa + sb)
        out.append(("RSR", _mod(alpha - tmp), math.sqrt(p2), _mod(-beta + tmp)))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out.append(("LSR", _mod(-alpha + tmp), p, _mod(-_mod(beta) + tmp)))
    p2 = d * d - 2 + 2 * cab - 2 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(("RSL", _mod(alpha - tmp), p, _mod(beta - tmp)))
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8.0
    if abs(tmp) <= 1:
        p = _mod(_TAU - math.acos(tmp))
        t = _mod(alpha - math.atan2(ca - cb, d - sa + sb) + p / 2)
        out.append(("RLR", t, p, _mod(alpha - beta - t + p)))
    tmp = (6.0 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8.0
    if abs(tmp) <= 1:
        p = _mod(_TAU - math.acos(tmp))
        t = _mod(-alpha - math.atan2(ca - cb, d + sa - sb) + p / 2)
        out.append(("LRL", t, p, _mod(_mod(beta) - alpha - t + p)))
    return out


def _integrate(
    x: float, y: float, th: float, word: str, lengths: tuple[float, float, float]
) -> tuple[float, float, float]:
    for kind, s in zip(word, lengths, strict=True):
        if kind == "S":
            x, y = x + s * math.cos(th), y + s * math.sin(th)
        else:
            k = 1.0 if kind == "L" else -1.0
            x += k * (math.sin(th + k * s) - math.sin(th))
            y += k * (-math.cos(th + k * s) + math.cos(th))
            th += k * s
    return x, y, th


def dubins_length(start: tuple[float, float, float], goal: tuple[float, float, float], radius: float) -> float:
    """Length of the shortest Dubins path between two poses (x, y, heading)."""
    dx, dy = (goal[0] - start[0]) / radius, (goal[1] - start[1]) / radius
    d = math.hypot(dx, dy)
    phi = math.atan2(dy, dx) if d > 1e-12 else 0.0
    alpha, beta = _mod(start[2] - phi), _mod(goal[2] - phi)
    best = math.inf
    for word, t, p, q in _words(alpha, beta, d):
        x, y, th = _integrate(0.0, 0.0, alpha, word, (t, p, q))
        err = math.hypot(x - d, y) + abs(math.remainder(th - beta, _TAU))
        if err < 1e-6 * max(1.0, d):
            best = min(best, t + p + q)
    return best * radius


def join_lower_bound(start: tuple[float, float, float], path, radius: float, samples: int = 2000) -> float:
    """Shortest Dubins length from ``start`` to any sampled path point arriving along its
    tangent (path points every (t_end - t_start)/samples)."""
    best = math.inf
    span = path.t_end - path.t_start
    for i in range(samples + 1):
        p = path.at(path.t_start + span * i / samples)
        best = min(best, dubins_length(start, (p.north_m, p.east_m, p.tangent_rad), radius))
    return best
