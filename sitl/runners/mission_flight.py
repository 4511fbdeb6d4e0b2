"""``minave sitl --mission``: a ground station's plan flown under the real daemon.

``install_plan`` reads the plan (``.plan`` or ``.waypoints``, and a fence and rally file of
either kind), checks it as the vehicle will (a refused item is an error before anything
starts), writes it where the daemon loads its mission, fence and rally at start, and moves
the scenario's start to the plan's home (a scenario file of its own beside them, which the
simulator flies), heading for the first waypoint. A plan that takes off starts on the ground
there (on its belly, the field at the home item's altitude when it has one), thrown by hand
as the scenario's ``[launch]`` says or by default; one without a takeoff starts airborne at
the scenario's height. The daemon sets home from its settled fix, arms and flies the plan in
AUTO to its landing (and disarm) or RTL.

``plan_duration_s`` is how long a flight of the plan is given when no duration is asked:
its route flown at the plan's cruise speed, with a margin, plus the takeoff and the landing
(the run ends at the disarm on the ground anyway).

``mission_metrics`` reads the flight back: each item's MISSION_ITEM_REACHED from the tlog
(the board time of the message before it), the true distance to the item then; a NAV_LAND,
which never completes in flight (as ArduPlane's), is reached at the disarm on the ground
while it is the current item, its distance the true one from the land point there. Whether
all positioned items were reached in order, and all items (``all_items_reached_in_order``);
the camera's shutter as the simulator saw it on its servo output or relay (each change logged with
the true position): ``photos``, against ``photos_planned`` (each transect's photos: one at
its start when DO_SET_CAM_TRIGG_DIST's p3 asks, then one each p1 metres short of where the
end waypoint is reached and the camera stopped),
and ``trigger_spacing_err_m``, the RMS of the spacing of consecutive photos against the
distance DO_SET_CAM_TRIGG_DIST asked (pairs across a gap, where triggering stopped, left
out). A transect is a leg flown with distance triggering on (a waypoint with a
DO_SET_CAM_TRIGG_DIST p1 > 0 after it, to the next); its true cross-track RMS from the leg
between their reaches (``transects``) and over all of them (``transect_xtrack_rms_m``).
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from pathlib import Path

from autopilot.control.loops import PARAMS as LOOP_PARAMS
from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import NAV_COMMANDS, Cmd, Frame, Mission, MissionError, MissionItem, write_wpl
from autopilot.vehicle.mission_runner import MARK_EARLY_M
from sitl.runners.mission_files import read_mission_file
from sitl.sim.launch import parse_launch
from sitl.sim.scenario import Scenario

__all__ = ["install_plan", "mission_metrics", "plan_duration_s", "transects_of"]

SCENARIO_FILE = "mission_scenario.toml"  # the scenario started at the plan's home, for the simulator
GAP_FACTOR = 1.5  # consecutive photos further apart than this times the distance: a gap
SHUTTER_US = 50.0  # the shutter pulse matched within this
HAND_LAUNCH_MINACC_MPS2 = 5.0  # launch detection for a default hand throw (10 m/s^2 along the line)
ROUTE_MARGIN = 1.5  # the route's length over the cruise speed, times this: turns, wind, loiters
TAKEOFF_AND_LANDING_S = 300.0  # on top: the throw and climb, the loiter down, the approach and the rollout


def install_plan(
    sc: Scenario, mission: Path, fence: Path | None, rally: Path | None, files: tuple[Path, Path, Path]
) -> tuple[Scenario, tuple[MissionItem, ...]]:
    """Write the plan's mission, fence and rally to ``files`` (the daemon's); the scenario
    started at the plan's home. Raises ValueError naming what is wrong."""
    try:
        plan = read_mission_file(mission)
        Mission.from_items(list(plan.mission))
        fence_items = _items_of(fence, "fence") if fence else plan.fence
        rally_items = _items_of(rally, "rally") if rally else plan.rally
    except MissionError as err:
        raise ValueError(str(err)) from None
    items = plan.mission
    if len(items) < 2:
        raise ValueError(f"{mission}: no items after home")
    mission_file, fence_file, rally_file = files
    write_wpl(mission_file, items)
    if fence_items:
        write_wpl(fence_file, fence_items)
    if rally_items:
        write_wpl(rally_file, rally_items)
    home = items[0]
    lat, lon = (home.lat_deg, home.lon_deg) if (home.lat_e7, home.lon_e7) != (0, 0) else (sc.lat_deg, sc.lon_deg)
    frame = LocalFrame(lat, lon, 0.0)
    first = next((it for it in items[1:] if it.has_position), None)
    heading = sc.heading_deg
    if first is not None:
        n, e, _ = frame.to_ned(first.lat_deg, first.lon_deg, 0.0)
        if math.hypot(n, e) > 1.0:
            heading = math.degrees(math.atan2(e, n))
    takes_off = any(it.command == Cmd.NAV_TAKEOFF for it in items[1:])
    started = dataclasses.replace(sc, lat_deg=lat, lon_deg=lon, north_m=0.0, east_m=0.0, heading_deg=heading)
    if takes_off:  # a plan that takes off starts on the ground at its home, thrown by hand unless told
        field_m = home.alt_m if home.frame in (Frame.GLOBAL, Frame.GLOBAL_INT) and home.alt_m else sc.terrain_m
        params = {"TKOFF_THR_MINACC": HAND_LAUNCH_MINACC_MPS2} | dict(sc.params)
        launch = sc.launch or parse_launch({"kind": "hand"})
        started = dataclasses.replace(started, on_ground=True, terrain_m=field_m, launch=launch, params=params)
    source = mission_file.with_name(SCENARIO_FILE)  # the simulator process reads its scenario from a file
    source.write_text(started.to_toml())
    return dataclasses.replace(started, source=str(source)), items


