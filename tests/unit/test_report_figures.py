"""The report's figures frame what they show: drawn for three scenarios from synthetic flights
(the path, an offset start closing on it, a metre-level wiggle once joined), a map's limits
hold the flown track and the path beside it and no more, Fig. 7's footnote lies outside its
axes, and each error after the join fills its panel."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from autopilot.guidance.paths import path_from_spec  # noqa: E402
from sitl.runners.orchestrate import path_following  # noqa: E402
from sitl.runners.report import (  # noqa: E402
    MAP_MARGIN,
    MIN_ERROR_SPAN_M,
    MIN_MAP_SPAN_M,
    compare_figure,
    draw_report,
    errors_figure,
    path_figure,
    xtrack_figure,
)
from sitl.runners.tracking import JOIN_TOLERANCE_M, join_time  # noqa: E402
from sitl.sim.scenario import load_scenario  # noqa: E402
from tests.conftest import waypoint_from  # noqa: E402

SCENARIOS = ("paper_sinusoid", "quick_line", "circle_loiter")
RATE_HZ = 10.0
SECONDS = 120.0
WIGGLE_M = 0.8  # the error once joined
FRAMED = 1.0 + 2.0 * MAP_MARGIN + 0.01  # a frame is the data's extent, its margins and no more


def synthetic_flight(sc, start_offset_m: float = 120.0, settle_s: float = 12.0):
    """(truth, onboard, metrics) of a flight along the scenario's path at its airspeed, from
    ``start_offset_m`` right of it closing exponentially, with a WIGGLE_M oscillation."""
    path = path_from_spec(sc.path)
    param = path.nearest(sc.north_m, sc.east_m)
    rows, params = [], []
    for i in range(int(SECONDS * RATE_HZ)):
        t = i / RATE_HZ
        p = path.at(path.bound(param))
        offset = start_offset_m * math.exp(-t / settle_s) + WIGGLE_M * math.sin(0.3 * t)
        rows.append(
            (t, p.north_m - math.sin(p.tangent_rad) * offset, p.east_m + math.cos(p.tangent_rad) * offset, offset)
        )
        params.append(param)
        param += sc.airspeed_mps / RATE_HZ / p.speed_m_per_t
    t, north, east, offset = (np.array(column) for column in zip(*rows, strict=True))
    zeros = np.zeros_like(t)
    truth = {
        "t_s": t,
        "north_m": north,
        "east_m": east,
        "lat_deg": sc.lat_deg + north / 111_000.0,
        "lon_deg": sc.lon_deg + east / 105_000.0,
        "alt_m": zeros + sc.alt_m,
        "airspeed_mps": zeros + sc.airspeed_mps,
        "ground_speed_mps": zeros + sc.airspeed_mps,
        "course_rad": zeros,
        "roll_rad": zeros,
        "pitch_rad": zeros,
    }
    onboard = {
        "t_s": t,
        "es_m": -offset / 2,
        "ed_m": -offset,
        "course_err_rad": np.radians(offset / 10),
        "particle_rate_mps": zeros + sc.airspeed_mps,
        "course_rate_cmd_rps": zeros,
        "roll_u": zeros,
        "aileron": zeros,
        "curvature_1pm": zeros,
        "bank_cmd_rad": zeros,
    }
    path_end_s, following_t, following_x = path_following(
        path, {k: list(v) for k, v in truth.items()}, (list(t), params)
    )
    metrics = {"law": "lyapunov", "join_time_s": join_time(following_t, following_x), "path_end_s": path_end_s}
    return truth, onboard, metrics


def _assert_frames(lo_hi, values, least_span):
    lo, hi = lo_hi
    assert lo <= np.min(values) and np.max(values) <= hi
    assert hi - lo <= FRAMED * max(float(np.ptp(values)), least_span)


def _assert_map_frames(ax, tracks):
    """Every line on the map (path and tracks) inside the limits; the limits no wider than the
    tracks' extent with its margins (the path drawn is the stretch they followed)."""
    for line in ax.lines:
        east, north = (np.asarray(v, dtype=float) for v in line.get_data())
        assert ax.get_xlim()[0] <= east.min() and east.max() <= ax.get_xlim()[1]
        assert ax.get_ylim()[0] <= north.min() and north.max() <= ax.get_ylim()[1]
    _assert_frames(ax.get_xlim(), np.concatenate([tr["east_m"] for tr in tracks]), MIN_MAP_SPAN_M)
    _assert_frames(ax.get_ylim(), np.concatenate([tr["north_m"] for tr in tracks]), MIN_MAP_SPAN_M)


def _after_join(values, t, metrics):
    return values[t >= metrics["join_time_s"]]


