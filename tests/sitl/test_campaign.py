"""Monte-Carlo campaigns: the same code path on a local process pool and on a Dask cluster."""

import math
from concurrent.futures import ProcessPoolExecutor

import pytest

from autopilot.estimation.calibration import level_angles
from hal.atmosphere import GRAVITY_MPS2
from sitl.runners.campaign import campaign, summary, vary
from sitl.runners.orchestrate import run_sitl
from sitl.sim.scenario import load_scenario
from sitl.sim.sensors import SensorConfig, SensorSuite


def test_small_campaign_on_a_local_pool(tmp_path):
    with ProcessPoolExecutor(2) as pool:
        rows = campaign("quick_line", 2, {"start", "wind"}, pool, tmp_path, seed=11, duration=25.0)
    assert len(rows) == 2 and all(r["completed"] for r in rows)
    assert rows[0]["start_east_m"] != rows[1]["start_east_m"]
    assert "runs 2" in summary(rows)
    assert {r["scenario"] for r in rows} == {"quick_line"}  # each run keeps the scenario's name


def test_small_campaign_on_a_local_dask_cluster(tmp_path):
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        rows = campaign("quick_line", 2, {"wind"}, client.get_executor(), tmp_path, seed=11, duration=25.0)
    assert len(rows) == 2 and all(r["completed"] for r in rows)
    assert rows[0]["wind_mps"] != rows[1]["wind_mps"]


def test_a_board_calibrated_on_the_stand_measures_its_own_biases_and_holds_the_bank_limit(tmp_path):
    """Seed 40's board reads about 0.6 degree of false bank: uncalibrated, the flight banked
    18.8 degrees against the 17-degree limit. The stand measures the simulated sensors' own
    seeded biases through the daemon, and the calibrated flight stays within a degree."""
    path = tmp_path / "quick_line.toml"  # the simulator process reads the scenario from disk
    path.write_text(vary(load_scenario("quick_line"), 40, {"start", "wind"}).to_toml())
    sc = load_scenario(str(path))
    sensors = SensorSuite(SensorConfig(), seed=sc.seed)  # the board the simulator will build
    fly = dict(gcs=None, report=False, progress=False, duration_s=40.0, spin_us=0)
    calibrated = run_sitl(sc, out=tmp_path / "calibrated", calibrate=True, **fly)
    raw = run_sitl(sc, out=tmp_path / "raw", **fly)
    stored = calibrated["calibration"]
    roll, pitch = level_angles((sensors.accel_bias[0], sensors.accel_bias[1], sensors.accel_bias[2] - GRAVITY_MPS2))
    assert (stored["AHRS_TRIM_X"], stored["AHRS_TRIM_Y"]) == pytest.approx((roll, pitch), abs=math.radians(0.05))
    offsets = tuple(stored[n] for n in ("INS_GYROFFS_X", "INS_GYROFFS_Y", "INS_GYROFFS_Z"))
    assert offsets == pytest.approx(sensors.gyro_bias, abs=math.radians(0.02))
    assert raw["calibration"] is None
    assert calibrated["bank_max_deg"] <= 17.0 + 1.0 < raw["bank_max_deg"]


@pytest.mark.parametrize("seed", [38, 40, 64], ids=["reversal at 1.9 s", "left capture turn", "right capture turn"])
def test_a_capture_turn_on_the_true_attitude_banks_past_the_limit_by_under_half_a_degree(tmp_path, seed):
    """The roll loop alone (the law flies the simulator's truth): a step to full bank, or a
    reversal near it, used to overshoot by up to 0.9 degree (the demand's slew stopped dead at
    the limit while the aircraft still rolled at 45 deg/s); the demand now eases in."""
    path = tmp_path / "quick_line.toml"
    path.write_text(vary(load_scenario("quick_line"), seed, {"start", "wind"}).to_toml())
    m = run_sitl(
        load_scenario(str(path)), out=tmp_path, truth=True, gcs=None, report=False, progress=False, duration_s=8.0
    )
    assert m["bank_max_deg"] < 17.0 + 0.5
