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

``mission_metrics`` reads the flight back: each item's MISSION_ITEM_REACHED from the tlog
(the board time of the message before it), the true distance to the item then, whether all
positioned items were reached in order; and the camera's shutter as the simulator saw it
on its servo output (each change logged with the true position): ``photos`` and
``trigger_spacing_err_m``, the RMS of the spacing of consecutive photos against the
distance DO_SET_CAM_TRIGG_DIST asked (pairs across a gap, where triggering stopped, left out).
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from pathlib import Path

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, write_wpl
from sitl.runners.mission_files import read_mission_file
from sitl.sim.launch import parse_launch
from sitl.sim.scenario import Scenario

__all__ = ["install_plan", "mission_metrics"]

SCENARIO_FILE = "mission_scenario.toml"  # the scenario started at the plan's home, for the simulator
GAP_FACTOR = 1.5  # consecutive photos further apart than this times the distance: a gap
SHUTTER_US = 50.0  # the shutter pulse matched within this
HAND_LAUNCH_MINACC_MPS2 = 5.0  # launch detection for a default hand throw (10 m/s^2 along the line)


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


def mission_metrics(
    items: tuple[MissionItem, ...], sc: Scenario, truth: dict, bus: dict, tlog: Path, params: dict
) -> dict:
    reached = _reached_times(tlog)
    frame = LocalFrame(sc.lat_deg, sc.lon_deg, 0.0)
    t = truth["t_s"]
    rows = []
    for it in items[1:]:
        row: dict = {"seq": it.seq, "command": it.command, "reached": it.seq in reached}
        when = reached.get(it.seq)
        if when is not None:
            row["time_s"] = round(when, 2)
            if it.has_position and t:
                k = min(bisect.bisect_left(t, when), len(t) - 1)
                n, e, _ = frame.to_ned(it.lat_deg, it.lon_deg, 0.0)
                row["distance_m"] = round(math.hypot(truth["north_m"][k] - n, truth["east_m"][k] - e), 1)
        rows.append(row)
    positioned = [it.seq for it in items[1:] if it.has_position and it.command != Cmd.NAV_LAND]
    times = [reached[s] for s in positioned if s in reached]
    photos = _photos(bus.get("output_events", []), params)
    asked = next((it.param1 for it in items if it.command == Cmd.DO_SET_CAM_TRIGG_DIST and it.param1 > 0), None)
    return {
        "items": rows,
        "items_reached": sum(1 for r in rows if r["reached"]),
        "items_total": len(rows),
        "waypoints_reached_in_order": len(times) == len(positioned) and times == sorted(times),
        "photos": len(photos),
        "trigger_spacing_err_m": _spacing_error(photos, asked),
    }


def _reached_times(tlog: Path) -> dict[int, float]:
    """Item -> the board time (s) its first MISSION_ITEM_REACHED was sent at."""
    from pymavlink import mavutil

    out: dict[int, float] = {}
    if not tlog.exists():
        return out
    log = mavutil.mavlink_connection(str(tlog))
    now_s = 0.0
    while (msg := log.recv_match(blocking=False)) is not None:
        if hasattr(msg, "time_boot_ms"):
            now_s = msg.time_boot_ms * 1e-3
        elif msg.get_type() == "MISSION_ITEM_REACHED":
            out.setdefault(msg.seq, now_s)
    return out


def _photos(events: list, params: dict) -> list[tuple[float, float]]:
    """Where the shutter servo went to CAM_SERVO_ON (the true position)."""
    channel = int(params.get("CAM_SERVO_CH", 5))
    on = float(params.get("CAM_SERVO_ON", 1300))
    return [(n, e) for _, ch, pulse, n, e in events if ch == channel and abs(pulse - on) <= SHUTTER_US]


def _spacing_error(photos: list[tuple[float, float]], asked_m: float | None) -> float | None:
    if asked_m is None or len(photos) < 2:
        return None
    errors = [
        math.dist(a, b) - asked_m
        for a, b in zip(photos, photos[1:], strict=False)
        if math.dist(a, b) <= GAP_FACTOR * asked_m
    ]
    return round(math.sqrt(sum(x * x for x in errors) / len(errors)), 2) if errors else None
