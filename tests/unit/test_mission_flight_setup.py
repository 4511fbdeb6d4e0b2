"""``minave sitl --mission``'s set-up and metrics without a flight: the plan checked and
installed for the daemon, the scenario moved to the plan's home, per-item and camera figures."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot.mission import Cmd, Frame, MissionItem, read_wpl, write_wpl
from sitl.runners.mission_flight import install_plan, mission_metrics
from sitl.sim.scenario import load_scenario

HOME = (19.6, -99.0, 2300.0)


def _items(extra: list[MissionItem] | None = None) -> list[MissionItem]:
    lat0, lon0 = round(HOME[0] * 1e7), round(HOME[1] * 1e7)
    rel = Frame.GLOBAL_RELATIVE_ALT
    return [
        MissionItem(0, Cmd.NAV_WAYPOINT, Frame.GLOBAL, lat_e7=lat0, lon_e7=lon0, alt_m=HOME[2]),
        MissionItem(1, Cmd.NAV_TAKEOFF, rel, 15.0, alt_m=60.0),
        MissionItem(2, Cmd.NAV_WAYPOINT, rel, lat_e7=lat0 + 50_000, lon_e7=lon0, alt_m=60.0),
        *(extra or []),
    ]


def _files(tmp_path):
    return tmp_path / "mission.waypoints", tmp_path / "fence.waypoints", tmp_path / "rally.waypoints"


def test_a_plan_that_takes_off_is_installed_and_flown_from_the_ground_at_its_home(tmp_path):
    plan = tmp_path / "p.waypoints"
    write_wpl(plan, _items())
    sc, items = install_plan(load_scenario("quick_line"), plan, None, None, _files(tmp_path))
    assert (sc.lat_deg, sc.lon_deg, sc.terrain_m) == pytest.approx(HOME)  # the field at home's altitude
    assert sc.on_ground and sc.launch is not None and sc.launch.kind == "hand"
    assert sc.heading_deg == pytest.approx(0.0, abs=0.5)  # toward the first waypoint, north
    assert len(read_wpl(tmp_path / "mission.waypoints")) == 3
    assert load_scenario(sc.source).lat_deg == pytest.approx(HOME[0])  # the simulator's own file says the same


def test_a_plan_the_vehicle_would_refuse_is_an_error_before_the_flight(tmp_path):
    plan = tmp_path / "p.waypoints"
    write_wpl(plan, _items([MissionItem(3, Cmd.NAV_VTOL_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT, alt_m=30.0)]))
    with pytest.raises(ValueError, match="VTOL_TAKEOFF"):
        install_plan(load_scenario("quick_line"), plan, None, None, _files(tmp_path))


def test_photos_and_their_spacing_error_leave_out_the_gap_between_transects():
    items = (*_items(), MissionItem(3, Cmd.DO_SET_CAM_TRIGG_DIST, Frame.MISSION, 40.0))
    events = [(float(k), 5, 1300.0, 41.0 * k, 0.0) for k in range(5)]  # 41 m apart
    events += [(float(k), 5, 1100.0, 41.0 * k + 1, 0.0) for k in range(5)]  # shutter closing: not photos
    events += [(10.0, 5, 1300.0, 41.0 * 4, 500.0), (11.0, 5, 1300.0, 41.0 * 4, 539.0)]  # the next transect
    truth = {"t_s": [0.0], "north_m": [0.0], "east_m": [0.0]}
    m = mission_metrics(items, load_scenario("quick_line"), truth, {"output_events": events}, _missing(), {})
    assert m["photos"] == 7
    assert m["trigger_spacing_err_m"] == pytest.approx(math.sqrt((4 * 1.0 + 1.0) / 5), abs=0.01)
    assert m["items_reached"] == 0 and not m["waypoints_reached_in_order"]


def _missing() -> Path:
    return Path("/nonexistent/flight.tlog")


def test_a_scenarios_mission_section_names_its_files_relative_to_it(tmp_path):
    from sitl.sim.scenario import ScenarioError, parse_scenario

    data = {
        "start": {"lat_deg": 19.5, "lon_deg": -99.1},
        "path": {"type": "line", "bearing_deg": 0.0},
        "mission": {"file": "s.plan"},
    }
    sc = parse_scenario(data, str(tmp_path / "x.toml"))
    assert sc.mission_file == "s.plan" and sc.mission_fence == ""
    with pytest.raises(ScenarioError, match="must be a string"):
        parse_scenario({**data, "mission": {"file": 3}}, "x")
    assert load_scenario_roundtrip(sc).mission_file == "s.plan"


def load_scenario_roundtrip(sc):
    import tomllib

    from sitl.sim.scenario import parse_scenario

    return parse_scenario(tomllib.loads(sc.to_toml()), "again")
