"""The estimator's output: GPS corrections reach guidance smoothly, resets at once."""

import pytest

from autopilot.estimation.estimator import Estimator
from autopilot.estimation.gps_checks import SETTLE_S
from autopilot.vehicle import all_params
from hal.contracts import GnssSample, ImuSample

LAT, LON = 19.51, -99.13
M_PER_DEG = 111_320.0


def _estimator(tau_s: float) -> tuple[Estimator, int]:
    params = all_params()
    params.update({"EKF_TAU_OUT_S": tau_s})
    est = Estimator(params)
    t = 0
    for _ in range(int(SETTLE_S * 100) + 20):  # parked, level, at home (once the fix has settled)
        est.on_imu(ImuSample(t, (0.0, 0.0, -9.80665), (0.0, 0.0, 0.0)))
        if t % 250_000 == 0:
            est.on_gnss(GnssSample(t, LAT, LON, 100.0, (0.0, 0.0, 0.0), 3))
        est.finish(t)
        t += 10_000
    return est, t


def _fly_with_gps_offset(est: Estimator, t: int, north_offset_m: float, seconds: float) -> list[float]:
    """The output north position each 10 ms while every fix says we are ``north_offset_m`` north."""
    out = []
    for _ in range(int(seconds * 100)):
        est.on_imu(ImuSample(t, (0.0, 0.0, -9.80665), (0.0, 0.0, 0.0)))
        if t % 250_000 == 0:
            est.on_gnss(GnssSample(t, LAT + north_offset_m / M_PER_DEG, LON, 100.0, (0.0, 0.0, 0.0), 3))
        out.append(est.finish(t).north_m)
        t += 10_000
    return out


def test_a_gps_correction_reaches_the_output_over_the_time_constant_not_in_a_step():
    est, t = _estimator(0.25)
    north = _fly_with_gps_offset(est, t, 2.0, 6.0)
    steps = [abs(b - a) for a, b in zip(north, north[1:], strict=False)]
    assert max(steps) < 0.06  # 2 m offset, no 10 ms step above 6 cm
    assert north[-1] == pytest.approx(2.0, abs=0.1)


def test_without_smoothing_each_fix_steps_the_output():
    est, t = _estimator(0.0)
    north = _fly_with_gps_offset(est, t, 2.0, 6.0)
    steps = [abs(b - a) for a, b in zip(north, north[1:], strict=False)]
    assert max(steps) > 0.3  # the first fix moves it by EKF_POS_K x 2 m at once
    assert north[-1] == pytest.approx(2.0, abs=0.1)


def test_a_glitch_reset_reaches_the_output_at_once():
    est, t = _estimator(0.25)
    est.p.update({"EKF_GLITCH_S": 1.0})
    north = _fly_with_gps_offset(est, t, 300.0, 3.0)  # beyond the glitch gate: rejected, then believed
    fix_north = est.state.home.to_ned(LAT + 300.0 / M_PER_DEG, LON, 100.0)[0]
    assert north[-1] == pytest.approx(fix_north, abs=0.01)
    assert max(abs(b - a) for a, b in zip(north, north[1:], strict=False)) == pytest.approx(fix_north, abs=0.01)
