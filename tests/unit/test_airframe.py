"""The JSBSim MINAVE model: trims, flies level turns, has a plausible envelope."""

import pytest

from sitl.sim import airframe_checks as ac
from sitl.sim.jsbsim_model import JsbsimAircraft, TrimError


def test_trims_level_at_17_mps_100_m_with_throttle_well_below_full():
    trim = ac.trim_point(17.0, 100.0)
    assert 0.4 < trim["throttle"] < 0.85
    assert abs(trim["elevator"]) < 0.3 and abs(trim["aileron"]) < 0.05


def test_speed_envelope_is_plausible_for_a_1kg_foam_plane():
    slow, fast = ac.speed_envelope(5.0, 30.0, 1.0)
    assert 6.0 <= slow <= 10.0  # minave bench airframe's min_level_speed_mps (elevator-limited)
    assert 20.0 <= fast <= 27.0  # 23.5 m/s at full throttle


def test_17_degree_turn_holds_altitude_with_elevator():
    turn = ac.level_turn_hold(17.0, 30.0)
    assert abs(turn["alt_change_m"]) < 2.0 and abs(turn["bank_deg"] - 17.0) < 1.5
    assert turn["turn_rate_rads"] == pytest.approx(0.176, rel=0.05)


def test_roll_mode_time_constant_is_measured():
    tau = ac.roll_time_constant()
    assert 0.03 < tau < 0.3  # minave bench airframe's roll_time_constant_s, with the servo lag


def test_loads_from_the_repository_not_the_jsbsim_package():
    a = JsbsimAircraft()
    assert "sitl" in a.fdm.get_root_dir()


def test_impossible_trim_is_a_clear_error():
    with pytest.raises(TrimError, match="trim failed"):
        JsbsimAircraft().reset(19.5, -99.1, 100.0, 0.0, 40.0)


@pytest.mark.parametrize("physics_hz", [100, 150, 400])
def test_servo_lag_time_constant_does_not_depend_on_the_physics_step(physics_hz):
    a = JsbsimAircraft(1.0 / physics_hz)
    a.reset(19.5, -99.1, 100.0, 0.0, 17.0, trim=False)
    start = a.fdm["fcs/aileron-servo"]
    a.set_controls(start + 0.1, 0.0, 0.0, 0.6)
    a.step(round(physics_hz / 15.0))  # one time constant of the c1 = 15 /s lag
    assert (a.fdm["fcs/aileron-servo"] - start) / 0.1 == pytest.approx(0.632, abs=0.03)


def test_roll_rate_response_at_100_hz_matches_400_hz():
    def response(physics_hz):
        a = JsbsimAircraft(1.0 / physics_hz)
        a.reset(19.5, -99.1, 100.0, 0.0, 17.0, trim=False)
        a.set_controls(0.0, 0.12, 0.0, 0.68)
        a.step(physics_hz // 2)
        p0 = a.truth().rates_rads[0]
        a.set_controls(0.1, 0.12, 0.0, 0.68)
        out = []
        for _ in range(5):
            a.step(physics_hz // 10)
            out.append(a.truth().rates_rads[0] - p0)
        return out

    assert response(100) == pytest.approx(response(400), abs=0.01)


def test_a_named_coefficient_and_a_mass_property_are_overridden_for_one_run():
    from sitl.sim.jsbsim_model import AircraftSpec, JsbsimAircraft

    a = JsbsimAircraft(spec=AircraftSpec(coefficients=(("Cmq", -30.0),), mass=(("emptywt", 1.2),)))
    assert a.fdm["aero/coefficient/Cmq"] == -30.0
    assert a.fdm["inertia/weight-lbs"] * 0.45359237 == pytest.approx(1.2, abs=0.01)
    assert JsbsimAircraft().fdm["aero/coefficient/Cmq"] == -38.21  # the packaged model is untouched


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"coefficients": (("Cmqq", 1.0),)}, "'Cmqq' is not a coefficient of minave; known: CD0"),
        ({"mass": (("wingspan", 1.0),)}, "'wingspan' unknown; expected one of emptywt"),
        ({"root": "/nonexistent"}, "no aircraft/minave/minave.xml under /nonexistent"),
    ],
    ids=["unknown-coefficient", "unknown-mass-property", "missing-root"],
)
def test_an_override_the_model_does_not_have_is_an_error_naming_it(spec, message):
    from sitl.sim.jsbsim_model import AircraftError, AircraftSpec, JsbsimAircraft

    with pytest.raises(AircraftError, match=message):
        JsbsimAircraft(spec=AircraftSpec(**spec))


def test_an_override_that_no_longer_trims_says_which():
    from sitl.sim.jsbsim_model import AircraftSpec, JsbsimAircraft, TrimError

    a = JsbsimAircraft(spec=AircraftSpec(mass=(("emptywt", 6.0),)))
    with pytest.raises(TrimError, match="emptywt = 6"):
        a.reset(19.5, -99.1, 100.0, 0.0, 17.0)


def test_tecs_assumes_no_more_idle_drag_than_the_airframe_has_low_and_high():
    # TECS_SINK_MIN is the idle drag at TRIM_ARSPD at sea level; TECS slows its demand at
    # half of it, scaled with the density: the airframe must make that, at 100 m and 3000 m
    from autopilot.control import loops
    from autopilot.params import ParamRegistry
    from hal.atmosphere import isa_pressure_pa

    gains = loops.ControlGains.from_params(ParamRegistry(loops.PARAMS))
    sink_low = ac.idle_sink_rate(17.0, 100.0)
    assert 0.8 * sink_low < gains.sink_min <= sink_low  # the default is the airframe's figure
    # the deceleration TECS asks at 17 m/s, 3000 m (ISA -4.5 C) against the airframe's there
    ratio = ((101325.0 / isa_pressure_pa(3000.0)) * (268.65 / 288.15)) ** 0.5
    asked = loops.slowing_per_m(gains, ratio) * 17.0 * 17.0
    made = 9.80665 * ac.idle_sink_rate(17.0, 3000.0) / 17.0
    assert asked <= 0.6 * made
