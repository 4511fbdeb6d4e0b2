"""The mission runner: turns mission items into paths, and the flight along them into progress.

Theory of operation
-------------------
``next_leg`` walks from the current item to the next NAV item, following DO_JUMP and
DO_JUMP_TAG with their repeat counts; the walk is bounded — at most one step per item plus
one — so no mission can hang a cycle; a walk that exceeds it raises
:class:`MissionWalkError`, which the vehicle contains as a fault (upload already refuses
DO_JUMP cycles with no NAV item, so this is the second line). As AP_Mission's, the DO and
CONDITION items the walk passes (those after the NAV item just done) are the DO list of the
NAV item it reaches: ``run_dos`` runs them each cycle while that item is flown, in order, a
CONDITION holding the ones after it until it is met (CONDITION_DELAY, CONDITION_DISTANCE to
the item's target); the ones still held when the item is done are skipped. Each DO item
and each met CONDITION is reported reached when it runs, so MISSION_ITEM_REACHED comes in
the mission's order.

A run of NAV_WAYPOINT items becomes one :class:`~autopilot.guidance.paths.Waypoints` path of
straight legs and WP_RADIUS tangent arcs, from the previous waypoint (or the aircraft) on.
The run ends at the last waypoint that still fits: a leg too short for the turns into and
out of it, or a reversal, ends the path *at* that waypoint, and the next run starts from it
— so every waypoint is flown and reported however short the legs or sharp the turns (the
aircraft turns round after the waypoint, as ArduPlane does). A waypoint within a metre of
the point before it is reached with it. Runs are capped at MAX_RUN waypoints so building one
stays cheap inside a 50 Hz task. Each waypoint has a mark, the path parameter at which it
is reached: the law's reference point (``reference_t``) has passed it and so has the aircraft
itself, across the finish line through the mark square to the path, as ArduPlane's waypoint
test (at a reversal tighter than the turn, the aircraft flies its turn and reaches the next
waypoint where it crosses that line, however far aside; a reference point that runs ahead of
the aircraft reaches nothing early); reaching one reports MISSION_ITEM_REACHED
and moves MISSION_CURRENT on, and the leg's altitude to the next waypoint's (each waypoint is
flown at its own altitude, as ArduPlane flies each NAV item's).

Loiter items are circles (param3 radius, negative = counter-clockwise); LOITER_TIME and
LOITER_TURNS count from when the aircraft is within 30 m of the circle, and LOITER_TO_ALT's
altitude is only checked from then on (an aircraft that reaches it on the way there still
flies to the circle, as ArduPlane's). NAV_TAKEOFF is a leg
of kind ``takeoff`` without a path: the mode flies the takeoff (``takeoff``) and reports the
item done at its altitude (``item_done``); NAV_LAND is a leg of kind ``land`` the mode flies
(``landing``), which never completes (the aircraft sits in it until the disarm, as
ArduPlane's). DO_LAND_START is a marker the walk passes; ``landing_start`` finds the nearest
one for an RTL, a command or a failsafe that lands. The end of the
mission and NAV_RETURN_TO_LAUNCH return a leg of kind ``rtl``: the vehicle asks the mode
machine for RTL, which sets the RTL altitude and announces it; a NAV_RETURN_TO_LAUNCH is
reported reached as it hands the aircraft over (once, however often the walk meets it). DO_SET_HOME returns a leg of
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
from autopilot.mission import CONDITION_COMMANDS, MAX_ITEMS, NAV_COMMANDS, Cmd, Mission, MissionItem

__all__ = ["MissionRunner", "Leg", "MissionWalkError", "MAX_RUN", "MIN_LEG_M"]

MAX_RUN = 16  # waypoints per path
WP_HISTORY = 6  # waypoints passed that a resume may rewind through (AP_Mission's history)
MIN_LEG_M = 1.0  # a waypoint this close to the previous point is reached with it
LOITER_CAPTURE_M = 30.0
MIN_LOITER_RADIUS_M = 50.0
LOITER_ALT_CHECK_TURNS = 3.0  # a loiter to an altitude checks its climb every 3 turns (ArduPlane)
LOITER_ALT_STUCK_M = 5.0  # less height than this gained or lost over them: stuck, the item ends
ALT_REACHED_M = 5.0  # a loiter to an altitude, a change of altitude "either way": within this
HEADING_LINED_UP_RAD = math.radians(10.0)  # a loiter's heading exit, as ArduPlane's
COURSE_LEG_M = 100_000.0  # NAV_CONTINUE_AND_CHANGE_ALT: the course flown on, far ahead
JUMPS = {Cmd.DO_JUMP, Cmd.DO_JUMP_TAG}
MARK_EARLY_M = 1.0  # a waypoint is reached this far before its mark (and its finish line)


class MissionWalkError(RuntimeError):
    """The walk over DO items did not reach a NAV item within its bound."""


@dataclass
class Flight:
    """What the runner reads of the aircraft each cycle (position in the home frame)."""

    here_ne: tuple[float, float]
    alt_rel_m: float
    course_rad: float
    ground_speed_mps: float
    armed: bool


@dataclass
class Leg:
    kind: str  # "waypoints", "loiter", "course", "delay", "rtl", "home", "takeoff", "land"
    path: Path | None = None
    alt_rel_m: float | None = None  # of the waypoint flown toward
    seqs: list[int] = field(default_factory=list)  # waypoints on the path, in order
    marks: list[float] = field(default_factory=list)  # path parameter at which each is reached
    item: MissionItem | None = None  # the loiter item
    reason: str = ""
    centre_ne: tuple[float, float] | None = None  # a loiter's centre (a loiter "here": where it began)
    accept_m: list[float] = field(default_factory=list)  # each waypoint's acceptance radius (0: the mark)
    points: list[tuple[float, float]] = field(default_factory=list)  # each waypoint's position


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
        self._loiter_done = False  # its time, turns or altitude done: waiting for the heading exit
        self._lap_check: tuple[float, float] | None = None  # (turns, altitude) at a loiter-to-alt's last check
        self.notices: deque[str] = deque(maxlen=16)  # what the walk has to say (AUTO says it)
        self._delay_started_us: int | None = None
        # the DO items after the current NAV item run while it is flown (AP_Mission's do list)
        self.nav_index: int | None = None
        self.do_index = 0
        self._gate_since_us: int | None = None
        self.last_point: tuple[int, tuple[float, float]] | None = None  # (NAV seq, where it ended)
        # DO_SET_RESUME_REPEAT_DIST: the distance rewound on resuming, where the mission was left,
        # and the waypoint flown to a rewound point instead of its own until it is reached
        self.repeat_dist_m = 0.0
        self.exit_ne: tuple[float, float] | None = None
        self.resume: tuple[int, tuple[float, float]] | None = None
        self.passed: deque[int] = deque(maxlen=WP_HISTORY)  # the waypoints passed, oldest first

    def _reach(self, seq: int) -> None:
        self.reached.append(seq)
        self.history.append(seq)
        if self.resume is not None and self.resume[0] == seq:
            self.resume = None  # the rewound point reached: the mission goes on as planned
        elif 0 < seq < len(self.mission.items) and self.mission.items[seq].command == Cmd.NAV_WAYPOINT:
            self.passed.append(seq)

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
        self.nav_index = self.last_point = None
        self._forget_resume()
        return True

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(len(self.mission), 1):
            return False
        self.index = max(seq, 1) if len(self.mission) > 1 else 0
        self.leg = None
        self.nav_index = self.last_point = None
        self._forget_resume(keep_distance=True)
        return True

    def _forget_resume(self, keep_distance: bool = False) -> None:
        """A new mission (its repeat distance too) or a new current item: nothing to rewind along."""
        if not keep_distance:
            self.repeat_dist_m = 0.0
        self.exit_ne, self.resume = None, None
        self.passed.clear()

    # --- DO_SET_RESUME_REPEAT_DIST ------------------------------------------------------------
    def left_at(self, here_ne: tuple[float, float]) -> None:
        """AUTO was left here, the mission unfinished: where a rewind on resuming counts from."""
        if self.started and not self.complete:
            self.exit_ne = here_ne

    def rewind(self, here_ne: tuple[float, float], item_ne: NeFn) -> None:
        """Resuming (AUTO entered again): with a repeat distance set, fly on from the point that
        far back along the route flown, as AP_Mission's: back from where AUTO was left through
        the waypoints passed (the last WP_HISTORY), the point on the leg it falls in, or the
        oldest waypoint remembered when the distance is longer. The mission goes on from the
        waypoint behind that point (flown to the point, reached there), so the legs after it
        are flown again with their DO items. A rewind not yet flown to is kept as it was."""
        if self.repeat_dist_m <= 0 or self.exit_ne is None or not self.passed or self.resume is not None:
            return
        left = self.repeat_dist_m
        ahead = self.exit_ne
        items = self.mission.items
        seq, point = self.passed[0], item_ne(items[self.passed[0]])
        for k in reversed(self.passed):
            wp = item_ne(items[k])
            leg = math.dist(ahead, wp)
            if leg >= left:
                f = left / leg if leg > 0 else 0.0
                seq, point = k, (ahead[0] + (wp[0] - ahead[0]) * f, ahead[1] + (wp[1] - ahead[1]) * f)
                break
            left -= leg
            ahead = wp
        self.exit_ne = None
        self.resume = (seq, point)
        self.index = seq
        self.leg = None
        self.nav_index = None
        self.last_point = (seq - 1, here_ne)  # the leg to the rewound point starts where the aircraft is
        self.passed.clear()

    # --- items to paths ----------------------------------------------------------------------
    def next_leg(
        self,
        flight: Flight,
        item_ne: NeFn,
        wp_radius_m: float,
        loiter_radius_m: float,
        execute: Callable[[MissionItem], None],
        alt_rel: AltFn,
    ) -> Leg:
        """The leg of the next NAV item from the current index on. The DO and CONDITION items
        the walk passes on the way become that NAV item's DO list (``run_dos``); before a
        jump, a DO_SET_HOME or the end of the mission they run at once."""
        items = self.mission.items
        self.started = True
        pending: int | None = None  # the first DO item passed since the last NAV item
        for _ in range(len(items) + 1):
            if self.index >= len(items):
                self._run_now(pending, execute)
                self.leg = Leg("rtl", reason="mission complete")
                return self.leg
            item = items[self.index]
            c = item.command
            if c in JUMPS:
                self._run_now(pending, execute)
                pending = None
                self._jump(item)
            elif c == Cmd.DO_SET_HOME:
                self._run_now(pending, execute)
                self._reach(self.index)
                self.index += 1
                self.leg = Leg("home", item=item)
                return self.leg
            elif c not in NAV_COMMANDS:
                pending = self.index if pending is None else pending
                self.index += 1
            elif c == Cmd.NAV_DELAY and flight.armed:
                self._run_now(pending, execute)
                pending = None
                self._nav_done(self.index)  # as Plane: a delay is only kept on the ground, disarmed
            else:
                at = self.index
                leg = self._nav_leg(item, flight, item_ne, wp_radius_m, loiter_radius_m, alt_rel)
                if leg is not None:
                    self._begin_nav(leg.seqs[0] if leg.seqs else self.index, pending)
                    self.leg = leg
                    return leg
                self._run_now(pending, execute, at)  # waypoints reached at once: their DO items now
                pending = None
        raise MissionWalkError(f"mission walk from item {self.index} found no waypoint in {len(items) + 1} steps")

    def _run_now(self, first: int | None, execute: Callable[[MissionItem], None], end: int | None = None) -> None:
        """The DO items from ``first`` up to ``end`` (the index), at once (a CONDITION there holds nothing)."""
        if first is None:
            return
        for j in range(first, self.index if end is None else end):
            item = self.mission.items[j]
            if item.command not in CONDITION_COMMANDS:
                execute(item)
            self._reach(j)

    def _nav_leg(
        self,
        item: MissionItem,
        flight: Flight,
        item_ne: NeFn,
        wp_radius_m: float,
        loiter_radius_m: float,
        alt_rel: AltFn,
    ) -> Leg | None:
        c, seq = item.command, self.index
        if c == Cmd.NAV_RETURN_TO_LAUNCH:
            if not self.history or self.history[-1] != seq:
                self._reach(seq)  # the mission hands the aircraft to RTL: the item is done, said once
            return Leg("rtl", reason="mission RTL")
        if c == Cmd.NAV_TAKEOFF:
            return Leg("takeoff", None, alt_rel(item), [seq], [], item)
        if c == Cmd.NAV_LAND:
            return Leg("land", None, alt_rel(item), [seq], [], item)
        if c == Cmd.NAV_WAYPOINT:
            return self._waypoint_leg(flight.here_ne, item_ne, wp_radius_m, alt_rel)
        if c == Cmd.NAV_DELAY:
            self._delay_started_us = None
            return Leg("delay", None, None, [seq], [], item)
        if c == Cmd.NAV_CONTINUE_AND_CHANGE_ALT:
            n, e = flight.here_ne
            ahead = (n + COURSE_LEG_M * math.cos(flight.course_rad), e + COURSE_LEG_M * math.sin(flight.course_rad))
            return Leg("course", Waypoints([flight.here_ne, ahead], wp_radius_m), alt_rel(item), [seq], [], item)
        # a loiter: its radius (p3, LOITER_TO_ALT's p2), negative counter-clockwise; 0, 0 is here
        signed = item.param2 if c == Cmd.NAV_LOITER_TO_ALT else item.param3
        radius = max(abs(signed) or loiter_radius_m, MIN_LOITER_RADIUS_M)
        centre = flight.here_ne if item.loiter_here else item_ne(item)
        alt = flight.alt_rel_m if item.loiter_here and item.alt_m == 0.0 else alt_rel(item)
        self._loiter_started_us, self._loiter_done, self._lap_check = None, False, None
        return Leg("loiter", Circle(*centre, radius, signed >= 0), alt, [seq], [], item, centre_ne=centre)

    def _jump(self, item: MissionItem) -> None:
        """DO_JUMP (to an index) or DO_JUMP_TAG (to a JUMP_TAG), p2 times (-1: forever); a
        tag no JUMP_TAG carries is passed."""
        target: int | None = int(item.param1)
        if item.command == Cmd.DO_JUMP_TAG:
            target = next(
                (
                    k
                    for k, it in enumerate(self.mission.items)
                    if it.command == Cmd.JUMP_TAG and it.param1 == item.param1
                ),
                None,
            )
        done = self.jump_counts.get(item.seq, 0)
        if target is not None and (item.param2 < 0 or done < item.param2):
            self.jump_counts[item.seq] = done + 1
            self.index = target
            self.nav_index = self.last_point = None  # the items jumped to run again
        else:
            self.index += 1

    def _begin_nav(self, seq: int, first_do: int | None) -> None:
        if self.nav_index != seq:
            self.nav_index, self._gate_since_us = seq, None
            self.do_index = first_do if first_do is not None else seq

    def _nav_done(self, seq: int, ended_at: tuple[float, float] | None = None) -> None:
        """NAV item ``seq`` is done (at ``ended_at``, where known): the walk goes on after it
        (its DO items a CONDITION still held are skipped, as AP_Mission's when the next NAV
        item loads)."""
        self._reach(seq)
        self.index = seq + 1
        self.last_point = (seq, ended_at) if ended_at is not None else None

    def run_dos(self, now_us: int, target_distance_m: float | None, execute: Callable[[MissionItem], None]) -> None:
        """Run the current NAV item's DO items (those in front of it), each once, up to a
        CONDITION that holds them: CONDITION_DELAY (p1 s from when it is met) or
        CONDITION_DISTANCE (p1 m to the NAV item's target)."""
        items = self.mission.items
        if self.nav_index is None:
            return
        for _ in range(len(items)):
            j = self.do_index
            if j >= min(self.nav_index, len(items)):
                return
            item = items[j]
            if item.command in CONDITION_COMMANDS:
                if self._gate_since_us is None:
                    self._gate_since_us = now_us
                if item.command == Cmd.CONDITION_DELAY:
                    met = (now_us - self._gate_since_us) * 1e-6 >= item.param1
                else:
                    met = target_distance_m is not None and target_distance_m < item.param1
                if not met:
                    return
                self._gate_since_us = None
            elif item.command == Cmd.DO_SET_HOME:
                self._reach(j)
                self.do_index = j + 1
                execute(item)  # moves the frame: the leg is rebuilt, this list goes on
                return
            else:
                execute(item)
            self._reach(j)
            self.do_index = j + 1

    def _previous_point(self, here_ne: tuple[float, float], item_ne: NeFn) -> tuple[float, float]:
        """Where the leg to the current item starts: where the NAV item before ended (a
        waypoint, a loiter's centre or, with its cross-track exit, the exit point), else the
        positioned NAV item before, else the aircraft."""
        if self.last_point is not None and self.last_point[0] < self.index:
            return self.last_point[1]
        item = self.previous_nav()
        return item_ne(item) if item is not None else here_ne

    def previous_nav(self) -> MissionItem | None:
        """The positioned NAV item before the current one (a landing's approach starts there)."""
        for k in range(self.index - 1, 0, -1):
            it = self.mission.items[k]
            if it.command in NAV_COMMANDS and it.has_position and it.command != Cmd.NAV_LAND:
                return it
        return None

    def previous_nav_index(self) -> int | None:
        item = self.previous_nav()
        return item.seq if item is not None else None

    def landing_start(self, here_ne: tuple[float, float], item_ne: NeFn, marker: int = Cmd.DO_LAND_START) -> int | None:
        """The nearest DO_LAND_START (or other ``marker``: DO_GO_AROUND, where an aborted
        landing resumes) by its own position, or the next NAV item's when it has none, as
        ArduPilot's AP_Mission; or None."""
        items, best, best_d = self.mission.items, None, math.inf
        for k in range(1, len(items)):
            if items[k].command != marker:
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
        passby_end: tuple[float, float] | None = None  # the point p3 metres past the run's last waypoint
        while j < len(items) and items[j].command == Cmd.NAV_WAYPOINT and len(points) <= MAX_RUN:
            p = self.resume[1] if self.resume is not None and self.resume[0] == j else item_ne(items[j])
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
            passby, accept = items[j - 1].param3, items[j - 1].param2
            if passby > 0 or 0 < accept < radius_m:
                # ArduPlane flies on past it (pass-by) or turns only within its acceptance
                # radius: no turn is cut here, the run ends at it
                if passby > 0:
                    (n0, e0), (n1, e1) = points[-2], p
                    d = math.dist(points[-2], p)
                    passby_end = (n1 + (n1 - n0) / d * passby, e1 + (e1 - e0) / d * passby)
                    path = Waypoints([*points, passby_end], radius_m)
                break
        if path is None:
            for seq, _ in seq_points:
                self._reach(seq)
            self.index = j
            self.last_point = (j - 1, points[-1])
            return None
        last = len(points) - 1
        marks = [
            path.t_start if k == 0 else path.t_end if k == last and passby_end is None else path.nearest(*points[k])
            for _, k in seq_points
        ]
        if passby_end is not None:
            marks[-1] = path.t_end  # reached past the waypoint, at the pass-by point's finish line
        return Leg(
            "waypoints",
            path,
            alt_rel(items[self.index]),
            [s for s, _ in seq_points],
            marks,
            accept_m=[items[s].param2 for s, _ in seq_points],
            points=[points[k] for _, k in seq_points],
        )

    # --- progress ------------------------------------------------------------------------------
    def item_done(self) -> None:
        """The current NAV item is done (a takeoff at its altitude): walk on after its DO items."""
        self._nav_done(self.index)
        self.leg = None

    def progress(
        self,
        reference_t: float,
        track_error_m: float,
        now_us: int,
        flight: Flight,
        next_ne: tuple[float, float] | None,
    ) -> bool:
        """Account for the flight along the current leg; True when the leg is done (build the
        next). ``next_ne``: the position of the NAV item after the current one (a loiter's
        heading exit lines up with it)."""
        leg = self.leg
        if leg is None:
            return True
        if leg.kind == "waypoints":
            while leg.seqs and (
                (reference_t >= leg.marks[0] - MARK_EARLY_M and _past_finish_line(leg, flight.here_ne))
                or (leg.accept_m[0] > 0 and math.dist(flight.here_ne, leg.points[0]) <= leg.accept_m[0])
            ):
                seq = leg.seqs.pop(0)
                leg.marks.pop(0)
                leg.accept_m.pop(0)
                point = leg.points.pop(0)
                if leg.seqs:
                    self._reach(seq)
                    self.index = seq + 1
                    self._begin_nav(self.index, None)
                    leg.alt_rel_m = self.mission.items[leg.seqs[0]].alt_m  # the next waypoint's
                else:
                    self._nav_done(seq, point)
            return not leg.seqs
        if leg.kind == "course" and leg.item is not None and leg.alt_rel_m is not None:
            if _altitude_reached(leg.item.param1, flight.alt_rel_m, leg.alt_rel_m):
                self._nav_done(self.index, flight.here_ne)
                return True
            return False
        if leg.kind != "loiter" or leg.item is None or leg.centre_ne is None:
            return False
        item = leg.item
        if not self._loiter_done:
            self._loiter_done = self._loiter_condition(item, leg, track_error_m, now_us, flight)
            if not self._loiter_done:
                return False
        heading_exit = item.param1 if item.command == Cmd.NAV_LOITER_TO_ALT else item.param4
        if heading_exit and next_ne is not None and not _lined_up(flight, leg.centre_ne, next_ne, leg):
            return False
        self._nav_done(self.index, flight.here_ne if item.param4 else leg.centre_ne)
        return True

    def _loiter_condition(self, item: MissionItem, leg: Leg, track_error_m: float, now_us: int, flight: Flight) -> bool:
        """The loiter's own end: its time or turns on the circle, or its altitude (NAV_LOITER_UNLIM: never)."""
        if abs(track_error_m) > LOITER_CAPTURE_M and self._loiter_started_us is None:
            return False  # not on the circle yet (a loiter to an altitude too, as ArduPlane's)
        if self._loiter_started_us is None:
            self._loiter_started_us = now_us
        elapsed_s = (now_us - self._loiter_started_us) * 1e-6
        if item.command == Cmd.NAV_LOITER_TO_ALT:
            return leg.alt_rel_m is not None and self._loiter_alt_done(
                leg, _turns_flown(leg, elapsed_s, flight), flight
            )
        if item.command == Cmd.NAV_LOITER_TIME:
            return elapsed_s >= item.param1
        if item.command == Cmd.NAV_LOITER_TURNS:
            return _turns_flown(leg, elapsed_s, flight) >= item.param1
        return False

    def _loiter_alt_done(self, leg: Leg, turns: float, flight: Flight) -> bool:
        """At its altitude; or, as ArduPlane's, stuck: every LOITER_ALT_CHECK_TURNS on the circle
        the height gained or lost is checked, and under LOITER_ALT_STUCK_M the item ends (a
        ceiling, a sink the throttle cannot beat) rather than circling for ever."""
        assert leg.alt_rel_m is not None
        if abs(flight.alt_rel_m - leg.alt_rel_m) <= ALT_REACHED_M:
            return True
        if self._lap_check is None:
            self._lap_check = (turns, flight.alt_rel_m)
        elif turns - self._lap_check[0] >= LOITER_ALT_CHECK_TURNS:
            if abs(flight.alt_rel_m - self._lap_check[1]) < LOITER_ALT_STUCK_M:
                self.notices.append(f"Loiter to alt was stuck at {flight.alt_rel_m:.0f} m")
                return True
            self._lap_check = (turns, flight.alt_rel_m)
        return False

    def delay_done(self, now_us: int, armed: bool) -> bool:
        """A NAV_DELAY leg: done once p1 seconds have passed disarmed (at once armed, as Plane)."""
        leg = self.leg
        if leg is None or leg.kind != "delay" or leg.item is None:
            return False
        if self._delay_started_us is None:
            self._delay_started_us = now_us
        if armed or (now_us - self._delay_started_us) * 1e-6 >= leg.item.param1:
            self._nav_done(self.index)
            self.leg = None
            return True
        return False

    def next_nav_item(self) -> MissionItem | None:
        """The positioned NAV item after the current one, past DO items (no jumps followed)."""
        items = self.mission.items
        for k in range(self.index + 1, len(items)):
            if items[k].command in JUMPS:
                return None
            if items[k].command in NAV_COMMANDS:
                return items[k] if items[k].has_position else None
        return None


def _turns_flown(leg: Leg, elapsed_s: float, flight: Flight) -> float:
    """Turns of a loiter's circle flown in ``elapsed_s`` on it, at today's ground speed."""
    assert isinstance(leg.path, Circle)
    return elapsed_s * max(flight.ground_speed_mps, 1.0) / (math.tau * leg.path.radius)


def _past_finish_line(leg: Leg, here_ne: tuple[float, float]) -> bool:
    """ArduPlane's finish line: the aircraft itself (not the guidance law's reference point,
    which may run ahead of it) has crossed the line through the next waypoint's mark square
    to the path there, within MARK_EARLY_M."""
    assert leg.path is not None
    p = leg.path.at(leg.marks[0])
    along = (here_ne[0] - p.north_m) * math.cos(p.tangent_rad) + (here_ne[1] - p.east_m) * math.sin(p.tangent_rad)
    return along >= -MARK_EARLY_M


def _altitude_reached(kind: float, alt_m: float, target_m: float) -> bool:
    """NAV_CONTINUE_AND_CHANGE_ALT's p1: 1 climb to it, 2 descend to it, 0 either (within 5 m)."""
    if kind == 1.0:
        return alt_m >= target_m
    if kind == 2.0:
        return alt_m <= target_m
    return abs(alt_m - target_m) <= ALT_REACHED_M


def _lined_up(flight: Flight, centre: tuple[float, float], next_ne: tuple[float, float], leg: Leg) -> bool:
    """ArduPlane's heading exit: the course points at the next waypoint within 10 degrees
    (at once when that waypoint lies inside the circle)."""
    assert isinstance(leg.path, Circle)
    if math.dist(centre, next_ne) <= leg.path.radius:
        return True
    bearing = math.atan2(next_ne[1] - flight.here_ne[1], next_ne[0] - flight.here_ne[0])
    error = (bearing - flight.course_rad + math.pi) % math.tau - math.pi
    return abs(error) <= HEADING_LINED_UP_RAD
