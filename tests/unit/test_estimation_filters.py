"""The estimator's filters one by one (attitude, air data, wind) and truth as the source."""

import math
import random

import pytest

from autopilot.estimation.air_data import AirDataFilter
from autopilot.estimation.attitude import AttitudeFilter
from autopilot.estimation.estimator import TruthEstimator
from autopilot.estimation.geodesy import LocalFrame
from autopilot.estimation.state import NavState
from autopilot.estimation.wind import WIND_SETTLED_S, WIND_TAU_S, learn_wind
from autopilot.vehicle import all_params
from hal.atmosphere import GRAVITY_MPS2, P0_PA, isa_pressure_pa
from hal.contracts import AirspeedSample, GnssSample, ImuSample, TruthSample

LAT, LON = 19.51, -99.13


@pytest.mark.parametrize("roll_deg, pitch_deg", [(0.0, 0.0), (20.0, 0.0), (-35.0, 5.0), (10.0, -15.0)])
def test_the_first_attitude_is_levelled_from_the_accelerometer(roll_deg, pitch_deg):
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    g = GRAVITY_MPS2  # at rest the specific force is gravity's reaction, in body axes
    accel = (g * math.sin(p), -g * math.sin(r) * math.cos(p), -g * math.cos(r) * math.cos(p))
    s = NavState()
    AttitudeFilter(all_params()).level(ImuSample(0, accel, (0.0, 0.0, 0.0)), s, (0.0, 0.0, 0.0))
    assert s.attitude_ok
    assert (math.degrees(s.roll_rad), math.degrees(s.pitch_rad)) == pytest.approx((roll_deg, pitch_deg), abs=1e-6)


@pytest.mark.parametrize("bias_rads", [(0.01, 0.0, 0.0), (0.0, -0.02, 0.0), (0.005, 0.01, 0.0)])
def test_a_gyro_bias_is_learnt_while_the_accelerometer_holds_the_tilt(bias_rads):
    f, s = AttitudeFilter(all_params()), NavState()
    level = ImuSample(0, (0.0, 0.0, -GRAVITY_MPS2), bias_rads)
    f.level(level, s, (0.0, 0.0, 0.0))
    for k in range(1, 12_000):  # 120 s at 100 Hz, parked
        m = ImuSample(k * 10_000, (0.0, 0.0, -GRAVITY_MPS2), bias_rads)
        f.update(m, 0.01, f.rates(m), s, (0.0, 0.0, 0.0))
    assert f.bias[:2] == pytest.approx(list(bias_rads[:2]), abs=1e-3)
    assert abs(math.degrees(s.roll_rad)) < 0.5 and abs(math.degrees(s.pitch_rad)) < 0.5


@pytest.mark.parametrize("pressure_alt_m, temp_c", [(0.0, 15.0), (2240.0, 20.0), (3000.0, -5.0)])
def test_true_airspeed_grows_with_altitude_as_the_air_thins(pressure_alt_m, temp_c):
    s = NavState(pressure_pa=isa_pressure_pa(pressure_alt_m), temp_c=temp_c)
    tas = AirDataFilter(all_params()).on_airspeed(AirspeedSample(0, 15.0), 0.02, s, (0.0, 0.0, 0.0))
    rho = s.pressure_pa / (287.05 * (temp_c + 273.15))
    assert tas == pytest.approx(15.0 * math.sqrt(1.225 / rho), rel=1e-9)
    assert (pressure_alt_m == 0.0 and temp_c == 15.0) == (abs(tas - 15.0) < 0.01)


@pytest.mark.parametrize("headwind_mps", [0.0, 9.0, 15.0], ids=["calm", "9 m/s headwind", "15 m/s headwind"])
def test_a_healthy_pitot_flying_into_a_wind_not_yet_learnt_is_not_failed(headwind_mps):
    # GIVEN a start into a headwind stronger than ARSPD_FAIL_MPS (17 m/s airspeed, the ground
    # speed 17 less the wind) with the wind estimate still at zero; THEN the pitot is not
    # failed while the wind is learnt, and once it is, it agrees with ground speed less wind
    params = all_params()
    air = AirDataFilter(params)
    s = NavState(pressure_pa=P0_PA, temp_c=15.0, gps_ok=True, airspeed_mps=17.0)
    ground = (17.0 - headwind_mps, 0.0, 0.0)
    dt, t = 0.02, 0.0
    while t < 3.0 * WIND_SETTLED_S:
        tas = air.on_airspeed(AirspeedSample(int(t * 1e6), 17.0), dt, s, ground)
        if s.airspeed_ok:
            learn_wind(s, tas, dt, ground)
        assert s.airspeed_ok, f"failed at {t:.1f} s"
        t += dt
    assert s.wind_ne_mps[0] == pytest.approx(-headwind_mps, abs=0.05 * headwind_mps + 0.01)


