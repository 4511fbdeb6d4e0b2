"""Ground calibration of the IMU: what the gyro and level calibrations store, how every sample
is then corrected, and each refusal (the stored values kept)."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given
from hypothesis import strategies as st

from autopilot.estimation.calibration import (
    GYRO_OFFSET_NAMES,
    TRIM_MAX_RAD,
    TRIM_NAMES,
    WINDOW_SAMPLES,
    ImuCalibration,
    level_angles,
)
from autopilot.estimation.estimator import Estimator
from autopilot.vehicle import all_params
from hal.atmosphere import GRAVITY_MPS2
from hal.contracts import ImuSample

G = GRAVITY_MPS2


def at_rest(roll: float, pitch: float, accel_bias=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """The specific force a still sensor tilted by roll and pitch reads, plus its bias."""
    f = (G * math.sin(pitch), -G * math.sin(roll) * math.cos(pitch), -G * math.cos(roll) * math.cos(pitch))
    return f[0] + accel_bias[0], f[1] + accel_bias[1], f[2] + accel_bias[2]


def feed(cal: ImuCalibration, accel, gyro, n: int = WINDOW_SAMPLES, noise: float = 0.0, seed: int = 1, t0: int = 0):
    rng = random.Random(seed)
    for k in range(n):
        a = tuple(x + rng.gauss(0.0, noise * 0.03) for x in accel)
        g = tuple(x + rng.gauss(0.0, noise * math.radians(0.05)) for x in gyro)
        cal.correct(ImuSample(t0 + k * 10_000, a, g))


def stored(params, names) -> tuple[float, ...]:
    return tuple(params[n] for n in names)


@pytest.mark.parametrize(
    "accel_bias, mount_roll_deg, mount_pitch_deg",
    [
        ((0.0, 0.17, 0.0), 0.0, 0.0),  # a 0.17 m/s^2 lateral bias: 1 degree of false bank
        ((-0.1, 0.05, 0.02), 0.0, 0.0),
        ((0.0, 0.0, 0.0), 0.0, 3.0),  # a board mounted 3 degrees nose up
        ((0.05, -0.08, 0.0), -2.0, 1.5),
    ],
    ids=["lateral bias", "bias on every axis", "board nose up", "bias and a tilted mount"],
)
def test_the_level_calibration_makes_a_level_aircraft_read_level(accel_bias, mount_roll_deg, mount_pitch_deg):
    params = all_params()
    cal = ImuCalibration(params)
    reading = at_rest(math.radians(mount_roll_deg), math.radians(mount_pitch_deg), accel_bias)
    feed(cal, reading, (0.0, 0.0, 0.0), noise=1.0)
    ok, text = cal.calibrate_level()
    assert ok, text
    # within the accelerometer noise's share of one second of samples
    assert stored(params, TRIM_NAMES) == pytest.approx(level_angles(reading), abs=math.radians(0.05))
    corrected = cal.correct(ImuSample(2_000_000, reading, (0.0, 0.0, 0.0)))
    roll, pitch = level_angles(corrected.accel_mps2)
    assert abs(math.degrees(roll)) < 0.05 and abs(math.degrees(pitch)) < 0.05


@pytest.mark.parametrize("offsets_dps", [(0.3, -0.2, 0.1), (-0.5, 0.0, 0.45), (0.0, 0.0, 0.0)])
def test_the_gyro_calibration_stores_the_rates_read_at_rest_and_takes_them_off(offsets_dps):
    params = all_params()
    cal = ImuCalibration(params)
    offsets = tuple(math.radians(x) for x in offsets_dps)
    feed(cal, at_rest(0.0, 0.0), offsets, noise=1.0)
    ok, text = cal.calibrate_gyro()
    assert ok, text
    assert stored(params, GYRO_OFFSET_NAMES) == pytest.approx(offsets, abs=math.radians(0.02))
    corrected = cal.correct(ImuSample(2_000_000, at_rest(0.0, 0.0), offsets))
    assert max(abs(x) for x in corrected.gyro_rads) < math.radians(0.02)


def _rolling(cal: ImuCalibration) -> None:  # someone rocking the wings, 10 deg/s peak
    for k in range(WINDOW_SAMPLES):
        p = math.radians(10.0) * math.sin(2 * math.pi * k / 50)
        cal.correct(ImuSample(k * 10_000, at_rest(0.0, 0.0), (p, 0.0, 0.0)))


def _launching(cal: ImuCalibration) -> None:  # 4 m/s^2 forward: a hand launch's push
    feed(cal, (4.0, 0.0, -G), (0.0, 0.0, 0.0))


def _tilted(cal: ImuCalibration) -> None:  # parked on a 15-degree slope
    feed(cal, at_rest(math.radians(15.0), 0.0), (0.0, 0.0, 0.0))


def _just_booted(cal: ImuCalibration) -> None:  # 0.2 s of samples
    feed(cal, at_rest(0.0, 0.0), (0.0, 0.0, 0.0), n=20)


def _shaken(cal: ImuCalibration) -> None:  # a running motor's vibration, 1 m/s^2
    for k in range(WINDOW_SAMPLES):
        cal.correct(ImuSample(k * 10_000, at_rest(0.0, 0.0, (0.0, 0.0, (-1) ** k * 1.0)), (0.0, 0.0, 0.0)))


@pytest.mark.parametrize(
    "situation, level_reason, gyro_reason",
    [
        (_rolling, "moving", "moving"),
        (_launching, "not at rest", "not at rest"),
        (_tilted, "not level", None),
        (_just_booted, "need 0.5 s", "need 0.5 s"),
        (_shaken, "moving", "moving"),
    ],
    ids=["wings rocked", "hand launch", "on a slope", "just booted", "motor running"],
)
def test_a_calibration_that_cannot_be_trusted_is_refused_with_its_reason_and_keeps_the_old_values(
    situation, level_reason, gyro_reason
):
    params = all_params()
    params.update({"AHRS_TRIM_X": 0.01, "AHRS_TRIM_Y": -0.02, "INS_GYROFFS_X": 0.003})
    before = params.values()
    cal = ImuCalibration(params)
    situation(cal)
    ok, text = cal.calibrate_level()
    assert not ok and level_reason in text and text.startswith("Level cal")
    assert len(text) <= 50  # a STATUSTEXT's field
    ok, text = cal.calibrate_gyro()
    if gyro_reason is None:
        assert ok  # a slope does not stop the gyros being measured
        params.update({n: before[n] for n in GYRO_OFFSET_NAMES})
    else:
        assert not ok and gyro_reason in text and len(text) <= 50
    assert params.values() == before


@given(
    roll=st.floats(-0.9 * TRIM_MAX_RAD, 0.9 * TRIM_MAX_RAD),
    pitch=st.floats(-0.9 * TRIM_MAX_RAD, 0.9 * TRIM_MAX_RAD),
    bank=st.floats(-0.6, 0.6),
)
def test_after_a_level_calibration_any_attitude_reads_as_the_airframes_own(roll, pitch, bank):
    """Calibrated with the sensor tilted (roll, pitch) on a level airframe, a reading taken with
    the airframe banked is corrected to that bank, whatever the mount."""
    params = all_params()
    cal = ImuCalibration(params)
    feed(cal, at_rest(roll, pitch), (0.0, 0.0, 0.0))
    assert cal.calibrate_level()[0]
    # the airframe banked: gravity's reaction in airframe axes, turned into the sensor's
    airframe = at_rest(bank, 0.0)
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    x, y, z = airframe
    sensor = (cp * x - sp * z, sr * sp * x + cr * y + sr * cp * z, cr * sp * x - sr * y + cr * cp * z)
    corrected = cal.correct(ImuSample(2_000_000, sensor, (0.0, 0.0, 0.0)))
    assert corrected.accel_mps2 == pytest.approx(airframe, abs=1e-9)


def test_after_a_calibration_the_estimator_levels_again_from_the_corrected_sensor():
    params = all_params()
    est = Estimator(params)
    bias = (0.0, 0.17, 0.0)  # reads 1 degree of left bank at rest
    for k in range(WINDOW_SAMPLES + 1):
        est.on_imu(ImuSample(k * 10_000, at_rest(0.0, 0.0, bias), (0.0, 0.0, 0.0)))
    assert math.degrees(est.state.roll_rad) == pytest.approx(-1.0, abs=0.05)
    assert all(ok for ok, _ in est.calibrate(gyro=True, level=True))
    est.on_imu(ImuSample((WINDOW_SAMPLES + 1) * 10_000, at_rest(0.0, 0.0, bias), (0.0, 0.0, 0.0)))
    assert abs(math.degrees(est.state.roll_rad)) < 0.01
