"""``minave sitl --mission``: a survey plan flown by the real daemon against the simulator:
every waypoint reached in order and reported per item, the camera's photos on its servo
output counted with their true spacing."""

from __future__ import annotations

import json

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Cmd, Frame, MissionItem, write_wpl
from sitl.runners.orchestrate import run_sitl_command
from tests.conftest import waypoint_from

HOME = (19.51, -99.13, 2240.0)  # quick_line's


def _survey(path) -> None:
    home = LocalFrame(*HOME)

    def wp(seq: int, n: float, e: float) -> MissionItem:
        return waypoint_from(home, seq, n, e)

    lat0, lon0 = round(HOME[0] * 1e7), round(HOME[1] * 1e7)
    items = [
        MissionItem(0, Cmd.NAV_WAYPOINT, Frame.GLOBAL, lat_e7=lat0, lon_e7=lon0, alt_m=HOME[2]),
        wp(1, 400, 0),  # the transect's start
        MissionItem(2, Cmd.DO_SET_CAM_TRIGG_DIST, Frame.MISSION, 40.0, 0.0, 1.0),
        wp(3, 1200, 0),  # its end: 800 m, 20 spacings
        MissionItem(4, Cmd.DO_SET_CAM_TRIGG_DIST, Frame.MISSION, 0.0),
        wp(5, 1200, 300),
        MissionItem(6, Cmd.NAV_RETURN_TO_LAUNCH, Frame.MISSION),
    ]  # fmt: skip
    write_wpl(path, items)


def test_a_survey_mission_is_flown_in_order_and_its_photos_counted_with_their_spacing(tmp_path):
    plan = tmp_path / "survey.waypoints"
    _survey(plan)
    out = tmp_path / "run"
    status = run_sitl_command("quick_line", out, report=False, lockstep=True, gcs=None, duration_s=110.0, mission=plan)
    assert status in (0, 1)
    m = json.loads((out / "metrics.json").read_text())["mission"]
    by_seq = {r["seq"]: r for r in m["items"]}
    assert m["waypoints_reached_in_order"] and all(by_seq[s]["reached"] for s in (1, 2, 3, 4, 5))
    assert by_seq[6]["reached"] and m["all_items_reached_in_order"]  # the RTL item too, as it hands over
    assert by_seq[3]["distance_m"] < 30.0
    assert abs(m["photos"] - 21) <= 1  # one at the start (p3) and one each 40 m of the 800
    assert m["trigger_spacing_err_m"] is not None and m["trigger_spacing_err_m"] <= 3.0


def test_a_scenarios_mission_section_flies_its_plan(tmp_path):
    from sitl.sim.scenario import SCENARIO_DIR

    _survey(tmp_path / "survey.waypoints")
    scenario = tmp_path / "survey.toml"
    scenario.write_text((SCENARIO_DIR / "quick_line.toml").read_text() + '\n[mission]\nfile = "survey.waypoints"\n')
    out = tmp_path / "run"
    assert run_sitl_command(str(scenario), out, report=False, lockstep=True, gcs=None, duration_s=80.0) in (0, 1)
    m = json.loads((out / "metrics.json").read_text())["mission"]
    assert [r["seq"] for r in m["items"] if r["reached"]][:3] == [1, 2, 3]


def test_the_shipped_survey_plan_meets_its_targets_with_the_estimator_on_in_wind(tmp_path):
    """survey.plan (QGC's survey of 8 transects 800 m long 60 m apart at 100 m, the camera
    every 40 m, a fixed-wing landing pattern) in 5 m/s across the transects: every item
    reached in order (the landing at the disarm), the photos the plan asks within one, their
    spacing within 3 m RMS, 1.5 m cross-track RMS on the transects, landed and disarmed; the
    flight given the plan's time, not the scenario's default."""
    from sitl.benches.survey import SCENARIO, survey_ok
    from sitl.runners.orchestrate import run_sitl

    m = run_sitl(SCENARIO, out=tmp_path, gcs=None, report=False, progress=False)
    mission = m["mission"]
    row = {**mission, "disarmed_on_ground": m["disarm_after_touchdown_s"] is not None}
    assert mission["items_reached"] == mission["items_total"] == 54
    assert survey_ok(row), {k: v for k, v in mission.items() if k != "items"}
    assert mission["photos_planned"] == 8 * 20
    assert all(t["xtrack_rms_m"] is not None for t in mission["transects"]) and len(mission["transects"]) == 8


def test_a_camera_on_a_relay_reaches_the_simulator_and_its_photos_are_counted(tmp_path):
    """CAM_TRIGG_TYPE 1: the shutter is relay 0, which the SITL bus carries to the simulator
    beside the MNAV servo packet (the MNAV100CA has no relay): the photos counted as on a servo."""
    plan = tmp_path / "survey.waypoints"
    _survey(plan)
    out = tmp_path / "run"
    status = run_sitl_command(
        "quick_line", out, report=False, lockstep=True, gcs=None, duration_s=110.0, mission=plan,
        overrides={"CAM_TRIGG_TYPE": 1.0},
    )  # fmt: skip
    assert status in (0, 1)
    bus = json.loads((out / "bus.json").read_text())
    assert {relay for _, relay, _, _, _ in bus["relay_events"]} == {0}
    m = json.loads((out / "metrics.json").read_text())["mission"]
    assert abs(m["photos"] - 21) <= 1 and m["trigger_spacing_err_m"] <= 3.0
