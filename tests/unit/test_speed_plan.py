"""The speed plan into a curve: within the airframe's reach, flown by TECS without ballooning,
and closed on the flown airspeed (issue: the law's speed plan must be one the airframe can fly)."""

import math

import pytest

from autopilot.control import loops
from autopilot.guidance import lyapunov as lya
from autopilot.guidance.common import GuidanceState
from autopilot.guidance.paths import path_from_spec
from autopilot.params import ParamRegistry
from hal.atmosphere import eas_to_tas, isa_pressure_pa
from sitl.benches.guidance import bench_paths, bench_wind
from tests.unit.test_vehicle import flying

CONTROL = loops.ControlGains.from_params(ParamRegistry(loops.PARAMS))
GAINS = lya.DEFAULT_GAINS


def _level(memory: loops.ControlMemory, v_target: float, seconds: float, weight: float = 1.0) -> list[float]:
    """TECS's pitch demands, each step, for an aircraft held level at 17 m/s, 100 m."""
    dt, pitches = 0.01, []
    for _ in range(round(seconds / dt)):
        _, pitch = loops.tecs(CONTROL, memory, 100.0, v_target, 100.0, 0.0, 17.0, 0.0, 0.0, dt, 1.0, weight)
        pitches.append(pitch)
    return pitches


def test_a_step_down_in_the_speed_demand_asks_no_pitch_up_only_the_slowing_the_idle_drag_makes():
    # GIVEN level cruise at 17 m/s; WHEN the demand drops to 11 m/s (a curve ahead) THEN the
    # speed demand TECS flies falls at the rate the idle drag allows, and the pitch asked is
    # that deceleration's balance (a / g, with its damping: the aircraft has not slowed yet),
    # not the whole 6 m/s traded for height (the balloon: 14 m climbed from a high field; the
    # step asked 18.6 deg)
    memory = loops.ControlMemory()
    _level(memory, 17.0, 1.0)
    pitches = _level(memory, 11.0, 1.0)
    rate = loops.slowing_per_m(CONTROL) * 17.0 * 17.0
    assert max(pitches[:10]) <= 1.05 * (1.0 + CONTROL.pitch_damp) * rate / 9.80665
    assert 17.0 - memory.v_dem == pytest.approx(rate, rel=0.05)  # one second of slowing
    assert rate == pytest.approx(0.5 * 9.80665 * CONTROL.sink_min / 17.0)


def test_thin_air_slows_the_plan_as_its_drag_falls_with_the_density():
    high = eas_to_tas(isa_pressure_pa(2800.0), 15.0 - 0.0065 * 2800.0)
    assert 1.14 < high < 1.16  # ISA 2800 m: 0.76 of the sea-level density
    assert loops.slowing_per_m(CONTROL, high) == pytest.approx(loops.slowing_per_m(CONTROL) / high**2)


def test_speed_first_pitch_holds_the_speed_and_leaves_the_height_to_the_throttle():
    # with TECS_SPDWEIGHT 2 (a law slowing for a curve) a height error alone asks no pitch
    memory = loops.ControlMemory()
    dt = 0.01
    for _ in range(100):
        _, pitch = loops.tecs(CONTROL, memory, 100.0, 17.0, 105.0, 0.0, 17.0, 0.0, 0.0, dt, 1.0, 2.0)
    assert abs(pitch) < math.radians(0.2)
    balanced = loops.ControlMemory()
    for _ in range(100):
        _, pitch = loops.tecs(CONTROL, balanced, 100.0, 17.0, 105.0, 0.0, 17.0, 0.0, 0.0, dt)
    assert pitch < -math.radians(1.0)  # balanced, 5 m high pitches down


def _state_on(path, t: float, airspeed: float, slowing: float, least: float = 11.0) -> GuidanceState:
    p = path.at(t)
    return GuidanceState(
        p.north_m, p.east_m, p.tangent_rad, airspeed, p.tangent_rad, airspeed, 0.0, 0.0, 17.0, least, slowing
    )


