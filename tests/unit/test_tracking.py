"""What joined, held and overshoot mean (sitl/runners/tracking.py), and that figures stop at a path's end."""

import math

import numpy as np
import pytest

from autopilot.guidance.common import path_errors
from autopilot.guidance.paths import Circle, Lemniscate, Line, Sinusoid, path_from_spec
from sitl.benches.guidance import flight_metrics
from sitl.runners.orchestrate import path_following
from sitl.runners.tracking import (
    branch_errors,
    cross_track,
    held_bound_m,
    join_time,
    least_overshoot_m,
    overshoot_m,
    track_figures,
)
from sitl.sim.kinematic import KinematicConfig, fly
from sitl.sim.path_distance import particle_end_s


@pytest.mark.parametrize(
    "series, expected",
    [
        ([100.0, 50.0, 10.0, 3.0, 1.0, 0.0], 0.0),  # a join from the right that never crosses
        ([100.0, 20.0, -4.0, -17.5, -6.0, 0.5, 0.0], 17.5),  # the first lobe past the path
        ([-80.0, -5.0, 3.0, 1.0, -1.0, 2.5, 0.0], 3.0),  # from the left; later wiggles are not it
        ([0.0, 1.0, 30.0, 50.0, 10.0, -8.0, 0.0], 8.0),  # a start on the path: its side is where it goes
        ([100.0, 20.0, -4.0, 6.0, -30.0], 4.0),  # back on the start side: the first lobe ended
        ([0.0, 3.4, 1.0, -50.0, -108.0, -60.0, -10.0, -1.0, 0.0], 0.0),  # drifts 3.4 m, turns away, joins
        ([0.0, -3.0, 40.0, 217.0, 120.0, -80.0, -20.0, 0.0], 80.0),  # turns in deep, crosses on the way out
    ],
    ids=["no-crossing", "overshoot", "from-left", "on-path-start", "second-lobe-excluded", "turn-away", "turn-in"],
)
def test_overshoot_is_the_excursion_past_the_path_on_the_crossing_that_ends_the_approach(series, expected):
    assert overshoot_m(series) == pytest.approx(expected)


@pytest.mark.parametrize("wind, bound", [(0.0, 5.0), (5.0, 5.0), (7.5, 7.5), (10.0, 10.0), (18.0, 10.0)])
def test_held_bound_grows_with_the_wind(wind, bound):
    assert held_bound_m(wind) == pytest.approx(bound)


def test_held_means_never_beyond_the_bound_after_joining():
    t = [0.1 * i for i in range(400)]
    x = [0.5] * 200 + [6.0] + [0.5] * 199  # joined at 0, one excursion to 6 m at 20 s
    calm, windy = track_figures(t, x, 0.0), track_figures(t, x, 10.0)
    assert calm["join_time_s"] == 0.0 and not calm["held"] and calm["xtrack_max_after_join_m"] == 6.0
    assert windy["held"]
    assert join_time(t, [3.0] * 400) is None


def test_the_kinematic_ground_reports_when_an_open_path_ends():
    line = Line(0.0, 0.0, 0.0, 1500.0)
    res = fly("lyapunov", line, (0.0, 0.0, 0.0), 120, KinematicConfig(dt_s=0.02), record_every=5)
    assert res.path_end_s is not None and 1500.0 / 17.0 - 1.0 < res.path_end_s < 1500.0 / 17.0 + 1.0


def test_figures_stop_at_the_end_of_an_open_path():
    # tracked within 0.1 m for 100 s, then the loiter that follows the end (100 m off): the
    # loiter is not path following and is left out
    t = [0.1 * i for i in range(2000)]
    x = [0.1] * 1000 + [100.0] * 1000
    zeros = [0.0] * len(t)
    cut = flight_metrics(t, x, zeros, zeros, 0.1, 0.0, path_end_s=100.0)
    whole = flight_metrics(t, x, zeros, zeros, 0.1, 0.0, path_end_s=None)
    assert cut["xtrack_rms_m"] == pytest.approx(0.1) and cut["held"] and cut["path_end_s"] == 100.0
    assert whole["xtrack_rms_m"] > 50.0 and not whole["held"]


