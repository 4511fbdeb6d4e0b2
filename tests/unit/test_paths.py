"""Paths: geometry, curvature signs, domains, parsing."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from autopilot.guidance.expr import ExpressionError, compile_expression
from autopilot.guidance.paths import (
    Circle,
    Lemniscate,
    Line,
    Parametric,
    PathSpecError,
    Sinusoid,
    Waypoints,
    path_from_spec,
)


def numeric_curvature(path, t, h=1e-4):
    """Curvature from the path's own positions, by central differences."""
    (n0, e0), (n1, e1), (n2, e2) = path.position(t - h), path.position(t), path.position(t + h)
    dn, de = (n2 - n0) / (2 * h), (e2 - e0) / (2 * h)
    ddn, dde = (n2 - 2 * n1 + n0) / h**2, (e2 - 2 * e1 + e0) / h**2
    return (dn * dde - de * ddn) / (dn * dn + de * de) ** 1.5


@pytest.mark.parametrize(
    "path",
    [
        Sinusoid(100, 1200, 4800, 30),
        Lemniscate(400, 20),
        Circle(10, 20, 150, False),
        Circle(0, 0, 300, True),
        Line(5, 5, 123, 1000),
    ],
    ids=["sinusoid", "lemniscate", "circle-ccw", "circle-cw", "line"],
)
@pytest.mark.parametrize("frac", [0.1, 0.33, 0.6, 0.9])
def test_analytic_tangent_and_curvature_match_the_geometry(path, frac):
    t = path.t_start + frac * (path.t_end - path.t_start)
    p = path.at(t)
    h = 1e-4 * (path.t_end - path.t_start)
    (n0, e0), (n2, e2) = path.position(t - h), path.position(t + h)
    assert math.isclose(math.remainder(p.tangent_rad - math.atan2(e2 - e0, n2 - n0), math.tau), 0, abs_tol=1e-6)
    assert p.curvature_1pm == pytest.approx(numeric_curvature(path, t, h), rel=1e-3, abs=1e-7)
    assert p.speed_m_per_t == pytest.approx(math.hypot(n2 - n0, e2 - e0) / (2 * h), rel=1e-6)


def test_clockwise_circle_bends_right_and_counterclockwise_left():
    assert Circle(radius_m=200, clockwise=True).at(1.0).curvature_1pm == pytest.approx(1 / 200)
    assert Circle(radius_m=200, clockwise=False).at(1.0).curvature_1pm == pytest.approx(-1 / 200)


def test_sinusoid_curvature_changes_sign_between_its_two_bends():
    s = Sinusoid(amplitude_m=100, wavelength_m=1200, length_m=2400, bearing_deg=0)
    crest, trough = s.at(300), s.at(900)  # east = +100 (bends left going north), then -100
    assert crest.east_m == pytest.approx(100) and trough.east_m == pytest.approx(-100)
    assert crest.curvature_1pm < 0 < trough.curvature_1pm
    assert abs(crest.curvature_1pm) == pytest.approx(100 * (2 * math.pi / 1200) ** 2)


def test_parametric_circle_matches_the_analytic_circle_to_1e_6():
    par = Parametric("200*cos(t)", "200*sin(t)", 0, 2 * math.pi, closed=True)
    ref = Circle(0, 0, 200, True)
    for t in (0.1, 1.0, 2.5, 4.0):
        a, b = par.at(t), ref.at(t)
        assert a.curvature_1pm == pytest.approx(b.curvature_1pm, rel=1e-6)
        assert math.remainder(a.tangent_rad - b.tangent_rad, math.tau) == pytest.approx(0, abs=1e-9)
        assert a.speed_m_per_t == pytest.approx(b.speed_m_per_t, rel=1e-8)


def test_waypoint_path_is_continuous_with_tangent_arcs():
    wp = Waypoints([(0, 0), (1000, 0), (1000, 1000), (0, 1500)], radius_m=120)
    prev = wp.at(0)
    steps = 5000
    for i in range(1, steps + 1):
        p = wp.at(wp.t_end * i / steps)
        ds = wp.t_end / steps
        assert math.hypot(p.north_m - prev.north_m, p.east_m - prev.east_m) <= ds * 1.0001
        assert abs(math.remainder(p.tangent_rad - prev.tangent_rad, math.tau)) <= ds / 120 + 1e-9
        prev = p
    assert (prev.north_m, prev.east_m) == pytest.approx((0, 1500))
    assert wp.at(1000).curvature_1pm == pytest.approx(1 / 120)  # right turn onto east


