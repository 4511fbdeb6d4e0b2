"""``minave campaign``'s draws (start, wind, elevation) and its paired table of two laws."""

import math
import tomllib

from sitl.runners.campaign import ELEVATION_MAX_M, paired, vary
from sitl.sim.jsbsim_model import JsbsimAircraft
from sitl.sim.scenario import load_scenario, parse_scenario


def test_a_varied_terrain_moves_the_field_not_the_path_nor_the_height_above_it():
    sc = load_scenario("lemniscate")
    drawn = [vary(sc, seed, {"elevation"}) for seed in range(40)]
    assert all(0.0 <= v.terrain_m <= ELEVATION_MAX_M for v in drawn)
    assert max(v.terrain_m for v in drawn) > 2000.0 and min(v.terrain_m for v in drawn) < 1000.0
    assert all(v.path == sc.path and v.alt_m == sc.alt_m and v.north_m == sc.north_m for v in drawn)
    assert all(
        parse_scenario(tomllib.loads(v.to_toml()), "varied").terrain_m == v.terrain_m for v in drawn[:3]
    )  # the run's file keeps it


def test_a_varied_turbulence_is_light_or_moderate_and_leaves_the_wind_drawn_alike():
    sc = load_scenario("quick_line")
    drawn = [vary(sc, seed, {"wind", "turbulence"}) for seed in range(20)]
    assert {v.turbulence for v in drawn} == {"light", "moderate"}
    assert [v.wind_speed_mps for v in drawn] == [vary(sc, seed, {"wind"}).wind_speed_mps for seed in range(20)]
    assert {vary(sc, seed, {"wind"}).turbulence for seed in range(20)} == {sc.turbulence}


def test_a_high_field_flies_in_thin_air_at_the_same_height_above_it():
    low, high = JsbsimAircraft(1 / 120), JsbsimAircraft(1 / 120)
    low.reset(-33.9, 151.2, 100.0, 0.0, 17.0)
    high.reset(-33.9, 151.2, 100.0, 0.0, 17.0, terrain_m=3000.0)
    assert math.isclose(high.truth().alt_msl_m, 3100.0, abs_tol=1.0)
    # ISA: 3100 m is ~0.72 of the sea-level density
    assert 0.68 < high.fdm["atmosphere/rho-slugs_ft3"] / low.fdm["atmosphere/rho-slugs_ft3"] < 0.76


def _row(seed, law, rms, worst=1.0):
    return {
        "seed": seed,
        "law": law,
        "xtrack_rms_m": rms,
        "xtrack_max_after_join_m": worst if rms is not None else None,
        "held": rms is not None,
        "wind_mps": 5.0,
        "terrain_m": 1000.0,
    }


def test_the_paired_table_compares_the_laws_seed_by_seed():
    rows = [
        _row(1, "lyapunov", 0.2),
        _row(1, "npfg", 0.3),
        _row(2, "lyapunov", 0.5),
        _row(2, "npfg", 0.4),
        _row(3, "lyapunov", None),  # never joined: it loses
        _row(3, "npfg", 2.0),
        _row(4, "npfg", 0.1),  # no partner: not a pair
    ]
    lines, wins, pairs = paired(rows, "lyapunov", "npfg")
    assert (wins, pairs) == (1, 3)
    assert [line.split()[-1] for line in lines[1:4]] == ["lyapunov", "npfg", "npfg"]
    assert "1 of 3 paired runs" in lines[-1]


def test_a_varied_start_on_an_open_path_lies_by_its_first_quarter_not_beside_its_end():
    # the box's last leg runs back toward its first waypoint: a start drawn beside it put the
    # particle near the path's end (21 of 64 seeds), and the flight measured 50 m of the box
    from autopilot.guidance.paths import path_from_spec
    from sitl.runners.campaign import START_SHARE

    sc = load_scenario("waypoints_box")
    path = path_from_spec(sc.path)
    span = path.t_end - path.t_start
    for seed in range(1, 65):
        v = vary(sc, seed, {"start", "wind"})
        assert (path.nearest(v.north_m, v.east_m) - path.t_start) / span <= START_SHARE
    circle = load_scenario("circle_loiter")  # a closed path's start is drawn as before
    assert len({vary(circle, seed, {"start"}).north_m for seed in range(8)}) == 8


def test_the_campaign_bench_counts_held_and_paired_wins_per_law():
    from sitl.benches.campaign import summarise

    rows = [_row(1, "lyapunov", 0.3), _row(1, "npfg", 0.4), _row(2, "lyapunov", 0.5, worst=6.0), _row(2, "npfg", 0.2)]
    rows += [_row(3, "lyapunov", None), _row(3, "npfg", 0.9)]
    for r in rows:
        r["join_time_s"] = None if r["xtrack_rms_m"] is None else 20.0
        r["bank_max_deg"] = 17.5
    figures = summarise(rows)
    assert figures["lyapunov"]["held"] == 1 and figures["npfg"]["held"] == 3  # 6 m is past the 5 m bound
    assert figures["lyapunov"]["paired_wins"] == 1 and figures["npfg"]["paired_wins"] == 2
    assert figures["lyapunov"]["bank_max_deg"] == 17.5 and figures["npfg"]["xtrack_rms_p95_m"] == 0.9