def _weaving_track(path):
    """A track weaving 0..40 m either side of the path, then 400 m off and back."""
    ts = [path.t_start + (path.t_end - path.t_start) * 0.9 * k / 2000 for k in range(2001)]
    north, east = [], []
    for k, t in enumerate(ts):
        p = path.at(t)
        off = 40.0 * math.sin(k / 50.0) + (400.0 if 900 <= k < 1000 else 0.0)
        north.append(p.north_m - off * math.sin(p.tangent_rad))
        east.append(p.east_m + off * math.cos(p.tangent_rad))
    return north, east


TRACKED_PATHS = [Line(0.0, 0.0, 30.0, 3000.0), Circle(0.0, 0.0, 250.0, True), Sinusoid(100.0, 1200.0, 3000.0, 0.0)]


@pytest.mark.parametrize("path", [*TRACKED_PATHS, Lemniscate(500.0)], ids=["line", "circle", "sinusoid", "lemniscate"])
def test_the_cross_track_is_the_distance_to_the_nearest_point_of_the_whole_path(path):
    north, east = _weaving_track(path)
    xtrack, _ = cross_track(path, north, east)
    dense = np.array([path.position(path.t_start + (path.t_end - path.t_start) * i / 40_000) for i in range(40_001)])
    for n, e, x in list(zip(north, east, xtrack, strict=True))[::25]:
        assert abs(x) == pytest.approx(np.hypot(dense[:, 0] - n, dense[:, 1] - e).min(), abs=0.05)


@pytest.mark.parametrize("path", TRACKED_PATHS, ids=["line", "circle", "sinusoid"])
def test_branch_errors_follow_the_path_search_from_the_joined_point(path):
    """On a path with one branch the followed cross-track (cheap projections from the last
    sample) is the path's own nearest-point search, sign and all, and the nearest point's."""
    north, east = _weaving_track(path)
    followed = branch_errors(path, north, east, joined_index=0)
    searched, hint = [], None
    for n, e in zip(north, east, strict=True):
        hint = path.nearest(n, e, hint)
        q = path.at(hint)
        searched.append(path_errors(n, e, q.north_m, q.east_m, q.tangent_rad)[1])
    assert followed == pytest.approx(searched, abs=1e-3)
    assert followed == pytest.approx(cross_track(path, north, east)[0], abs=1e-3)


def test_a_figure_eight_joined_on_its_other_branch_is_measured_from_that_branch():
    # GIVEN a track that leaves one branch of the figure eight beside the crossing and flies
    # straight onto the other branch, then along it; THEN the cross-track is the distance
    # from the branch flown (not the one it started near), and the moment the nearest point
    # changes branch, 100 m from both, is neither a crossing nor an overshoot
    path = Lemniscate(500.0)
    start, joined = path.at(0.3), path.at(3.6)
    north = [start.north_m + (joined.north_m - start.north_m) * k / 100 for k in range(100)]
    east = [start.east_m + (joined.east_m - start.east_m) * k / 100 for k in range(100)]
    along = [path.position(3.6 + 0.002 * k) for k in range(400)]
    north += [n for n, _ in along]
    east += [e for _, e in along]
    t = [0.1 * k for k in range(len(north))]
    xtrack, _ = cross_track(path, north, east)
    assert max(abs(x) for x in xtrack[100:]) < 0.05
    figures = track_figures(t, xtrack, 0.0, (path, north, east))
    assert figures["join_time_s"] == pytest.approx(10.0, abs=1.0)
    assert figures["overshoot_m"] < 1.0
    assert track_figures(t, xtrack, 0.0)["overshoot_m"] > 100.0  # read against the nearest branch
    assert max(abs(x) for x in xtrack[:100]) > 100.0  # it did fly far from the path first


