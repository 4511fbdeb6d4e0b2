"""Mission files as ground stations write them: QGroundControl's .plan (built here from its
documented format: a takeoff, a survey with its camera items, a DO_JUMP by doJumpId, a
fixed-wing landing pattern, fence polygons and circles, rally points) and QGC WPL 110 as
pymavlink's mavwp reads and writes it; round trips, and a bad file refused in one line."""

from __future__ import annotations

import json
import math
import random

import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import Cmd, Frame, Mission, MissionItem, read_wpl, write_wpl
from minave.cli import main
from sitl.runners.mission_files import Plan, plan_json, read_mission_file, read_plan, write_mission_file, write_plan

M = mavlink
HOME = [47.385, 8.541, 488.0]


def simple(command: int, params: list, jump_id: int, frame: int = 3) -> dict:
    return {
        "autoContinue": True,
        "command": command,
        "doJumpId": jump_id,
        "frame": frame,
        "params": params,
        "type": "SimpleItem",
    }


def survey() -> dict:
    """A survey as QGC saves it: its geometry, and the items it generated."""
    items = [
        simple(16, [0, 0, 0, None, 47.390, 8.540, 100], 3),
        simple(206, [40, 0, 1, 0, 0, 0, 0], 4, frame=2),  # camera every 40 m, one now
        simple(16, [0, 0, 0, None, 47.397, 8.540, 100], 5),
        simple(206, [0, 0, 0, 0, 0, 0, 0], 6, frame=2),
        simple(16, [0, 0, 0, None, 47.397, 8.5408, 100], 7),
        simple(206, [40, 0, 1, 0, 0, 0, 0], 8, frame=2),
        simple(16, [0, 0, 0, None, 47.390, 8.5408, 100], 9),
        simple(206, [0, 0, 0, 0, 0, 0, 0], 10, frame=2),
    ]
    return {
        "type": "ComplexItem",
        "complexItemType": "survey",
        "version": 5,
        "angle": 0,
        "polygon": [[47.39, 8.54], [47.397, 8.54], [47.397, 8.541], [47.39, 8.541]],
        "TransectStyleComplexItem": {
            "version": 1,
            "Items": items,
            "CameraCalc": {"AdjustedFootprintFrontal": 40, "DistanceToSurface": 100, "version": 1},
            "VisualTransectPoints": [[47.39, 8.54], [47.397, 8.54]],
            "TurnAroundDistance": 10,
        },
    }


def landing(**over) -> dict:
    pattern = {
        "type": "ComplexItem",
        "complexItemType": "fwLandingPattern",
        "version": 2,
        "valueSetIsDistance": False,
        "altitudesAreRelative": True,
        "landCoordinate": [47.3852, 8.5405, 0],
        "landingApproachCoordinate": [47.3889, 8.5405, 40],
        "loiterClockwise": False,
        "loiterRadius": 75,
        "stopTakingPhotos": True,
        "stopVideoPhotos": False,
        "useLoiterToAlt": True,
    }
    return pattern | over


def plan_doc(items: list[dict] | None = None, **over) -> dict:
    if items is None:
        items = [
            simple(22, [15, 0, 0, None, 0, 0, 50], 1),  # takeoff, 15 degrees, 50 m
            simple(16, [0, 0, 0, None, 47.389, 8.541, 100], 2),
            survey(),
            simple(177, [5, 1, 0, 0, 0, 0, 0], 11, frame=2),  # back to doJumpId 5, once
            landing(),
        ]
    fence = {
        "version": 2,
        "polygons": [
            {"inclusion": True, "polygon": [[47.38, 8.53], [47.40, 8.53], [47.40, 8.56], [47.38, 8.56]], "version": 1},
            {"inclusion": False, "polygon": [[47.392, 8.545], [47.393, 8.545], [47.393, 8.546]], "version": 1},
        ],
        "circles": [
            {"circle": {"center": [47.395, 8.55], "radius": 120}, "inclusion": False, "version": 1},
            {"circle": {"center": [47.39, 8.54], "radius": 3000}, "inclusion": True, "version": 1},
        ],
        "breachReturn": [47.386, 8.542, 80],
    }
    doc = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": 3,
            "vehicleType": 1,
            "cruiseSpeed": 16,
            "hoverSpeed": 5,
            "plannedHomePosition": HOME,
            "items": items,
        },
        "geoFence": fence,
        "rallyPoints": {"version": 2, "points": [[47.386, 8.542, 60], [47.394, 8.548, 80]]},
    }
    return doc | over


