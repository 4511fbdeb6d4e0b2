"""One SITL flight per fault: it stays airborne, the named failsafe triggers in time, it recovers."""

import json

import pytest

from sitl.benches.faults import FAULT_CASES, run_fault_case

TRIGGER_LIMIT_S = {
    "gps_loss": 2.0,
    "gps_glitch": 1.0,
    "pitot_blockage": 5.0,
    "imu_loss": 1.0,
    "rc_loss": 2.0,
    "gcs_link_loss": 6.0,
    "sensor_freeze": 1.0,
}


@pytest.mark.parametrize("case", FAULT_CASES, ids=[c.name for c in FAULT_CASES])
def test_survives_fault_with_its_failsafe(case, tmp_path):
    r = run_fault_case(case, tmp_path)
    assert r["airborne"] and r["completed"], r
    if case.expect:
        assert r["triggered"], f"{case.expect!r} never announced: {r['events']}"
        assert r["trigger_after_s"] <= TRIGGER_LIMIT_S[case.name]
    if case.name == "gcs_link_loss":
        assert r["final_mode"] == "RTL" and "GCS link regained" in r["events"]
    else:
        assert r["recover_s"] is not None and r["recover_s"] < 30.0
        assert r["xtrack_max_during_m"] < 15.0
    if case.name == "bus_corruption":
        assert r["mnav_bad_checksum"] > 0


def test_minave_sitl_applies_the_gcs_link_loss_of_a_scenario_file(tmp_path):
    """Not only the fault bench: a scenario's gcs_link_loss reaches the daemon through run_sitl."""
    from sitl.runners.orchestrate import run_sitl
    from sitl.sim.scenario import load_scenario

    path = tmp_path / "gcs_loss.toml"
    path.write_text(
        '[start]\nlat_deg = 19.51\nlon_deg = -99.13\nalt_m = 120.0\n[path]\ntype = "line"\nbearing_deg = 0.0\n'
        'length_m = 8000.0\n[run]\nduration_s = 40.0\n[[faults]]\nkind = "gcs_link_loss"\nstart_s = 15.0\n'
        "duration_s = 10.0\n"
    )
    metrics = run_sitl(
        load_scenario(str(path)), lockstep=True, out=tmp_path / "run", gcs=None, report=False, progress=False
    )
    events = [e["text"] for e in json.loads((tmp_path / "run" / "events.json").read_text())]
    assert metrics["final_mode"] == "RTL" and "GCS failsafe: RTL" in events
