"""The JSBSim MINAVE model: trims, flies level turns, has a plausible envelope."""

import pytest

from sitl import airframe_checks as ac
from sitl.jsbsim_model import JsbsimAircraft, TrimError


def test_trims_level_at_17_mps_100_m_with_throttle_well_below_full():
    trim = ac.trim_point(17.0, 100.0)
    assert 0.4 < trim["throttle"] < 0.85
    assert abs(trim["elevator"]) < 0.3 and abs(trim["aileron"]) < 0.05


def test_speed_envelope_is_plausible_for_a_1kg_foam_plane():
    slow, fast = ac.speed_envelope(5.0, 30.0, 1.0)
    assert 6.0 <= slow <= 10.0      # written down in the README: 7.5 m/s (elevator-limited)
    assert 20.0 <= fast <= 27.0     # 23.5 m/s at full throttle


def test_17_degree_turn_holds_altitude_with_elevator():
    turn = ac.level_turn_hold(17.0, 30.0)
    assert abs(turn["alt_change_m"]) < 2.0 and abs(turn["bank_deg"] - 17.0) < 1.5
    assert turn["turn_rate_rads"] == pytest.approx(0.176, rel=0.05)


def test_roll_mode_time_constant_is_measured():
    tau = ac.roll_time_constant()
    assert 0.03 < tau < 0.3          # README: 0.11 s with the servo lag


def test_loads_from_the_repository_not_the_jsbsim_package():
    a = JsbsimAircraft()
    assert "sitl" in a.fdm.get_root_dir()


def test_impossible_trim_is_a_clear_error():
    with pytest.raises(TrimError, match="trim failed"):
        JsbsimAircraft().reset(19.5, -99.1, 100.0, 0.0, 40.0)
