"""Whole-aircraft flights: the real daemon process flies the JSBSim model over the UDP bus."""

import json

import pytest

from sitl.orchestrate import run_sitl


def test_flies_a_short_line_in_lockstep_and_writes_metrics_tlog_and_report(tmp_path):
    m = run_sitl("quick_line", lockstep=True, out=tmp_path, gcs=None, progress=False)
    assert m["completed"] and m["bus_lost_frames"] == 0
    assert m["join_time_s"] is not None and m["xtrack_rms_m"] < 1.5
    assert m["alt_err_rms_m"] < 1.5 and m["airspeed_err_rms_mps"] < 1.0
    # true bank: the limit applies to the estimated attitude, whose error in a saturated turn is ~2 deg
    assert m["bank_max_deg"] < 20.0
    saved = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("law", "scenario", "seed", "sim_time_s", "wall_time_s", "join_time_s", "dubins_time_s",
                "xtrack_rms_m", "xtrack_max_m", "bank_max_deg", "airspeed_err_rms_mps", "alt_err_rms_m",
                "loop_overruns", "bus_lost_frames", "completed", "trajectory_sha256"):
        assert key in saved
    assert (tmp_path / "flight.tlog").stat().st_size > 10_000
    assert len(list((tmp_path / "report").glob("*.png"))) >= 7


def test_lockstep_is_deterministic_for_one_seed(tmp_path):
    runs = [run_sitl("quick_line", lockstep=True, out=tmp_path / f"r{i}", gcs=None, progress=False,
                     report=False, duration_s=20.0, seed=seed)["trajectory_sha256"]
            for i, seed in enumerate((3, 3, 4))]
    assert runs[0] == runs[1] != runs[2]


@pytest.mark.parametrize("law", ["l1", "npfg", "vf"])
def test_every_law_flies_the_airframe(tmp_path, law):
    m = run_sitl("quick_line", law=law, lockstep=True, out=tmp_path, gcs=None, progress=False, report=False,
                 truth=True)
    assert m["completed"] and m["join_time_s"] is not None and m["law"] == law


def test_same_trajectory_in_lockstep_at_any_speed_and_any_bus_wait(tmp_path):
    fast = run_sitl("quick_line", lockstep=True, out=tmp_path / "fast", gcs=None, progress=False, report=False,
                    duration_s=15.0, seed=9)
    blocking = run_sitl("quick_line", lockstep=True, out=tmp_path / "blocking", gcs=None, progress=False,
                        report=False, duration_s=15.0, seed=9, spin_us=0)
    paced = run_sitl("quick_line", lockstep=False, speedup=20.0, out=tmp_path / "paced", gcs=None, progress=False,
                     report=False, duration_s=15.0, seed=9)
    assert fast["trajectory_sha256"] == blocking["trajectory_sha256"] == paced["trajectory_sha256"]
    assert paced["x_realtime"] < 25.0