FIELDS = ("seq", "command", "frame", "param1", "param2", "param3", "param4", "lat_e7", "lon_e7", "alt_m")


def same(a: MissionItem, b: MissionItem) -> bool:
    """Equal field for field, NaN equal to NaN."""

    def eq(x, y) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return all(eq(getattr(a, f), getattr(b, f)) for f in FIELDS)


def same_items(a, b) -> bool:
    return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))


def write_doc(tmp_path, doc: dict, name: str = "p.plan"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


# --- reading a .plan as QGC flattens it ---------------------------------------------------------
@pytest.mark.parametrize("scan", ["survey", "CorridorScan"])
def test_a_plan_flattens_to_home_takeoff_survey_items_jump_and_the_regenerated_landing(tmp_path, scan):
    doc = plan_doc()
    doc["mission"]["items"][2]["complexItemType"] = scan  # both store their generated items alike
    plan = read_plan(write_doc(tmp_path, doc))
    cmds = [it.command for it in plan.mission]
    assert cmds == [16, 22, 16, 16, 206, 16, 206, 16, 206, 16, 206, 177, 189, 206, 2001, 31, 21]
    home = plan.mission[0]
    assert (home.lat_e7, home.lon_e7, home.alt_m, home.frame) == (473850000, 85410000, 488.0, Frame.GLOBAL_INT)
    takeoff = plan.mission[1]
    assert (takeoff.param1, takeoff.alt_m, takeoff.frame) == (15.0, 50.0, Frame.GLOBAL_RELATIVE_ALT_INT)
    assert math.isnan(takeoff.param4)  # null read as NaN
    assert (plan.mission[4].param1, plan.mission[4].param3) == (40.0, 1.0)  # the survey's camera item
    jump = plan.mission[11]
    assert (jump.param1, jump.param2) == (5.0, 1.0)  # doJumpId 5 is the survey's third item: seq 5
    assert plan.mission[5].command == Cmd.NAV_WAYPOINT


def test_the_landing_pattern_is_regenerated_as_qgc_generates_it(tmp_path):
    items = read_plan(write_doc(tmp_path, plan_doc([landing()]))).mission[1:]
    start, trig, stop, loiter, land = items
    assert (start.command, start.frame) == (Cmd.DO_LAND_START, Frame.MISSION)
    assert all(v == 0 for v in (start.param1, start.param2, start.param3, start.param4, start.lat_e7, start.alt_m))
    assert (trig.command, trig.param1) == (Cmd.DO_SET_CAM_TRIGG_DIST, 0.0)
    assert stop.command == Cmd.IMAGE_STOP_CAPTURE and stop.param1 == 0 and math.isnan(stop.param2)
    assert loiter.command == Cmd.NAV_LOITER_TO_ALT
    assert (loiter.param1, loiter.param2, loiter.param3, loiter.param4) == (1.0, -75.0, 0.0, 1.0)  # CCW: negative
    assert (loiter.lat_e7, loiter.lon_e7, loiter.alt_m) == (473889000, 85405000, 40.0)
    assert (land.command, land.lat_e7, land.lon_e7, land.alt_m) == (Cmd.NAV_LAND, 473852000, 85405000, 0.0)
    assert loiter.frame == land.frame == Frame.GLOBAL_RELATIVE_ALT_INT


def test_a_landing_pattern_without_loiter_to_alt_approaches_on_a_waypoint_with_its_speed(tmp_path):
    pattern = landing(useLoiterToAlt=False, stopTakingPhotos=False, useDoChangeSpeed=True, finalApproachSpeed=14.6)
    pattern["altitudesAreRelative"] = False
    items = read_plan(write_doc(tmp_path, plan_doc([pattern]))).mission[1:]
    assert [it.command for it in items] == [Cmd.DO_LAND_START, Cmd.DO_CHANGE_SPEED, Cmd.NAV_WAYPOINT, Cmd.NAV_LAND]
    assert (items[1].param1, items[1].param2, items[1].param3) == (0.0, 14.0, -1.0)  # QGC passes the speed as an int
    assert math.isnan(items[2].param4) and items[2].frame == items[3].frame == Frame.GLOBAL_INT


def test_a_version_1_landing_pattern_reads_its_older_keys(tmp_path):
    pattern = landing(version=1, loiterAltitudeRelative=False, landingAltitudeRelative=False)
    del pattern["altitudesAreRelative"], pattern["valueSetIsDistance"]
    pattern["loiterCoordinate"] = pattern.pop("landingApproachCoordinate")
    items = read_plan(write_doc(tmp_path, plan_doc([pattern]))).mission[1:]
    assert items[-2].command == Cmd.NAV_LOITER_TO_ALT and items[-1].frame == Frame.GLOBAL_INT


def test_the_fence_and_rally_sections_become_the_items_of_their_protocols(tmp_path):
    plan = read_plan(write_doc(tmp_path, plan_doc()))
    assert [it.command for it in plan.fence] == [5001] * 4 + [5002] * 3 + [5004, 5003, 5000]
    assert [it.param1 for it in plan.fence[:7]] == [4.0] * 4 + [3.0] * 3
    assert (plan.fence[7].param1, plan.fence[8].param1) == (120.0, 3000.0)
    assert (plan.fence[9].lat_e7, plan.fence[9].alt_m) == (473860000, 80.0)
    assert [(r.command, r.frame, r.alt_m) for r in plan.rally] == [(5100, 6, 60.0), (5100, 6, 80.0)]
    assert [it.seq for it in plan.fence] == list(range(10))


# --- round trips --------------------------------------------------------------------------------
def test_a_plan_written_and_read_again_is_the_same_plan_with_the_landing_pattern_folded_back(tmp_path):
    first = read_plan(write_doc(tmp_path, plan_doc()))
    out = tmp_path / "again.plan"
    write_plan(out, first)
    doc = json.loads(out.read_text())
    assert doc["mission"]["items"][-1]["complexItemType"] == "fwLandingPattern"  # QGC shows it as a pattern
    assert doc["mission"]["items"][-1]["loiterClockwise"] is False
    assert doc["mission"]["plannedHomePosition"] == HOME
    again = read_plan(out)
    assert same_items(first.mission, again.mission)
    assert same_items(first.fence, again.fence) and same_items(first.rally, again.rally)
    assert again.cruise_speed_mps == 16.0


def test_a_plan_through_a_waypoints_file_keeps_its_mission(tmp_path):
    plan = read_plan(write_doc(tmp_path, plan_doc()))
    wpl = tmp_path / "m.waypoints"
    left = write_mission_file(wpl, plan)
    assert left == ["10 fence items", "2 rally points"]
    back = read_mission_file(wpl)
    assert same_items(plan.mission, back.mission)
    assert same_items(read_mission_file(_through_plan(tmp_path, back)).mission, plan.mission)


def _through_plan(tmp_path, plan: Plan):
    path = tmp_path / "back.plan"
    write_mission_file(path, plan)
    return path


def test_a_jump_into_a_landing_pattern_keeps_it_as_simple_items(tmp_path):
    """The pattern's items have no doJumpId of their own in QGC: a jump to one of them keeps them simple."""
    plan = read_plan(write_doc(tmp_path, plan_doc([landing()])))
    jump = MissionItem(len(plan.mission), Cmd.DO_JUMP, Frame.MISSION, 4.0, 1.0)
    doc = plan_json(Plan((*plan.mission, jump)))
    assert [it["type"] for it in doc["mission"]["items"]] == ["SimpleItem"] * 6


def test_the_vehicle_accepts_the_flattened_survey_with_its_camera_and_landing_pattern(tmp_path):
    """Takeoff, camera triggering, QGC's IMAGE_STOP_CAPTURE with null parameters, the landing pattern."""
    plan = read_plan(write_doc(tmp_path, plan_doc()))
    assert len(Mission.from_items(list(plan.mission))) == len(plan.mission)


# --- QGC WPL 110 as pymavlink's mavwp reads and writes it ----------------------------------------
def every_command_items() -> list[MissionItem]:
    """Home and one item of each command of ArduPlane's table, each with its parameters."""
    rows = [
        (Cmd.NAV_WAYPOINT, 6, (0, 10, 5, 0), (47.39, 8.54, 100)),
        (Cmd.NAV_LOITER_UNLIM, 6, (0, 0, -80, 0), (47.391, 8.54, 100)),
        (Cmd.NAV_LOITER_TURNS, 6, (2, 0, 90, 1), (47.392, 8.54, 100)),
        (Cmd.NAV_LOITER_TIME, 6, (30, 0, 90, 1), (47.393, 8.54, 100)),
        (Cmd.NAV_LOITER_TO_ALT, 6, (1, 75, 0, 1), (47.394, 8.54, 60)),
        (Cmd.NAV_CONTINUE_AND_CHANGE_ALT, 6, (1, 0, 0, 0), (0, 0, 120)),
        (Cmd.NAV_TAKEOFF, 6, (15, 0, 0, 0), (0, 0, 50)),
        (Cmd.NAV_DELAY, 2, (10, -1, -1, -1), (0, 0, 0)),
        (Cmd.CONDITION_DELAY, 2, (5, 0, 0, 0), (0, 0, 0)),
        (Cmd.CONDITION_DISTANCE, 2, (100, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_CHANGE_SPEED, 2, (0, 18, -1, 0), (0, 0, 0)),
        (Cmd.DO_JUMP, 2, (2, 3, 0, 0), (0, 0, 0)),
        (Cmd.JUMP_TAG, 2, (7, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_JUMP_TAG, 2, (7, 1, 0, 0), (0, 0, 0)),
        (Cmd.DO_SET_SERVO, 2, (9, 1900, 0, 0), (0, 0, 0)),
        (Cmd.DO_REPEAT_SERVO, 2, (9, 1100, 3, 2), (0, 0, 0)),
        (Cmd.DO_SET_RELAY, 2, (0, 1, 0, 0), (0, 0, 0)),
        (Cmd.DO_REPEAT_RELAY, 2, (0, 2, 1, 0), (0, 0, 0)),
        (Cmd.DO_SET_CAM_TRIGG_DIST, 2, (40, 0, 1, 0), (0, 0, 0)),
        (Cmd.DO_DIGICAM_CONTROL, 2, (0, 0, 0, 0), (1, 0, 0)),
        (Cmd.IMAGE_START_CAPTURE, 2, (0, 2, 0, 0), (0, 0, 0)),
        (Cmd.IMAGE_STOP_CAPTURE, 2, (0, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_FENCE_ENABLE, 2, (1, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_SET_RESUME_REPEAT_DIST, 2, (50, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_SET_HOME, 6, (0, 0, 0, 0), (47.386, 8.542, 0)),
        (Cmd.DO_LAND_START, 2, (0, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_GO_AROUND, 2, (30, 0, 0, 0), (0, 0, 0)),
        (Cmd.DO_AUTOTUNE_ENABLE, 2, (1, 0, 0, 0), (0, 0, 0)),
        (Cmd.NAV_LAND, 6, (30, 0, 0, 0), (47.3852, 8.5405, 0)),
        (Cmd.NAV_RETURN_TO_LAUNCH, 2, (0, 0, 0, 0), (0, 0, 0)),
    ]
    items = [MissionItem(0, 16, Frame.GLOBAL_INT, lat_e7=473850000, lon_e7=85410000, alt_m=488.0)]
    for seq, (cmd, frame, p, (lat, lon, alt)) in enumerate(rows, 1):
        items.append(MissionItem(seq, cmd, frame, *map(float, p), round(lat * 1e7), round(lon * 1e7), float(alt)))
    return items


def test_mavwp_reads_what_we_write_item_for_item(tmp_path):
    items = every_command_items()
    path = tmp_path / "all.waypoints"
    write_wpl(path, items)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(items)
    for it in items:
        w = loader.wp(it.seq)
        assert (w.seq, w.command, w.autocontinue) == (it.seq, it.command, 1)
        assert w.frame == {5: 0, 6: 3}.get(it.frame, it.frame)  # written in the float frames
        assert (w.param1, w.param2, w.param3, w.param4) == (it.param1, it.param2, it.param3, it.param4)
        assert round(w.x * 1e7) == it.lat_e7 and round(w.y * 1e7) == it.lon_e7 and w.z == it.alt_m


def test_we_read_what_mavwp_writes(tmp_path):
    items = every_command_items()
    loader = mavwp.MAVWPLoader()
    for it in items:
        frame = {5: 0, 6: 3}.get(it.frame, it.frame)
        p = (it.param1, it.param2, it.param3, it.param4)
        loader.add(
            M.MAVLink_mission_item_message(1, 1, it.seq, frame, it.command, 0, 1, *p, it.lat_deg, it.lon_deg, it.alt_m)
        )
    path = tmp_path / "mavwp.txt"
    loader.save(str(path))
    assert same_items(read_wpl(path), items)


def test_a_wpl_with_mixed_tabs_and_spaces_and_gaps_in_seq_is_read_and_renumbered(tmp_path):
    path = tmp_path / "gaps.txt"
    path.write_text(
        "QGC WPL 110\n"
        "0 1 0 16 0 0 0 0 47.385 8.541 488 1\n"
        "# a comment\n"
        "\n"
        "4\t0  3\t16 0\t0 0 0   47.39\t8.54 100\t1\n"
        "9 0\t3 16\t0 0 0 0 47.391 8.54 100 1\r\n"
    )
    items = read_wpl(path)
    assert [it.seq for it in items] == [0, 1, 2]
    assert [it.lat_e7 for it in items] == [473850000, 473900000, 473910000]
    Mission.from_items(items)  # a store takes them as they are


def test_mission_planners_home_line_of_command_0_is_a_waypoint_and_a_bom_is_skipped(tmp_path):
    path = tmp_path / "mp.waypoints"
    path.write_text("\ufeffQGC WPL 110\n0\t1\t0\t0\t0\t0\t0\t0\t47.385\t8.541\t488\t1\n", encoding="utf-8")
    assert read_wpl(path)[0].command == Cmd.NAV_WAYPOINT
    assert read_mission_file(path).mission[0].command == Cmd.NAV_WAYPOINT


# --- a bad file is one line naming where and what ------------------------------------------------
def _refusal(argv, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("name", "text", "says"),
    [
        ("noise.txt", None, "not a text file"),
        (
            "nan.txt",
            "QGC WPL 110\n0 1 0 16 0 0 0 0 47.3 8.5 488 1\n1 0 3 16 0 0 0 0 nan 8.5 100 1\n",
            ":3: field 9 (latitude): nan is not a finite number",
        ),
        (
            "inf.txt",
            "QGC WPL 110\n0 1 0 16 0 0 0 0 47.3 8.5 488 1\n1 0 3 16 0 0 0 0 47 inf 100 1\n",
            ":3: field 10 (longitude): inf",
        ),
        ("far.txt", "QGC WPL 110\n0 1 0 16 0 0 0 0 470 8.5 488 1\n", ":2: field 9 (latitude): 470 outside -90..90"),
        ("short.txt", "QGC WPL 110\n0 1 0 16 0 0 0 47.3 8.5 488 1\n", ":2: expected 12 fields, got 11"),
        ("word.txt", "QGC WPL 110\n0 1 0 16 0 zero 0 0 47.3 8.5 488 1\n", ":2: field 6 (param2): 'zero'"),
        ("v120.txt", "QGC WPL 120\n0 1 0 16 0 0 0 0 47.3 8.5 488 1\n", ":1: "),
        ("nanalt.txt", "QGC WPL 110\n0 1 0 16 0 0 0 0 47.3 8.5 nan 1\n", ":2: field 11 (altitude): nan"),
    ],
)
def test_a_bad_waypoints_file_is_refused_in_one_line_naming_the_line_and_the_field(tmp_path, capsys, name, text, says):
    path = tmp_path / name
    if text is None:
        path.write_bytes(bytes(random.Random(7).randrange(256) for _ in range(4000)))
    else:
        path.write_text(text)
    assert says in _refusal(["mission", "show", str(path)], capsys)


def _without(doc: dict, *keys) -> dict:
    doc = json.loads(json.dumps(doc))
    target = doc
    for k in keys[:-1]:
        target = target[k]
    del target[keys[-1]]
    return doc


def _with(doc: dict, value, *keys) -> dict:
    doc = json.loads(json.dumps(doc))
    target = doc
    for k in keys[:-1]:
        target = target[k]
    target[keys[-1]] = value
    return doc


@pytest.mark.parametrize(
    ("doc", "says"),
    [
        (_with(plan_doc(), 2, "version"), "version: 2 unsupported (1)"),
        (_with(plan_doc(), 1, "mission", "version"), "mission.version: 1 unsupported (2)"),
        (_with(plan_doc(), "Mission", "fileType"), "fileType: 'Mission' is not 'Plan'"),
        (_without(plan_doc(), "mission", "plannedHomePosition"), "mission.plannedHomePosition: missing"),
        (_without(plan_doc(), "mission", "items", 1, "command"), "mission.items[1].command: missing"),
        (
            _with(plan_doc(), [0, 0, 0, None, None, 8.54, 100], "mission", "items", 1, "params"),
            "mission.items[1].params[4] (latitude): nan is not a finite number",
        ),
        (_with(plan_doc(), [0, 0, 0], "mission", "items", 1, "params"), "mission.items[1].params: has 3 values, not 7"),
        (
            _with(plan_doc(), 99, "mission", "items", 3, "params", 0),
            "mission.items[3].params[0]: DO_JUMP to doJumpId 99",
        ),
        (_without(plan_doc(), "mission", "items", 4, "landCoordinate"), "mission.items[4].landCoordinate: missing"),
        (_with(plan_doc(), "StructureScan", "mission", "items", 2, "complexItemType"), "StructureScan"),
        (_with(plan_doc(), [[47.3, 8.5]], "geoFence", "polygons", 0, "polygon"), "geoFence.polygons[0].polygon: has 1"),
        (_with(plan_doc(), -5, "geoFence", "circles", 0, "circle", "radius"), "geoFence.circles[0].circle.radius"),
        (_with(plan_doc(), [[47.3, "x", 60]], "rallyPoints", "points"), "rallyPoints.points[0][1]"),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_a_bad_plan_is_refused_in_one_line_naming_the_json_path_and_the_field(tmp_path, capsys, doc, says):
    err = _refusal(["mission", "show", str(write_doc(tmp_path, doc))], capsys)
    assert says in err and "p.plan" in err


def test_a_plan_that_is_not_json_names_its_line_and_column(tmp_path, capsys):
    path = tmp_path / "broken.plan"
    path.write_text('{\n  "fileType": "Plan",\n  "version": 1,,\n}')
    assert "line 3 column" in _refusal(["mission", "show", str(path)], capsys)


def test_convert_writes_either_format_from_either(tmp_path, capsys):
    src = write_doc(tmp_path, plan_doc())
    wpl, plan = tmp_path / "m.waypoints", tmp_path / "m.plan"
    assert main(["mission", "convert", str(src), str(wpl)]) == 0
    assert "not 10 fence items, 2 rally points" in capsys.readouterr().out
    assert main(["mission", "convert", str(wpl), "--out", str(plan)]) == 0
    assert same_items(read_plan(plan).mission, read_plan(src).mission)
    assert main(["mission", "show", str(src)]) == 0
    shown = capsys.readouterr().out
    assert "LOITER_TO_ALT" in shown and "fence   9 5000" in shown and "rally   1 5100" in shown
    assert "would refuse" not in shown


# --- QGC's upload and download of a plan with a landing pattern --------------------------------
def _qgc_upload(gcs, items: tuple[MissionItem, ...]):
    """As QGC's PlanManager: MISSION_COUNT, each MISSION_REQUEST_INT answered with its
    MISSION_ITEM_INT (the plan's frame and parameters, NaN where QGC leaves them unset)."""
    m = mavlink
    gcs.send(m.MAVLink_mission_count_message(1, 1, len(items), 0))
    while True:
        req = gcs.peer.recv(lambda x: x.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), 2.0)
        assert req is not None
        if req.get_type() == "MISSION_ACK":
            return req
        it = items[req.seq]
        gcs.send(
            m.MAVLink_mission_item_int_message(
                1, 1, it.seq, it.frame, it.command, 0, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.lat_e7, it.lon_e7, it.alt_m, 0,
            )
        )  # fmt: skip


def test_qgc_s_upload_then_download_of_a_plan_with_a_landing_pattern_returns_its_items_and_pattern(gcs):
    """The shipped survey plan (a takeoff, a survey, a fixed-wing landing pattern) up and down
    as QGC moves it: the same items come back (home aside: the vehicle's own), and the
    landing pattern folds back into QGC's ComplexItem with its geometry, so QGC rebuilds it."""
    from dataclasses import replace

    from autopilot.link.mission_client import mission_download
    from sitl.sim.scenario import SCENARIO_DIR

    plan = read_plan(SCENARIO_DIR / "survey.plan")
    sent = plan.mission
    assert _qgc_upload(gcs, sent).type == mavlink.MAV_MISSION_ACCEPTED
    got = mission_download(gcs.peer, mavlink.MAV_MISSION_TYPE_MISSION).items
    back = tuple(
        MissionItem(
            m.seq, m.command, {5: 0, 6: 3}.get(m.frame, m.frame), m.param1, m.param2, m.param3, m.param4,
            m.x, m.y, m.z, 0, m.autocontinue,
        )
        for m in got
    )  # fmt: skip
    float_frames = [replace(it, frame={5: 0, 6: 3}.get(it.frame, it.frame)) for it in sent]
    assert len(back) == len(sent) and same_items(back[1:], float_frames[1:])
    pattern = [i for i in plan_json(Plan(back))["mission"]["items"] if i.get("complexItemType") == "fwLandingPattern"]
    original = [i for i in json.loads((SCENARIO_DIR / "survey.plan").read_text())["mission"]["items"]][-1]
    assert len(pattern) == 1
    for key in ("landCoordinate", "landingApproachCoordinate", "loiterRadius", "loiterClockwise", "stopTakingPhotos"):
        assert pattern[0][key] == pytest.approx(original[key], abs=1e-6), key