@pytest.mark.parametrize("name", SCENARIOS)
def test_fig7_frames_the_path_flown_and_its_footnote_covers_nothing(name):
    sc = load_scenario(name)
    truth, _, metrics = synthetic_flight(sc)
    fig = path_figure(sc, truth, metrics)
    fig.canvas.draw()
    ax = fig.axes[0]
    _assert_map_frames(ax, [truth])
    (footnote,) = ax.texts
    assert not footnote.get_window_extent().overlaps(ax.get_window_extent())


@pytest.mark.parametrize("name", SCENARIOS)
def test_fig10_has_a_panel_per_error_after_the_join_framed_on_it(name):
    sc = load_scenario(name)
    _, onboard, metrics = synthetic_flight(sc)
    assert metrics["join_time_s"] is not None
    fig = errors_figure(onboard, metrics)
    after = fig.axes[1::2]  # the right column
    for ax, key in zip(after, ("es_m", "ed_m"), strict=False):
        values = np.concatenate([_after_join(onboard[key], onboard["t_s"], metrics), [0.0]])
        _assert_frames(ax.get_ylim(), values, MIN_ERROR_SPAN_M)
        assert ax.get_ylim()[1] - ax.get_ylim()[0] < 10 * WIGGLE_M  # not the approach's 120 m


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_cross_track_figure_shows_the_error_after_the_join_framed_on_it(name):
    sc = load_scenario(name)
    truth, _, metrics = synthetic_flight(sc)
    ax = xtrack_figure(sc, truth, metrics).axes[0]
    t, x = (np.asarray(v) for v in ax.lines[0].get_data())
    assert t[0] >= metrics["join_time_s"] and np.max(np.abs(x)) <= JOIN_TOLERANCE_M
    _assert_frames(ax.get_ylim(), np.concatenate([x, [0.0]]), MIN_ERROR_SPAN_M)


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_compare_map_frames_every_law_s_track(name):
    sc = load_scenario(name)
    flights = [synthetic_flight(sc, offset, settle) for offset, settle in ((120.0, 12.0), (60.0, 20.0))]
    rows = [
        {"law": law, "wind_mps": 0.0, "xtrack_rms_m": 0.5, "join_time_s": m["join_time_s"]}
        for law, (_, _, m) in zip(("lyapunov", "l1"), flights, strict=True)
    ]
    fig = compare_figure(sc, rows, [truth for truth, _, _ in flights])
    _assert_map_frames(fig.axes[0], [truth for truth, _, _ in flights])


def test_the_report_writes_the_cross_track_figure_beside_the_paper_s(tmp_path):
    sc = load_scenario("quick_line")
    truth, onboard, metrics = synthetic_flight(sc)
    (tmp_path / "truth.json").write_text(json.dumps({k: v.tolist() for k, v in truth.items()}))
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    keys = list(onboard)
    lines = [",".join(keys), *(",".join(repr(float(onboard[k][i])) for k in keys) for i in range(len(onboard["t_s"])))]
    (tmp_path / "onboard.csv").write_text("\n".join(lines) + "\n")
    names = {p.name for p in draw_report(sc, tmp_path)}
    assert {"fig07_path.png", "fig10_errors.png", "xtrack_after_join.png"} <= names


def test_a_flown_plan_s_report_maps_its_items_reached_and_not(tmp_path):
    from autopilot.estimation.geodesy import LocalFrame
    from autopilot.mission import write_wpl
    from sitl.runners.report import mission_figure

    sc = load_scenario("quick_line")
    truth, onboard, metrics = synthetic_flight(sc)
    home = LocalFrame(sc.lat_deg, sc.lon_deg, 0.0)

    def wp(seq, n, e):
        return waypoint_from(home, seq, n, e)

    items = [wp(0, 0.0, 0.0), wp(1, 300.0, 0.0), wp(2, 600.0, 0.0)]
    write_wpl(tmp_path / "mission.waypoints", items)
    rows = [
        {"seq": 1, "command": 16, "reached": True, "time_s": 20.0, "distance_m": 1.5},
        {"seq": 2, "command": 16, "reached": False},
    ]
    metrics["mission"] = {"items": rows, "items_reached": 1, "items_total": 2}
    fig = mission_figure(sc, truth, metrics["mission"], items)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == ["1 (1.5 m)", "2"] and "1/2 items reached" in fig.axes[0].get_title()
    (tmp_path / "truth.json").write_text(json.dumps({k: v.tolist() for k, v in truth.items()}))
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    keys = list(onboard)
    lines = [",".join(keys), *(",".join(repr(float(onboard[k][i])) for k in keys) for i in range(len(onboard["t_s"])))]
    (tmp_path / "onboard.csv").write_text("\n".join(lines) + "\n")
    assert "mission_map.png" in {p.name for p in draw_report(sc, tmp_path)}
