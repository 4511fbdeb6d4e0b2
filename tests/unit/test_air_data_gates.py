"""The barometer and pitot gates where their samples enter the estimator: physical bounds,
BARO_FLTR_RNG's running mean, the height innovation gate, the failed baro's GPS altitude, and
refused pitot samples failing the airspeed."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from autopilot.estimation.air_data import BARO_FROZEN_S, BARO_GLITCH_HOLD_S, BARO_TIMEOUT_S
from autopilot.estimation.estimator import Estimator
from autopilot.estimation.gps_checks import SETTLE_S
from autopilot.vehicle import all_params
from hal.atmosphere import isa_pressure_pa, pressure_altitude_m
from hal.contracts import AirspeedSample, BaroSample, GnssSample, ImuSample

LAT, LON, HOME_ALT_M = 19.51, -99.13, 2240.0
G = 9.80665
ZEROS_READ_PA = 256808.0  # a BMP085 read of zeros through the datasheet's compensation


class Flight:
    """The estimator on the bench: level, at rest horizontally, at ``alt_m`` over home, with
    the IMU at 100 Hz, the baro and pitot at 50 Hz and GPS at 4 Hz; parked until the GPS
    checks have settled and home is set."""

    def __init__(self, **params: float) -> None:
        p = all_params()
        p.update(params)
        self.est = Estimator(p)
        self.t_us = 0
        self.alt_m = 0.0
        self.baro_pa: Callable[[float], float] | None = None  # what the baro reads at an altitude
        self.airspeed_mps: float | None = 17.0
        self.gps = True
        self.fly(SETTLE_S + 1.0)
        assert self.est.state.home is not None

    def fly(self, seconds: float, climb_mps: float = 0.0) -> list[float]:
        """The estimated altitude over home after each 10 ms."""
        est, out = self.est, []
        for _ in range(round(seconds * 100)):
            self.t_us += 10_000
            t, self.alt_m = self.t_us, self.alt_m + climb_mps * 0.01
            est.on_imu(ImuSample(t, (0.0, 0.0, -G), (0.0, 0.0, 0.0)))
            if self.gps and t % 250_000 == 0:
                est.on_gnss(GnssSample(t, LAT, LON, HOME_ALT_M + self.alt_m, (0.0, 0.0, -climb_mps), 3, 12))
            if t % 20_000 == 0:
                noise_m = 0.05 * math.sin(t)  # a live sensor never repeats itself exactly
                pa = self.baro_pa(self.alt_m) if self.baro_pa else isa_pressure_pa(HOME_ALT_M + self.alt_m + noise_m)
                est.on_baro(BaroSample(t, pa, 20.0, pressure_altitude_m(pa) if pa >= 0.0 else math.nan))
                if self.airspeed_mps is not None:
                    est.on_airspeed(AirspeedSample(t, self.airspeed_mps))
            out.append(est.finish(t).alt_rel_m)
        return out

    def one_baro_sample(self, pa: float) -> list[float]:
        self.baro_pa = lambda alt: pa
        out = self.fly(0.02)
        self.baro_pa = None
        return out + self.fly(1.0)


@pytest.mark.parametrize(
    "pa",
    [ZEROS_READ_PA, 0.0, -5.0, math.inf, isa_pressure_pa(HOME_ALT_M - 80.0)],
    ids=["zeros read", "0 Pa", "negative", "infinite", "80 m spike"],
)
def test_one_bad_baro_sample_is_refused_counted_and_the_altitude_kept(pa):
    f = Flight()
    before = f.est.rejected_samples
    alts = f.one_baro_sample(pa)
    assert max(abs(a) for a in alts) < 0.5  # today a zeros read moves it 1.7 km down
    assert f.est.rejected_samples == before + 1
    assert f.est.state.baro_ok
    assert math.isfinite(f.est.state.airspeed_mps) and f.est.state.airspeed_ok  # 0 Pa: no zero density


def test_a_real_climb_passes_the_height_gate_sample_by_sample():
    f = Flight()
    before = f.est.rejected_samples
    alts = f.fly(20.0, climb_mps=8.0)
    assert f.est.rejected_samples == before
    assert alts[-1] == pytest.approx(f.alt_m, abs=1.0) and f.alt_m == pytest.approx(160.0)


def test_the_glitch_flag_holds_through_an_episode_and_clears_after_it():
    f = Flight()
    for _ in range(5):  # five glitches a second apart, closer than BARO_GLITCH_HOLD_S: one episode
        f.one_baro_sample(0.0)
        assert f.est.state.baro_glitch
    f.fly(BARO_GLITCH_HOLD_S)
    assert not f.est.state.baro_glitch


@pytest.mark.parametrize("dead", ["0 Pa", "stuck"])
def test_a_dead_baro_fails_and_the_altitude_follows_gps_until_it_agrees_again(dead):
    f = Flight()
    stuck_pa = isa_pressure_pa(HOME_ALT_M)
    f.baro_pa = (lambda alt: 0.0) if dead == "0 Pa" else (lambda alt: stuck_pa)
    f.fly(BARO_TIMEOUT_S + 0.1 + (BARO_FROZEN_S if dead == "stuck" else 0.0), climb_mps=5.0)
    assert not f.est.state.baro_ok
    alts = f.fly(15.0, climb_mps=5.0)
    assert not f.est.state.baro_ok
    assert alts[-1] == pytest.approx(f.alt_m, abs=3.0)  # on GPS altitude
    f.baro_pa = None
    f.fly(0.2)
    assert f.est.state.baro_ok  # its own samples agree again
    assert f.fly(2.0)[-1] == pytest.approx(f.alt_m, abs=1.0)


def test_with_gps_and_baro_silent_the_height_gate_widens_until_the_baro_is_taken_back():
    f = Flight()
    f.gps, f.baro_pa = False, (lambda alt: 0.0)
    held = f.fly(6.0, climb_mps=8.0)  # both lost in a climb: the altitude is held, not run away
    assert not f.est.state.baro_ok and max(abs(a) for a in held) < 1.0
    f.baro_pa = None  # back 48 m higher, beyond EKF_HGT_GATE_M
    f.fly(3.0)
    assert f.est.state.baro_ok
    assert f.fly(2.0)[-1] == pytest.approx(f.alt_m, abs=1.0)


def test_baro_fltr_rng_refuses_a_pressure_off_the_running_mean_as_ardupilot_does():
    f = Flight(BARO_FLTR_RNG=1)  # 1 % of about 77 kPa: 770 Pa, some 80 m
    before = f.est.rejected_samples
    mean = f.est.air.mean_pressure_pa
    f.one_baro_sample(mean * 1.02)
    assert f.est.rejected_samples == before + 1
    f.one_baro_sample(mean * 1.005)  # within 1 %: passes the filter, the height gate refuses it
    assert f.est.rejected_samples == before + 2
    off = Flight()
    assert off.est.air.mean_pressure_pa is None  # ArduPilot's default: off


@pytest.mark.parametrize("bad", [math.nan, -3.0, 500.0], ids=["nan", "negative", "absurd"])
def test_refused_pitot_samples_are_counted_and_fail_the_airspeed_after_arspd_fail_s(bad):
    f = Flight()
    before = f.est.rejected_samples
    f.airspeed_mps = bad
    f.fly(1.0)
    assert f.est.rejected_samples == before + 50 and f.est.state.airspeed_ok
    f.fly(f.est.p["ARSPD_FAIL_S"])
    assert not f.est.state.airspeed_ok
    wind_n, wind_e = f.est.state.wind_ne_mps
    assert f.est.state.airspeed_mps == pytest.approx(math.hypot(wind_n, wind_e))  # synthetic: at rest, less wind
    f.airspeed_mps = 17.0
    f.fly(f.est.p["ARSPD_FAIL_S"] + 1.5)
    assert f.est.state.airspeed_ok
