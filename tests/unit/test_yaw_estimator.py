"""The compass-free yaw filter on synthetic flights: a coordinated S-turn flown in a steady
wind, its specific force levelled exactly or with a tilt error, GPS velocity at 4 Hz."""

from __future__ import annotations

import math

import pytest

from autopilot.estimation.yaw_estimator import GSF_MODELS, YawBank, YawEstimator

G = 9.80665
DT = 0.01


def flight(seconds: float, start_yaw: float, wind=(0.0, 5.0), tilt_err=(0.0, 0.0), speed=17.0):
    """(t, levelled specific force forward/right, yaw rate, gps velocity or None, true yaw)."""
    yaw = start_yaw
    for k in range(int(seconds / DT)):
        t = k * DT
        bank = math.radians(17.0) * math.sin(2 * math.pi * t / 40.0)
        rate = G * math.tan(bank) / speed
        yaw += rate * DT
        # coordinated turn: the levelled specific force is the centripetal acceleration, to the right
        f_level = (0.0, speed * rate)
        # a tilt error of the attitude filter adds g x error to the levelled force (NED-fixed)
        en, ee = tilt_err
        c, s = math.cos(yaw), math.sin(yaw)
        bn, be = -G * ee, G * en
        f_level = (f_level[0] + c * bn + s * be, f_level[1] - s * bn + c * be)
        vn, ve = speed * math.cos(yaw) + wind[0], speed * math.sin(yaw) + wind[1]
        gps = (vn, ve) if k % 25 == 0 else None
        yield t, f_level, rate, gps, yaw


def fly(est: YawEstimator, **kw) -> list[float]:
    errors = []
    for t, f_level, rate, gps, yaw in flight(**kw):
        est.predict(f_level, rate, DT, 2.0, 0.1)
        if gps is not None:
            est.fuse(*gps, 0.0, 0.5, 10, 2)
        if est.yaw is not None and t > kw["seconds"] - 40.0:
            errors.append(math.degrees(math.remainder(est.yaw - yaw, math.tau)))
    return errors


@pytest.mark.parametrize("start_deg", [0.0, 100.0, -170.0, 60.0], ids=lambda d: f"heading-{d:g}")
def test_the_bank_finds_the_heading_from_any_start_and_the_filter_holds_it(start_deg):
    est = YawEstimator()
    errors = fly(est, seconds=120.0, start_yaw=math.radians(start_deg))
    assert est.ekf is not None and errors
    assert max(abs(e) for e in errors) < 1.0


def test_a_steady_tilt_error_does_not_become_a_heading_error():
    est = YawEstimator()
    errors = fly(est, seconds=200.0, start_yaw=0.3, tilt_err=(math.radians(2.0), math.radians(-1.5)))
    assert max(abs(e) for e in errors) < 2.0
    bn, be = est.ekf.x[3], est.ekf.x[4]  # the correction that cancels the tilt's effect
    assert (bn, be) == pytest.approx((-G * math.radians(1.5), -G * math.radians(2.0)), abs=0.1)


def test_without_turns_the_bank_does_not_claim_a_heading():
    bank = YawBank(17.0, 0.0)
    for _ in range(40):  # straight and level: 10 s of fixes, no acceleration
        for _ in range(25):
            bank.predict(0.0, 0.0, 0.0, (2.0 * DT) ** 2, (0.1 * DT) ** 2)
        bank.update(17.0, 0.0, 0.25)
    _, spread = bank.estimate()
    assert len(bank.models) == GSF_MODELS and spread > math.radians(15.0)


def test_a_heading_knocked_half_a_turn_off_comes_back():
    """A filter whose heading is wrong by 180 deg: its innovations fail the gate and it is
    reset from the bank, or the fixes pull it back; either way it recovers, and it never
    resets more than YAW_RESET_MAX times."""
    est = YawEstimator()
    truth = list(flight(seconds=120.0, start_yaw=0.0))
    for k, (_, f_level, rate, gps, _) in enumerate(truth):
        if k == 6000:
            est.ekf.x[2] = math.remainder(est.ekf.x[2] + math.pi, math.tau)
        est.predict(f_level, rate, DT, 2.0, 0.1)
        if gps is not None:
            est.fuse(*gps, 0.0, 0.5, 10, 2)
    assert abs(math.degrees(math.remainder(est.yaw - truth[-1][4], math.tau))) < 2.0
    assert est.resets <= 2