def test_a_pitot_that_disagrees_with_the_ground_speed_is_failed_and_replaced():
    params = all_params()
    air = AirDataFilter(params)
    s = NavState(pressure_pa=P0_PA, temp_c=15.0, gps_ok=True, airspeed_mps=17.0, wind_learnt_s=WIND_SETTLED_S)
    ground = (17.0, 0.0, 0.0)  # calm: 17 m/s over the ground
    t = 0.0
    while s.airspeed_ok and t < 10.0:
        air.on_airspeed(AirspeedSample(int(t * 1e6), 2.0), 0.02, s, ground)  # blocked: reads 2 m/s
        t += 0.02
    assert not s.airspeed_ok
    assert t == pytest.approx(params["ARSPD_FAIL_S"], abs=0.05)
    assert s.airspeed_mps == pytest.approx(17.0)  # the synthetic airspeed


@pytest.mark.parametrize("wind_ne", [(0.0, 5.0), (-4.0, 3.0), (8.0, -8.0)])
def test_the_wind_is_ground_velocity_less_air_velocity_learnt_over_its_time_constant(wind_ne):
    s = NavState(gps_ok=True, yaw_rad=math.radians(30.0))
    tas = 17.0
    ground = (tas * math.cos(s.yaw_rad) + wind_ne[0], tas * math.sin(s.yaw_rad) + wind_ne[1], 0.0)
    for _ in range(int(WIND_TAU_S / 0.02)):  # one time constant
        learn_wind(s, tas, 0.02, ground)
    assert s.wind_ne_mps == pytest.approx([w * (1 - math.exp(-1)) for w in wind_ne], abs=0.02)
    for _ in range(int(5 * WIND_TAU_S / 0.02)):
        learn_wind(s, tas, 0.02, ground)
    assert s.wind_ne_mps == pytest.approx(wind_ne, abs=0.05)


def test_the_truth_source_takes_the_state_from_truth_and_the_gps_health_from_the_fixes():
    params = all_params()
    est = TruthEstimator(params)
    est.on_gnss(GnssSample(0, LAT, LON, 100.0, (17.0, 0.0, 0.0), 3))  # flying: home at once
    home = est.state.home
    assert isinstance(home, LocalFrame)
    lat, lon, alt = home.to_lla_height(120.0, -40.0, -30.0)
    truth = TruthSample(10_000, lat, lon, alt, (15.0, 5.0, -1.0), 0.3, 0.05, 1.2, 16.5, (2.0, -1.0))
    # the vehicle's order: the samples, then the truth record
    est.on_imu(ImuSample(0, (0.0, 0.0, -GRAVITY_MPS2), (0.5, 0.5, 0.5)))
    est.on_imu(ImuSample(10_000, (0.0, 0.0, -GRAVITY_MPS2), (0.5, 0.5, 0.5)))  # not integrated
    est.on_truth(truth)
    s = est.finish(10_000)
    assert (s.north_m, s.east_m, s.down_m) == pytest.approx((120.0, -40.0, -30.0), abs=1e-6)
    assert (s.roll_rad, s.pitch_rad, s.yaw_rad, s.airspeed_mps) == pytest.approx((0.3, 0.05, 1.2, 16.5))
    assert s.vel_ned_mps == pytest.approx((15.0, 5.0, -1.0)) and s.wind_ne_mps == (2.0, -1.0)
    assert s.gps_ok
    silence_us = int(params["EKF_GPS_TMO_S"] * 1e6) + 1
    assert not est.finish(silence_us).gps_ok  # truth replaces the estimate, not the GPS health


@pytest.mark.parametrize("compass", [False, True], ids=["compass-free", "with compass"])
def test_gps_velocity_noise_tilts_the_attitude_by_a_fraction_of_a_degree_in_level_flight(compass):
    """Straight and level at 17 m/s with the GPS's 0.08 m/s velocity noise at 4 Hz. Compared fix
    to fix (0.25 s apart) the noise tilted this attitude 0.62 degrees RMS either way; over a
    baseline of up to a second 0.43 at full weight (compass-free), 0.20 at the half weight a
    compass allows."""
    rng = random.Random(7)
    params = all_params()
    f, s = AttitudeFilter(params), NavState()
    mag = (0.27, 0.0, 0.30) if compass else None  # the field of a north-flying level aircraft
    f.level(ImuSample(0, (0.0, 0.0, -GRAVITY_MPS2), (0.0, 0.0, 0.0), mag), s, (17.0, 0.0, 0.0))
    lag_us = round(params["GPS_LAG_S"] * 1e6)
    tilts = []
    for k in range(1, 6_000):  # 60 s at 100 Hz
        t_us = k * 10_000
        m = ImuSample(t_us, (0.0, 0.0, -GRAVITY_MPS2), (0.0, 0.0, 0.0), mag)
        f.update(m, 0.01, f.rates(m), s, (17.0, 0.0, 0.0))
        if k % 25 == 0 and t_us > lag_us:
            noise = tuple(rng.gauss(0.0, 0.08) for _ in range(3))
            f.on_fix(GnssSample(t_us, LAT, LON, 100.0, (17.0 + noise[0], noise[1], noise[2]), 3, 10))
        if k > 500:
            tilts.append(math.degrees(math.hypot(s.roll_rad, s.pitch_rad)))
    rms = math.sqrt(sum(x * x for x in tilts) / len(tilts))
    assert rms < (0.25 if compass else 0.5)