def _items_of(path: Path, kind: str) -> tuple[MissionItem, ...]:
    """A .plan's fence or rally; a WPL file's items are the fence or rally themselves."""
    plan = read_mission_file(path)
    return getattr(plan, kind) or plan.mission


def plan_duration_s(items: tuple[MissionItem, ...], params: dict) -> float:
    """Seconds a flight of the plan is given: its route (home, then each positioned item in
    order) at the cruise airspeed (TRIM_ARSPD, the flight's or the daemon's default) times
    ROUTE_MARGIN, plus TAKEOFF_AND_LANDING_S."""
    if not items:
        return TAKEOFF_AND_LANDING_S
    cruise_mps = float(params.get("TRIM_ARSPD", next(p.default for p in LOOP_PARAMS if p.name == "TRIM_ARSPD")))
    frame = LocalFrame(items[0].lat_deg, items[0].lon_deg, 0.0)
    points = [(0.0, 0.0)] + [frame.to_ned(it.lat_deg, it.lon_deg, 0.0)[:2] for it in items[1:] if it.has_position]
    length = sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))
    return round(length / max(cruise_mps, 1.0) * ROUTE_MARGIN + TAKEOFF_AND_LANDING_S, 0)


@dataclasses.dataclass(frozen=True)
class Transect:
    start: MissionItem  # the waypoint the camera starts after
    end: MissionItem  # the waypoint it is stopped after
    spacing_m: float
    shoot_at_start: bool


def transects_of(items: tuple[MissionItem, ...]) -> list[Transect]:
    """The legs flown with distance triggering on: from a waypoint a DO_SET_CAM_TRIGG_DIST
    p1 > 0 follows (before the next NAV item) to the next positioned NAV item."""
    out: list[Transect] = []
    last_nav: MissionItem | None = None
    on: MissionItem | None = None  # the trigger item in force
    fresh = False  # no leg flown yet since it was set (its p3 photo is this leg's)
    for it in items[1:]:
        if it.command == Cmd.DO_SET_CAM_TRIGG_DIST:
            on, fresh = (it, True) if it.param1 > 0 and last_nav is not None else (None, False)
        elif it.command == Cmd.IMAGE_STOP_CAPTURE:
            on = None
        elif it.command in NAV_COMMANDS and it.has_position:
            if on is not None and last_nav is not None:
                out.append(Transect(last_nav, it, on.param1, fresh and on.param3 == 1.0))
                fresh = False
            last_nav = it
    return out


def mission_metrics(
    items: tuple[MissionItem, ...], sc: Scenario, truth: dict, bus: dict, tlog: Path, params: dict
) -> dict:
    reached, land_at = _reached_times(tlog, {it.seq for it in items if it.command == Cmd.NAV_LAND})
    frame = LocalFrame(sc.lat_deg, sc.lon_deg, 0.0)
    t = truth["t_s"]

    def ne(it: MissionItem) -> tuple[float, float]:
        n, e, _ = frame.to_ned(it.lat_deg, it.lon_deg, 0.0)
        return n, e

    for seq, when in land_at.items():
        reached.setdefault(seq, when)
    rows = []
    for it in items[1:]:
        row: dict = {"seq": it.seq, "command": it.command, "reached": it.seq in reached}
        when = reached.get(it.seq)
        if when is not None:
            row["time_s"] = round(when, 2)
            if it.has_position and t:
                k = min(bisect.bisect_left(t, when), len(t) - 1)
                n, e = ne(it)
                row["distance_m"] = round(math.hypot(truth["north_m"][k] - n, truth["east_m"][k] - e), 1)
        rows.append(row)
    positioned = [it.seq for it in items[1:] if it.has_position and it.command != Cmd.NAV_LAND]
    times = [reached[s] for s in positioned if s in reached]
    every = [reached.get(r["seq"]) for r in rows]
    photos = _photos(bus, params)
    asked = next((it.param1 for it in items if it.command == Cmd.DO_SET_CAM_TRIGG_DIST and it.param1 > 0), None)
    legs = transects_of(items)
    planned = sum(_photos_planned(tr, math.dist(ne(tr.start), ne(tr.end))) for tr in legs)
    flown = [_transect_xtrack(tr, ne, reached, truth) for tr in legs]
    squares = [x for row in flown if row is not None for x in row[1]]
    return {
        "items": rows,
        "items_reached": sum(1 for r in rows if r["reached"]),
        "items_total": len(rows),
        "waypoints_reached_in_order": len(times) == len(positioned) and times == sorted(times),
        "all_items_reached_in_order": all(w is not None for w in every) and every == sorted(every),  # type: ignore[type-var]
        "photos": len(photos),
        "photos_planned": planned if legs else None,
        "trigger_spacing_err_m": _spacing_error(photos, asked),
        "transects": [
            {"from_seq": tr.start.seq, "to_seq": tr.end.seq, "xtrack_rms_m": row[0] if row else None}
            for tr, row in zip(legs, flown, strict=True)
        ],
        "transect_xtrack_rms_m": round(math.sqrt(sum(squares) / len(squares)), 2) if squares else None,
    }