def test_waypoint_leg_too_short_for_the_turn_is_refused():
    with pytest.raises(PathSpecError, match="too short"):
        Waypoints([(0, 0), (50, 0), (50, 50)], radius_m=100)


def test_open_path_clamps_and_closed_path_wraps():
    line, circle = Line(length_m=100), Circle()
    assert line.bound(150) == 100 and line.bound(-5) == 0 and line.at_end(100)
    assert circle.bound(2 * math.pi + 0.5) == pytest.approx(0.5)
    assert not circle.at_end(1e9)


@given(st.floats(-2000, 2000), st.floats(-2000, 2000))
def test_nearest_point_is_no_farther_than_any_sample(n, e):
    path = Sinusoid(100, 1200, 4800, 15)
    t = path.nearest(n, e)
    best = path.distance2(t, n, e)
    for i in range(0, 481):
        assert best <= path.distance2(i * 10.0, n, e) + 1e-6


@pytest.mark.parametrize(
    "north_m, east_m, branches",
    [
        (148.0, 141.0, 2),  # on a figure eight's lobe near the crossing: that branch and the other
        (0.0, 0.0, 2),  # at the crossing: both branches through it
        (500.0, 0.0, 1),  # at a lobe's far end, alone
        (1200.0, 0.0, 1),  # far beyond one lobe: only it faces the point
        (0.0, 1200.0, 2),  # far to one side: both lobes' sides face it
    ],
    ids=["beside-the-crossing", "at-the-crossing", "lobe-end", "beyond-a-lobe", "beside-both-lobes"],
)
def test_foot_points_are_the_local_nearest_points_of_each_branch(north_m, east_m, branches):
    path = Lemniscate(500.0)
    feet = path.foot_points(north_m, east_m)
    assert len(feet) == branches
    assert min(path.distance2(t, north_m, east_m) for t in feet) == pytest.approx(
        path.distance2(path.nearest(north_m, east_m), north_m, east_m), abs=1e-6
    )
    for t in feet:  # each a local minimum: no nearer point a little either way along the path
        d = path.distance2(t, north_m, east_m)
        assert d <= path.distance2(t + 1e-3, north_m, east_m) + 1e-9
        assert d <= path.distance2(t - 1e-3, north_m, east_m) + 1e-9


def test_the_foot_below_a_point_is_the_one_its_branch_descends_to():
    path = Lemniscate(500.0)
    near, other = sorted(path.foot_points(148.0, 141.0))
    assert path.foot_below(0.5, 148.0, 141.0) == pytest.approx(near, abs=1e-6)  # further along the same lobe
    assert path.foot_below(3.3, 148.0, 141.0) == pytest.approx(other, abs=1e-6)  # past the crossing
    assert Circle(0, 0, 200).foot_points(500.0, 30.0) == [pytest.approx(Circle(0, 0, 200).nearest(500.0, 30.0))]


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"type": "spiral"}, "unknown"),
        ({"type": "circle"}, "needs radius_m"),
        ({"type": "circle", "radius_m": 100, "colour": 1}, "unknown key"),
        ({"type": "circle", "radius_m": "big"}, "finite number"),
        ({"type": "line", "bearing_deg": float("nan")}, "finite number"),
        ({"type": "waypoints", "points": [[0, 0], "x"]}, "pairs"),
        ({"type": "parametric", "x": "__import__('os')", "y": "t", "t0": 0, "t1": 1}, "not allowed"),
        ({"type": "parametric", "x": "sqrt(t-2)", "y": "t", "t0": 0, "t1": 1}, "cannot be evaluated"),
    ],
)
def test_bad_path_spec_is_a_clear_error(spec, message):
    with pytest.raises(PathSpecError, match=message):
        path_from_spec(spec)


@pytest.mark.parametrize(
    "text",
    [
        "open('x')",
        "t.__class__",
        "[1,2]",
        "lambda: 1",
        "t if t else 1",
        "x + 1",
        "sin(t, t)",
        "9**9**9",
        "-" * 60 + "t",
        "'a'",
        "True",
    ],
)
def test_expression_outside_the_language_is_refused(text):
    with pytest.raises(ExpressionError):
        f = compile_expression(text)
        f(2.0)


def test_expression_evaluates_plain_arithmetic():
    f = compile_expression("300*sin(t/200) + 2**3 - abs(-t) % 7 + pi")
    t = 41.0
    assert f(t) == pytest.approx(300 * math.sin(t / 200) + 8 - (t % 7) + math.pi)
