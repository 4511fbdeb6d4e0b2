"""The whole flight, ground to ground, in lockstep: the real daemon flies each ground-start
scenario from the throw to its disarm on the ground, where the run ends."""

import json

import pytest

from autopilot.mission import Cmd
from sitl.runners.landing import landing_ok
from sitl.runners.orchestrate import run_sitl

pytestmark = pytest.mark.skipif(
    not hasattr(Cmd, "NAV_LAND"), reason="the daemon has no landing yet: NAV_LAND is refused at upload"
)


@pytest.mark.parametrize(
    "scenario, go_arounds",
    [("circuit", 0), ("circuit_go_around", 1), ("catapult_survey", 0)],
)
def test_each_ground_start_scenario_flies_from_the_launch_to_the_disarm_and_the_run_ends_there(
    tmp_path, scenario, go_arounds
):
    m = run_sitl(scenario, lockstep=True, out=tmp_path, gcs=None, progress=False)
    bus = json.loads((tmp_path / "bus.json").read_text())
    assert m["completed"] and bus["vehicle"]["finished_s"] is not None
    assert bus["sim_time_s"] < bus["vehicle"]["finished_s"] + 1.0  # the run stopped at the disarm
    assert m["launch_ok"] and m["takeoff_climb_s"] < 20.0
    assert m["go_arounds"] == go_arounds
    assert landing_ok(m), {k: m[k] for k in ("touchdown_along_m", "touchdown_across_m", "touchdown_sink_mps")}
    assert m["bank_max_below_5m_deg"] < 10.0
    assert 0.0 < m["disarm_after_touchdown_s"] < 60.0
    assert (tmp_path / "report" / "approach.png").exists()