def _photos_planned(tr: Transect, length_m: float) -> int:
    """One at the start when asked, then one each spacing short of where the camera stops:
    as the end waypoint is reached, MARK_EARLY_M before its finish line."""
    return int(tr.shoot_at_start) + max(math.ceil((length_m - MARK_EARLY_M) / tr.spacing_m) - 1, 0)


def _transect_xtrack(tr: Transect, ne, reached: dict[int, float], truth: dict) -> tuple[float, list[float]] | None:
    """(RMS, squared errors) of the true cross-track from the transect's line while it was
    flown: from its start's reach to its end's; None when either was not reached."""
    t0, t1 = reached.get(tr.start.seq), reached.get(tr.end.seq)
    if t0 is None or t1 is None or t1 <= t0:
        return None
    (n0, e0), (n1, e1) = ne(tr.start), ne(tr.end)
    length = math.hypot(n1 - n0, e1 - e0)
    if length < 1.0:
        return None
    un, ue = (n1 - n0) / length, (e1 - e0) / length
    t = truth["t_s"]
    lo, hi = bisect.bisect_left(t, t0), bisect.bisect_right(t, t1)
    squares = [((truth["east_m"][k] - e0) * un - (truth["north_m"][k] - n0) * ue) ** 2 for k in range(lo, hi)]
    if not squares:
        return None
    return round(math.sqrt(sum(squares) / len(squares)), 2), squares


def _reached_times(tlog: Path, lands: set[int]) -> tuple[dict[int, float], dict[int, float]]:
    """Item -> the board time (s) its first MISSION_ITEM_REACHED was sent at; and each NAV_LAND
    of ``lands`` -> the time the vehicle disarmed while it was the current item."""
    from pymavlink import mavutil

    out: dict[int, float] = {}
    landed: dict[int, float] = {}
    if not tlog.exists():
        return out, landed
    log = mavutil.mavlink_connection(str(tlog))
    now_s = 0.0
    current: int | None = None
    armed = False
    while (msg := log.recv_match(blocking=False)) is not None:
        kind = msg.get_type()
        if hasattr(msg, "time_boot_ms"):
            now_s = msg.time_boot_ms * 1e-3
        if kind == "MISSION_ITEM_REACHED":
            out.setdefault(msg.seq, now_s)
        elif kind == "MISSION_CURRENT":
            current = msg.seq
        elif kind == "HEARTBEAT" and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
            was, armed = armed, bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if was and not armed and current in lands:
                landed.setdefault(current, now_s)
    return out, landed


def _photos(bus: dict, params: dict) -> list[tuple[float, float]]:
    """Where the shutter opened (the true position): the servo CAM_SERVO_CH going to
    CAM_SERVO_ON, or with CAM_TRIGG_TYPE 1 relay 0 going to CAM_RELAY_ON."""
    if int(params.get("CAM_TRIGG_TYPE", 0)) == 1:
        level = bool(params.get("CAM_RELAY_ON", 1))
        return [(n, e) for _, relay, on, n, e in bus.get("relay_events", []) if relay == 0 and on == level]
    channel = int(params.get("CAM_SERVO_CH", 5))
    on_us = float(params.get("CAM_SERVO_ON", 1300))
    events = bus.get("output_events", [])
    return [(n, e) for _, ch, pulse, n, e in events if ch == channel and abs(pulse - on_us) <= SHUTTER_US]


def _spacing_error(photos: list[tuple[float, float]], asked_m: float | None) -> float | None:
    if asked_m is None or len(photos) < 2:
        return None
    errors = [
        math.dist(a, b) - asked_m
        for a, b in zip(photos, photos[1:], strict=False)
        if math.dist(a, b) <= GAP_FACTOR * asked_m
    ]
    return round(math.sqrt(sum(x * x for x in errors) / len(errors)), 2) if errors else None
