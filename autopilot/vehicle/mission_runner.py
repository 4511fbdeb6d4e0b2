"""The mission runner: turns mission items into paths, and the flight along them into progress.

Theory of operation
-------------------
``next_leg`` walks from the current item: DO items in front of a NAV item are executed
(DO_CHANGE_SPEED through a callback, DO_JUMP with its repeat counts), and the walk is
bounded — at most one step per item plus one — so no mission can hang a cycle; a walk that
exceeds it raises :class:`MissionWalkError`, which the vehicle contains as a fault (upload
already refuses DO_JUMP cycles with no NAV item, so this is the second line).

A run of NAV_WAYPOINT items becomes one :class:`~autopilot.guidance.paths.Waypoints` path of
straight legs and WP_RADIUS tangent arcs, from the previous waypoint (or the aircraft) on.
The run ends at the last waypoint that still fits: a leg too short for the turns into and
out of it, or a reversal, ends the path *at* that waypoint, and the next run starts from it
— so every waypoint is flown and reported however short the legs or sharp the turns (the
aircraft turns round after the waypoint, as ArduPlane does). A waypoint within a metre of
the point before it is reached with it. Runs are capped at MAX_RUN waypoints so building one
stays cheap inside a 50 Hz task. Each waypoint has a mark, the path parameter at which it
is reached (``reference_t`` of the law passing it); reaching one reports MISSION_ITEM_REACHED
and moves MISSION_CURRENT on, and the leg's altitude to the next waypoint's (each waypoint is
flown at its own altitude, as ArduPlane flies each NAV item's).

Loiter items are circles (param3 radius, negative = counter-clockwise); LOITER_TIME and
LOITER_TURNS count from when the aircraft is within 30 m of the circle. NAV_TAKEOFF is a leg
of kind ``takeoff`` without a path: the mode flies the takeoff (``takeoff``) and reports the
item done at its altitude (``item_done``); NAV_LAND is a leg of kind ``land`` the mode flies
(``landing``), which never completes (the aircraft sits in it until the disarm, as
ArduPlane's). DO_LAND_START is a marker the walk passes; ``landing_start`` finds the nearest
one for an RTL, a command or a failsafe that lands. The end of the
mission and NAV_RETURN_TO_LAUNCH return a leg of kind ``rtl``: the vehicle asks the mode
machine for RTL, which sets the RTL altitude and announces it. DO_SET_HOME returns a leg of
kind ``home`` (the item reached): the vehicle moves home, and the next walk, in the moved
frame, goes on from the item after it. An item's altitude reaches a
leg above home, converted from the item's frame by the vehicle's ``alt_rel`` (the home of
the moment: a relative waypoint follows a moved home, an AMSL one stays where it is).

A new mission keeps the current item where it still exists, as ArduPilot keeps its current
index when the mission is replaced: the same route uploaded again changes nothing (the
leg in flight goes on), another route with as many items flies on from the same index,
and a shorter one that has lost the current item starts again at item 1.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from autopilot.guidance.paths import Circle, Path, PathSpecError, Waypoints
from autopilot.mission import MAX_ITEMS, Cmd, Mission, MissionItem

__all__ = ["MissionRunner", "Leg", "MissionWalkError", "MAX_RUN", "MIN_LEG_M"]

MAX_RUN = 16  # waypoints per path
MIN_LEG_M = 1.0  # a waypoint this close to the previous point is reached with it
LOITER_CAPTURE_M = 30.0
MIN_LOITER_RADIUS_M = 50.0


class MissionWalkError(RuntimeError):
    """The walk over DO items did not reach a NAV item within its bound."""


@dataclass
class Leg:
    kind: str  # "waypoints", "loiter", "rtl", "home", "takeoff", "land"
    path: Path | None = None
    alt_rel_m: float | None = None  # of the waypoint flown toward
    seqs: list[int] = field(default_factory=list)  # waypoints on the path, in order
    marks: list[float] = field(default_factory=list)  # path parameter at which each is reached
    item: MissionItem | None = None  # the loiter item
    reason: str = ""


NeFn = Callable[[MissionItem], tuple[float, float]]
AltFn = Callable[[MissionItem], float]


def _route(mission: Mission) -> tuple[MissionItem, ...]:
    """What is flown: the items after home, less the current flag a ground station sets."""
    return tuple(replace(it, current=0) for it in mission.items[1:])


class MissionRunner:
    def __init__(self) -> None:
        self.mission = Mission()
        self.index = 0
        self.jump_counts: dict[int, int] = {}
        # outbox: the link reports and drains it each poll; one walk reaches each item at most once
        self.reached: deque[int] = deque(maxlen=MAX_ITEMS + 1)
        self.history: deque[int] = deque(maxlen=512)  # every item reached, for logs and tests
        self.leg: Leg | None = None
        self.started = False  # a leg of this mission has been flown
        self._loiter_started_us: int | None = None

    def _reach(self, seq: int) -> None:
        self.reached.append(seq)
        self.history.append(seq)

    def __len__(self) -> int:
        return len(self.mission)

    @property
    def active(self) -> bool:
        """A mission to fly: home and at least one item."""
        return len(self.mission) > 1

    @property
    def complete(self) -> bool:
        """The mission was flown to its end."""
        return self.active and self.index >= len(self.mission)

    def load(self, mission: Mission) -> bool:
        """Install a mission; True when the route changed (the leg in flight must be rebuilt)."""
        if len(mission) > 1 and _route(mission) == _route(self.mission):
            self.mission = mission  # the same route again (home may differ): fly on
            return False
        keep = 1 <= self.index < len(mission)
        self.mission = mission
        if not keep:
            self.index = 1 if len(mission) > 1 else 0
            self.started = False
        self.jump_counts.clear()
        self.leg = None
        return True

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(len(self.mission), 1):
            return False
        self.index = max(seq, 1) if len(self.mission) > 1 else 0
        self.leg = None
        return True

    # --- items to paths ----------------------------------------------------------------------
    def next_leg(
        self,
        here_ne: tuple[float, float],
        item_ne: NeFn,
        wp_radius_m: float,
        loiter_radius_m: float,
        change_speed: Callable[[float], None],
        alt_rel: AltFn,
    ) -> Leg:
        items = self.mission.items
        self.started = True
        for _ in range(len(items) + 1):
            if self.index >= len(items):
                self.leg = Leg("rtl", reason="mission complete")
                return self.leg
            item = items[self.index]
            if item.command == Cmd.DO_CHANGE_SPEED:
                if item.param2 > 0:
                    change_speed(item.param2)
                self._reach(self.index)
                self.index += 1
            elif item.command == Cmd.DO_JUMP:
                done = self.jump_counts.get(item.seq, 0)
                if item.param2 < 0 or done < item.param2:
                    self.jump_counts[item.seq] = done + 1
                    self.index = int(item.param1)
                else:
                    self.index += 1
            elif item.command == Cmd.DO_SET_HOME:
                self._reach(self.index)
                self.index += 1
                self.leg = Leg("home", item=item)
                return self.leg
            elif item.command == Cmd.NAV_RETURN_TO_LAUNCH:
                self.leg = Leg("rtl", reason="mission RTL")
                return self.leg
            elif item.command == Cmd.NAV_TAKEOFF:
                self.leg = Leg("takeoff", None, alt_rel(item), [self.index], [], item)
                return self.leg
            elif item.command == Cmd.NAV_LAND:
                self.leg = Leg("land", None, alt_rel(item), [self.index], [], item)
                return self.leg
            elif item.command == Cmd.DO_LAND_START:
                self._reach(self.index)
                self.index += 1
            elif item.command == Cmd.NAV_WAYPOINT:
                leg = self._waypoint_leg(here_ne, item_ne, wp_radius_m, alt_rel)
                if leg is not None:
                    self.leg = leg
                    return leg
            else:
                n, e = item_ne(item)
                radius = max(abs(item.param3) or loiter_radius_m, MIN_LOITER_RADIUS_M)
                self._loiter_started_us = None
                self.leg = Leg("loiter", Circle(n, e, radius, item.param3 >= 0), alt_rel(item), [self.index], [], item)
                return self.leg
        raise MissionWalkError(f"mission walk from item {self.index} found no waypoint in {len(items) + 1} steps")

    def _previous_point(self, here_ne: tuple[float, float], item_ne: NeFn) -> tuple[float, float]:
        item = self.previous_nav()
        return item_ne(item) if item is not None else here_ne

    def previous_nav(self) -> MissionItem | None:
        """The positioned NAV item before the current one (a landing's approach starts there)."""
        for k in range(self.index - 1, 0, -1):
            it = self.mission.items[k]
            if it.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_UNLIM, Cmd.NAV_LOITER_TIME, Cmd.NAV_LOITER_TURNS):
                return it
        return None

    def previous_nav_index(self) -> int | None:
        item = self.previous_nav()
        return item.seq if item is not None else None

    def landing_start(self, here_ne: tuple[float, float], item_ne: NeFn) -> int | None:
        """The nearest DO_LAND_START (by its own position, or the next NAV item's when it has
        none, as ArduPilot's AP_Mission), or None."""
        items, best, best_d = self.mission.items, None, math.inf
        for k in range(1, len(items)):
            if items[k].command != Cmd.DO_LAND_START:
                continue
            where = items[k] if items[k].has_position else None
            if where is None:
                where = next((it for it in items[k + 1 :] if it.has_position), None)
            if where is None:
                continue
            d = math.dist(here_ne, item_ne(where))
            if d < best_d:
                best, best_d = k, d
        return best

    def _waypoint_leg(self, here_ne: tuple[float, float], item_ne: NeFn, radius_m: float, alt_rel: AltFn) -> Leg | None:
        """The run of waypoints from the current item; None when every waypoint of the run
        coincides with the point before it (all reached at once: the walk goes on)."""
        items = self.mission.items
        points = [self._previous_point(here_ne, item_ne)]
        seq_points: list[tuple[int, int]] = []  # (seq, index into points)
        path: Waypoints | None = None  # the path through points, once it has two
        j = self.index
        while j < len(items) and items[j].command == Cmd.NAV_WAYPOINT and len(points) <= MAX_RUN:
            p = item_ne(items[j])
            if math.dist(p, points[-1]) < MIN_LEG_M:
                seq_points.append((j, len(points) - 1))
                j += 1
                continue
            try:
                path = Waypoints([*points, p], radius_m)
            except PathSpecError:
                break  # the leg into p is too short for the turns: the path ends at points[-1]
            points.append(p)
            seq_points.append((j, len(points) - 1))
            j += 1
        if path is None:
            for seq, _ in seq_points:
                self._reach(seq)
            self.index = j
            return None
        marks = [
            path.t_start if k == 0 else path.t_end if k == len(points) - 1 else path.nearest(*points[k])
            for _, k in seq_points
        ]
        return Leg("waypoints", path, alt_rel(items[self.index]), [s for s, _ in seq_points], marks)

    # --- progress ------------------------------------------------------------------------------
    def item_done(self) -> None:
        """The current NAV item is done (a takeoff at its altitude): walk on from the next."""
        self._reach(self.index)
        self.index += 1
        self.leg = None

    def progress(
        self, reference_t: float, track_error_m: float, now_us: int, ground_speed_mps: float, loiter_radius_m: float
    ) -> bool:
        """Account for the flight along the current leg; True when the leg is done (build the next)."""
        leg = self.leg
        if leg is None:
            return True
        if leg.kind == "waypoints":
            while leg.seqs and reference_t >= leg.marks[0] - 1.0:
                seq = leg.seqs.pop(0)
                leg.marks.pop(0)
                self._reach(seq)
                self.index = seq + 1
                if leg.seqs:
                    leg.alt_rel_m = self.mission.items[leg.seqs[0]].alt_m  # the next waypoint's
            return not leg.seqs
        if leg.kind != "loiter" or leg.item is None:
            return False
        item = leg.item
        if abs(track_error_m) > LOITER_CAPTURE_M and self._loiter_started_us is None:
            return False
        if self._loiter_started_us is None:
            self._loiter_started_us = now_us
        elapsed_s = (now_us - self._loiter_started_us) * 1e-6
        done = False
        if item.command == Cmd.NAV_LOITER_TIME:
            done = elapsed_s >= item.param1
        elif item.command == Cmd.NAV_LOITER_TURNS:
            radius = max(abs(item.param3) or loiter_radius_m, MIN_LOITER_RADIUS_M)
            done = elapsed_s * max(ground_speed_mps, 1.0) >= item.param1 * math.tau * radius
        if done:
            self._reach(self.index)
            self.index += 1
        return done