def test_the_slowing_starts_where_the_curves_distance_and_the_deceleration_say():
    # GIVEN a figure eight whose tight ends want 12.9 m/s in calm air and a speed loop that
    # slows at dV/dt = -c V^2; THEN flying along it at 17 m/s the plan first asks less than
    # cruise early enough to reach the curve's airspeed SPEED_LEAD_S before its tightest
    # point at that deceleration, and not more than 2 s earlier than that
    path = path_from_spec({"type": "lemniscate", "size_m": 300.0})
    c = loops.slowing_per_m(CONTROL)
    span = path.t_end - path.t_start
    ts = [path.t_start + span * i / 2000 for i in range(2000)]
    tight = max(ts[:1000], key=lambda t: abs(path.at(t).curvature_1pm))
    curve = lya._curve_airspeed(
        _state_on(path, tight, 17.0, c), abs(path.at(tight).curvature_1pm), 0.0, GAINS.bank_max_rad
    )
    first = None
    for t in reversed([t for t in ts if t < tight]):
        p = path.at(t)
        cap = lya._curvature_airspeed(_state_on(path, t, 17.0, c), path, t, p.speed_m_per_t, GAINS)
        if cap >= 17.0:
            first = t
            break
    assert first is not None
    arc = sum(path.at(t).speed_m_per_t * span / 2000 for t in ts if first <= t < tight)
    ahead_s = arc / 17.0  # when the plan starts slowing, the tightest point is this far ahead
    needed_s = (1.0 / curve - 1.0 / 17.0) / c + lya.SPEED_LEAD_S
    assert needed_s - 1.0 <= ahead_s <= needed_s + 2.0


def test_a_plan_not_met_is_seen_by_the_shortfall_walk_at_the_flown_airspeed():
    # GIVEN the bench's circle in 18 m/s: at a 6 m/s floor the downwind curve is flyable, so
    # no shortfall; THEN an aircraft still at 17 m/s that the speed loop slows only slowly
    # (the plan not met) is seen to be carried out there, and the inward offset is asked
    path, _ = bench_paths()["circle"]
    wind_north, wind_east = bench_wind(path, 0.0, 18.0)
    p = path.at(1.0)
    ground = 17.0 + wind_north * math.cos(p.tangent_rad) + wind_east * math.sin(p.tangent_rad)

    def state(slowing: float) -> GuidanceState:
        return GuidanceState(
            p.north_m, p.east_m, p.tangent_rad, ground, p.tangent_rad, 17.0, wind_north, wind_east, 17.0, 6.0, slowing
        )

    assert lya._bank_shortfall_ahead(state(math.inf), path, 1.0, GAINS) is None
    late = lya._bank_shortfall_ahead(state(0.0005), path, 1.0, GAINS)
    assert late is not None and late[1] > 0.0  # inward of a right turn


def test_the_airspeed_limits_are_equivalent_airspeeds_flown_as_true_ones_in_thin_air():
    h = flying()  # over the fakes' home, 2240 m above sea level
    v = h.vehicle
    home = v._guidance_state().least_airspeed_mps
    assert home == pytest.approx(v.params["ARSPD_MIN"] * eas_to_tas(v.nav.pressure_pa, v.nav.temp_c))
    assert home > 1.1 * v.params["ARSPD_MIN"]
    v.nav.pressure_pa, v.nav.temp_c = isa_pressure_pa(3000.0), -4.5
    thin = v._guidance_state()
    assert thin.least_airspeed_mps == pytest.approx(v.params["ARSPD_MIN"] * 1.163, rel=0.01)
    assert thin.slowing_per_m < loops.slowing_per_m(v.gains)


@pytest.mark.parametrize("bad_temp_c", [200.0, -150.0, math.nan, math.inf])
def test_a_sensor_temperature_no_air_has_gives_the_isa_density_not_a_false_airspeed_ratio(bad_temp_c):
    """The IMU's temperature (self-heated, one bad count from 200 degC) sets the air's density:
    one outside -60..+60 degC reads as the ISA temperature at the pressure's altitude."""
    p = isa_pressure_pa(2800.0)
    isa = eas_to_tas(p, 15.0 - 0.0065 * 2800.0)
    assert eas_to_tas(p, bad_temp_c) == pytest.approx(isa, rel=1e-3)  # 1.52 from a raw 200 degC
    assert eas_to_tas(math.inf, 15.0) == 1.0 and eas_to_tas(math.nan, 15.0) == 1.0
