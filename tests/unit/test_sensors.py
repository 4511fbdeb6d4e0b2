"""Sensor models and the simulator's determinism."""

import dataclasses
import math

import pytest

from sitl.sim.scenario import load_scenario
from sitl.sim.sensors import SensorConfig, SensorSuite
from sitl.sim.simulator import Simulation


def test_with_noise_off_sensors_equal_truth():
    sim = Simulation(load_scenario("paper_sinusoid"), noise=False)
    for _ in range(30):
        sim.advance()
    t = sim.truth
    suite = SensorSuite(SensorConfig(noise=False, gps_latency_s=0.0))
    imu = suite.imu(t)
    assert imu.gyro_rads == t.rates_rads and imu.accel_mps2 == t.specific_force_mps2
    assert imu.airspeed_mps == t.eas_mps
    gps = suite.gps(t)
    assert (gps.lat_deg, gps.lon_deg, gps.vel_ned_mps) == (t.lat_deg, t.lon_deg, t.vel_ned_mps)


def test_gps_comes_at_4_hz_and_late_by_its_latency():
    sim = Simulation(load_scenario("paper_sinusoid"), noise=False)
    suite = SensorSuite(SensorConfig(noise=False, gps_latency_s=0.1))
    fixes = []
    for _ in range(100):
        sim.advance()
        g = suite.gps(sim.truth)
        if g:
            fixes.append(g)
    assert len(fixes) == 9  # 2 s at 4 Hz, the first fix at the first frame
    last = fixes[-1]
    assert last.tow_ms - suite.tow0_ms == pytest.approx((last.t_s - 0.1) * 1000, abs=21)


@pytest.mark.parametrize("noise", [True, False])
def test_two_runs_with_one_seed_give_bit_identical_sensor_streams(noise):
    def stream(seed):
        sim = Simulation(load_scenario("sinusoid_crosswind"), seed=seed, noise=noise)
        out = []
        for _ in range(200):
            out.append(sim.sensor_payload())
            sim.advance()
        return b"".join(out)

    assert stream(5) == stream(5)
    if noise:
        assert stream(5) != stream(6)


def test_magnetometer_sees_the_earth_field_rotated_into_the_body():
    sim = Simulation(load_scenario("paper_sinusoid"), noise=False)
    imu = SensorSuite(SensorConfig(noise=False)).imu(sim.truth)
    assert math.hypot(*imu.mag_gauss) == pytest.approx(math.hypot(0.27, 0.02, 0.30), rel=1e-9)


@pytest.mark.parametrize(
    "scenario",
    ["sinusoid_crosswind", "gps_loss_wind", "lemniscate"],
    ids=["5 m/s from the west", "6 m/s from the west", "3 m/s from 200 deg"],
)
def test_the_simulated_air_mass_moves_with_the_scenarios_wind_from_the_first_frame(scenario):
    # GIVEN a scenario with a steady wind, turbulence off; THEN the air mass JSBSim flies in
    # moves with it after the start's trim (JSBSim's run_ic once set it back to still air,
    # and every steady wind was lost), and the ground velocity is the air velocity plus it
    sc = dataclasses.replace(load_scenario(scenario), turbulence="none")
    sim = Simulation(sc, noise=False)
    for _ in range(50):
        sim.advance()
    t = sim.truth
    wind_n, wind_e = sc.wind_ned_mps
    assert t.wind_ned_mps[0] == pytest.approx(wind_n, abs=1e-6)
    assert t.wind_ned_mps[1] == pytest.approx(wind_e, abs=1e-6)
    air_n = t.vel_ned_mps[0] - wind_n
    air_e = t.vel_ned_mps[1] - wind_e
    assert math.hypot(air_n, air_e) == pytest.approx(t.airspeed_mps, abs=0.3)