@pytest.mark.parametrize(
    "east_m, heading_deg, expected",
    [
        (60.0, 270.0, "R - 60"),  # pointing at the line from nearer than a turn's radius: unavoidable
        (150.0, 270.0, 0.0),  # farther than the radius: a turn in time stays short of it
        (60.0, 90.0, 0.0),  # pointing away
        (1.0, 270.0, 0.0),  # on the path (within the join tolerance): none
    ],
    ids=["near-pointing-at", "far-pointing-at", "pointing-away", "on-path"],
)
def test_least_overshoot_is_what_a_full_bank_turn_begun_at_once_cannot_avoid(east_m, heading_deg, expected):
    radius = 17.0**2 / (9.80665 * math.tan(math.radians(17.0)))
    least = least_overshoot_m(
        Line(0.0, 0.0, 0.0, 5000.0), (1000.0, east_m, math.radians(heading_deg)), 17.0, math.radians(17.0)
    )
    assert least == pytest.approx(radius - east_m if expected == "R - 60" else expected, abs=0.5)


def test_least_overshoot_grows_with_a_wind_behind_the_aircraft():
    line, start = Line(0.0, 0.0, 0.0, 5000.0), (1000.0, 120.0, math.radians(270.0))
    calm = least_overshoot_m(line, start, 17.0, math.radians(17.0))
    tailwind = least_overshoot_m(line, start, 17.0, math.radians(17.0), wind_east_mps=-5.0)
    assert calm == 0.0 and tailwind > 10.0


@pytest.mark.parametrize(
    "spec, heading_deg",
    [
        # a survey box whose last waypoint lies 150 m from its first, flown from its first
        # waypoint toward its last: the geometry's nearest point is the path's end at once
        ({"type": "waypoints", "radius_m": 80.0, "points": [[0, 0], [600, 0], [600, 400], [0, 400], [0, 150]]}, 90.0),
        ({"type": "waypoints", "radius_m": 80.0, "points": [[0, 0], [600, 0], [600, 400], [0, 400], [0, 0]]}, 90.0),
        ({"type": "lemniscate", "size_m": 300.0}, None),
        ({"type": "circle", "radius_m": 150.0}, None),
    ],
    ids=["box-150m-open", "closing-box", "figure-eight", "circle"],
)
def test_the_figures_follow_the_flight_along_the_path_to_its_true_end(spec, heading_deg):
    path = path_from_spec(spec)
    p = path.at(path.t_start)
    start = (p.north_m, p.east_m, math.radians(heading_deg) if heading_deg is not None else p.tangent_rad)
    flown_s = path.t_end / 17.0 + 20.0 if not path.closed else 150.0
    res = fly("lyapunov", path, start, flown_s)
    row = flight_metrics(res.t_s, res.xtrack_m, res.bank_cmd_rad, res.course_rate_cmd_rps, 0.1, 0.0, res.path_end_s)
    if path.closed:
        assert row["path_end_s"] is None  # a closed path never ends: the whole flight is followed
    else:
        assert 0.95 * path.t_end / 17.0 < row["path_end_s"] < flown_s  # its end, flown the whole way
    assert row["join_time_s"] is not None and row["join_time_s"] < 40.0  # joined early, not at the end
    assert row["xtrack_rms_m"] is not None and row["held"]
    # the 6-DoF flight's figures cut the truth record at the particle's end the same way
    truth = {"t_s": res.t_s, "north_m": res.north_m, "east_m": res.east_m}
    end_s, following_t, _ = path_following(path, truth, (res.t_s, res.particle_t, [True] * len(res.t_s)))
    assert end_s == res.path_end_s and len(following_t) == sum(1 for t in res.t_s if end_s is None or t < end_s)


def test_the_path_ends_where_the_daemon_stops_flying_it_between_two_log_samples():
    line = Line(0.0, 0.0, 0.0, 100.0)
    t = [0.0, 1.0, 2.0, 3.0]
    # the particle's last logged place short of the end; then the mission layer loiters
    particle = [0.0, 50.0, 98.0, 3.0]
    assert particle_end_s(line, t, particle, [True, True, True, False]) == 3.0
    assert particle_end_s(line, t, [math.nan, 50.0, 100.0, 3.0], [False, True, True, False]) == 2.0
    assert particle_end_s(line, t, particle, [False, True, True, True]) is None
