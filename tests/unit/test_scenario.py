"""Scenario files."""

import tomllib

import pytest

from sitl.sim.faults import Fault, FaultKind
from sitl.sim.scenario import SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario

BASE = {"start": {"lat_deg": 10.0, "lon_deg": 20.0}, "path": {"type": "line", "bearing_deg": 0.0}}


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
def test_every_shipped_scenario_loads(name):
    sc = load_scenario(name)
    assert sc.duration_s > 0 and sc.path["type"]


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"colour": {}}, "unknown section"),
        ({"start": {"lat_deg": 10.0, "lon_deg": 20.0, "speed": 3}}, "unknown key"),
        ({"start": {"lat_deg": 95.0, "lon_deg": 20.0}}, "outside"),
        ({"start": {"lat_deg": "north", "lon_deg": 20.0}}, "must be a number"),
        ({"wind": {"turbulence": "hurricane"}}, "turbulence"),
        ({"run": {"law": "pid"}}, "law"),
        ({"path": {"type": "circle"}}, "needs radius_m"),
        ({"faults": [{"kind": "gps_loss", "start_s": 10}]}, "duration_s is required"),
        ({"faults": [{"kind": "meteor", "start_s": 1, "duration_s": 1}]}, "kind 'meteor' unknown"),
        ({"faults": [{"kind": "imu_loss", "start_s": 1, "duration_s": 1, "percent": 150}]}, "outside"),
    ],
)
def test_bad_scenario_is_a_clear_error(patch, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario({**BASE, **patch}, "t.toml")


def test_missing_scenario_lists_the_available_ones():
    with pytest.raises(ScenarioError, match="paper_sinusoid"):
        load_scenario("no_such_scenario")


def test_wind_from_west_blows_east():
    sc = parse_scenario({**BASE, "wind": {"speed_mps": 5.0, "from_deg": 270.0}})
    n, e = sc.wind_ned_mps
    assert e == pytest.approx(5.0) and abs(n) < 1e-9


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
def test_every_shipped_scenario_writes_itself_back_without_losing_a_field(name):
    import dataclasses
    import tomllib

    sc = load_scenario(name)
    with_faults = dataclasses.replace(
        sc,
        gust_mps=1.5,
        rc_receiver=True,
        faults=(Fault(FaultKind.BUS_DELAY, 5.0, 2.0, {"frames": 4, "reorder": False}),),
    )
    for original in (sc, with_faults):
        again = parse_scenario(tomllib.loads(original.to_toml()), "<again>", original.name)
        assert dataclasses.replace(again, source=original.source) == original


def test_the_aircraft_section_writes_itself_back():
    sc = parse_scenario(
        {
            "start": {"lat_deg": 19.5, "lon_deg": -99.1},
            "path": {"type": "line", "bearing_deg": 0.0, "length_m": 1000.0},
            "aircraft": {"model": "minave", "coefficients": {"Cmq": -30.0}, "mass": {"emptywt": 1.1}},
        }
    )
    back = parse_scenario(tomllib.loads(sc.to_toml()))
    assert back.aircraft == sc.aircraft and back.aircraft_spec().coefficients == (("Cmq", -30.0),)


@pytest.mark.parametrize(
    ("table", "message"),
    [({"wing": 1}, "unknown key \\[aircraft\\] wing"), ({"coefficients": {"Cmq": "x"}}, "finite numbers")],
)
def test_a_bad_aircraft_section_is_a_scenario_error(table, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(
            {
                "start": {"lat_deg": 19.5, "lon_deg": -99.1},
                "path": {"type": "line", "bearing_deg": 0.0, "length_m": 1000.0},
                "aircraft": table,
            }
        )
