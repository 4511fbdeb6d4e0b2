"""The path-following laws on the kinematic proving ground."""

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from autopilot.guidance import PathFollower
from autopilot.guidance import lyapunov as lya
from autopilot.guidance.common import GuidanceState, bank_for_course_rate
from autopilot.guidance.dubins import join_lower_bound
from autopilot.guidance.paths import Circle, Line, Sinusoid
from sitl.benches.guidance import bench_paths, bench_starts, bench_wind
from sitl.runners.tracking import join_time, least_overshoot_m, track_figures
from sitl.sim.kinematic import KinematicConfig, fly

GAINS = lya.DEFAULT_GAINS


def state_at(n, e, course, speed=17.0):
    return GuidanceState(n, e, course, speed, course, speed)


def test_ratio_at_course_error_equal_to_delta_is_cos_delta():
    for a in (-1.2, -0.3, 0.0, 0.4, 1.5):
        assert lya._sin_ratio(a, a) == pytest.approx(math.cos(a), abs=1e-12)
        assert lya._sin_ratio(a + 1e-9, a) == pytest.approx(math.cos(a), abs=1e-8)
        assert lya._sin_ratio(a + 0.3, a) == pytest.approx((math.sin(a + 0.3) - math.sin(a)) / 0.3, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    path_kind=st.sampled_from(["line", "circle", "sinusoid"]),
    ed=st.floats(-150, 150),
    es=st.floats(-50, 50),
    course_err=st.floats(-2.5, 2.5),
)
def test_weighted_lyapunov_function_never_increases_along_unsaturated_flight(path_kind, ed, es, course_err):
    # GIVEN the exact kinematics with the law's course rate applied unsaturated (no bank
    # limit, no roll lag), WHEN integrated with RK-like small Euler steps, THEN
    # V(k+1) <= V(k) + O(dt^2) at every step.
    path = {"line": Line(0, 0, 20, 5000), "circle": Circle(0, 0, 300, True), "sinusoid": Sinusoid(100, 1200, 6000, 0)}[
        path_kind
    ]
    t0 = path.t_start + 0.4 * (path.t_end - path.t_start) if not path.closed else 1.0
    p = path.at(t0)
    c, s = math.cos(p.tangent_rad), math.sin(p.tangent_rad)
    n, e = p.north_m + c * es - s * ed, p.east_m + s * es + c * ed
    course, v = p.tangent_rad + course_err, 17.0
    mem = lya.ParticleMemory(t0)
    dt = 2e-4
    values = []
    for _ in range(2500):
        out, mem_next = lya.guide(state_at(n, e, course), path, GAINS, mem, dt)
        values.append(lya.lyapunov_value(out.along_error_m, out.track_error_m, mem_next.angle_rad, GAINS))
        n += v * math.cos(course) * dt
        e += v * math.sin(course) * dt
        course += out.course_rate_rps * dt
        mem = mem_next
    assume(not path.at_end(mem.t))
    for a, b in zip(values, values[1:], strict=False):
        assert b <= a + 1e-6 * max(1.0, a)


def test_particle_runs_backwards_when_the_aircraft_points_away():
    path = Line(0, 0, 0, 5000)
    mem = lya.ParticleMemory(1000.0)
    out, nxt = lya.guide(state_at(1000, 50, math.pi), path, GAINS, mem, 0.1)
    assert out.reference_rate < 0 and nxt.t < mem.t


def test_particle_stops_at_the_end_of_an_open_path_and_wraps_on_a_closed_one():
    line = Line(0, 0, 0, 1000)
    _, nxt = lya.guide(state_at(1200, 0, 0.0), line, GAINS, lya.ParticleMemory(999.0), 1.0)
    assert nxt.t == 1000.0
    circle = Circle(0, 0, 200, True)
    _, nxt = lya.guide(state_at(200, 0, math.pi / 2), circle, GAINS, lya.ParticleMemory(2 * math.pi - 0.01), 1.0)
    assert 0 <= nxt.t < 0.2


def test_right_of_path_turns_left_and_left_of_path_turns_right():
    path = Line(0, 0, 0, 5000)
    right, _ = lya.guide(state_at(1000, 300, 0.0), path, GAINS, lya.ParticleMemory(1000), 0.01)
    left, _ = lya.guide(state_at(1000, -300, 0.0), path, GAINS, lya.ParticleMemory(1000), 0.01)
    assert right.bank_rad < 0 < left.bank_rad


def test_bank_for_course_rate_saturates_and_follows_the_wind_triangle():
    calm = GuidanceState(0, 0, 0.0, 17.0, 0.0, 17.0)
    assert bank_for_course_rate(10.0, calm, math.radians(17)) == pytest.approx(math.radians(17))
    omega = 0.05
    assert bank_for_course_rate(omega, calm, 1.5) == pytest.approx(math.atan(17 * omega / 9.80665))
    crabbed = GuidanceState(0, 0, 0.0, 15.0, -0.5, 17.0)
    expected = math.atan(15 * omega / (9.80665 * math.cos(0.5)))
    assert bank_for_course_rate(omega, crabbed, 1.5) == pytest.approx(expected)


GRID = [
    (law, name, start_name, start)
    for law in ("lyapunov", "l1", "npfg", "vf")
    for name, (path, t_ref) in bench_paths().items()
    for start_name, start in bench_starts(path, t_ref)
]


@pytest.mark.parametrize("law, path_name, start_name, start", GRID, ids=[f"{g[0]}-{g[1]}-{g[2]}" for g in GRID])
def test_joins_every_path_from_every_start_within_the_bank_limit(law, path_name, start_name, start):
    path, _ = bench_paths()[path_name]
    offset = float(start_name.split("m/")[0])
    duration = 110 + offset / 17.0 * 1.6
    cfg = KinematicConfig(dt_s=0.04)
    res = fly(law, path, start, duration, cfg, record_every=2)
    joined = join_time(res.t_s, res.xtrack_m)
    assert joined is not None, f"{law} never joined {path_name} from {start_name}"
    # the law's own demand (the model would clip anything above it, so read the demand)
    assert max(abs(b) for b in res.bank_cmd_rad) <= math.radians(17.0) + 1e-9


@pytest.mark.parametrize(
    "start", [(0.0, 1000.0, math.pi / 2), (0.0, 300.0, 0.0)], ids=["1km-heading-away", "300m-parallel"]
)
def test_paper_gain_set_does_not_converge_in_si_units(start):
    # Regression kept on purpose: docs/law.md (section 3) shows gamma = 1 with the paper's table makes a
    # heading-rate demand ~100x what the bank limit allows; the aircraft circles for ever.
    path = Sinusoid(100, 1200, 12000, 0)
    res = fly("lyapunov", path, start, 300, KinematicConfig(dt_s=0.01), gains=lya.PAPER_GAINS)
    assert join_time(res.t_s, res.xtrack_m) is None


def test_joins_sinusoid_from_1km_heading_away_in_crosswind():
    path = Sinusoid(100, 1200, 12000, 0)
    cfg = KinematicConfig(wind_east_mps=-10.0, dt_s=0.01)
    res = fly("lyapunov", path, (1200.0, 1000.0, math.pi / 2), 240, cfg)
    joined = join_time(res.t_s, res.xtrack_m)
    assert joined is not None and joined < 150


def test_follower_rejects_unknown_law():
    with pytest.raises(ValueError, match="unknown guidance law"):
        PathFollower("pid", Line())


def test_a_parametric_path_with_a_stationary_point_does_not_divide_by_zero():
    """x = t^3 stops at t = 0 (q'(0) = 0): the particle steps past it."""
    import math as _m

    from autopilot.guidance import GuidanceState, PathFollower
    from autopilot.guidance.paths import Parametric

    path = Parametric("t*t*t", "0", -5.0, 5.0)
    follower = PathFollower("lyapunov", path)
    state = GuidanceState(0.0, 10.0, 0.0, 17.0, 0.0, 17.0)
    follower.memory = type(follower._start(state, path, follower.gains))(0.0)
    outs = [follower.step(state, 0.02) for _ in range(50)]
    assert all(_m.isfinite(o.bank_rad) and _m.isfinite(o.reference_t) for o in outs)
    assert outs[-1].reference_t > 0.0


def _net_turn_rad(res, until_s: float) -> float:
    """Signed, unwrapped heading change flown before ``until_s`` (+ = right)."""
    total = 0.0
    for t, a, b in zip(res.t_s[1:], res.heading_rad, res.heading_rad[1:], strict=False):
        if t > until_s:
            break
        total += math.remainder(b - a, math.tau)
    return total


@pytest.mark.parametrize("offset_m", [300.0, 1000.0])
@pytest.mark.parametrize("heading_deg", range(0, 360, 15))
def test_lyapunov_turns_the_short_way_onto_a_line_from_every_heading(offset_m, heading_deg):
    # GIVEN an aircraft right of a north line, far enough that no turn can cross it, on any
    # course; THEN it turns the short way to the approach course -psi_a (the angle term's
    # zero) and, by the time it has joined, has turned no more than that turn plus the
    # approach angle taken off again (and the weighted cross term's lead, under 0.6 rad).
    line = Line(0.0, 0.0, 0.0, 20_000.0)
    course = math.radians(heading_deg)
    res = fly("lyapunov", line, (1000.0, offset_m, course), 200, KinematicConfig(dt_s=0.02), record_every=5)
    joined = join_time(res.t_s, res.xtrack_m)
    assert joined is not None
    turn = _net_turn_rad(res, joined)
    to_approach = math.remainder(-GAINS.psi_a_rad - course, math.tau)  # the short way, signed
    if 0.1 < abs(to_approach) < math.pi - 0.05:
        first = next(t for t in res.t_s if abs(_net_turn_rad(res, t)) > 0.05)
        assert _net_turn_rad(res, first) * to_approach > 0.0, "turned the long way"
    assert abs(turn) <= abs(to_approach) + GAINS.psi_a_rad + 0.6


LEMNISCATE, LEMNISCATE_REF = bench_paths()["lemniscate"]


@pytest.mark.parametrize(
    "start",
    [s for _, s in bench_starts(LEMNISCATE, LEMNISCATE_REF)],
    ids=[n for n, _ in bench_starts(LEMNISCATE, LEMNISCATE_REF)],
)
def test_lyapunov_joins_a_figure_eight_within_1_6_dubins_from_every_start(start):
    # GIVEN the bench's starts beside the figure eight near its crossing, on it and up to 1 km
    # off, on four headings; THEN the particle starts on the branch the shortest join lands
    # on (pointing back along one branch, that is the other, past the crossing), and the
    # join takes at most 1.6 times the Dubins bound (it took 2.84 following the nearest)
    radius = KinematicConfig.airspeed_mps**2 / (9.80665 * math.tan(math.radians(KinematicConfig.bank_max_deg)))
    dubins_s = join_lower_bound(start, LEMNISCATE, radius, samples=1000) / KinematicConfig.airspeed_mps
    res = fly("lyapunov", LEMNISCATE, start, 150.0, KinematicConfig(), record_every=10)
    joined = join_time(res.t_s, res.xtrack_m)
    assert joined is not None and joined <= 1.6 * dubins_s


def test_pointing_back_along_a_branch_the_particle_starts_on_the_other():
    on_branch = LEMNISCATE.at(0.3)
    back = state_at(on_branch.north_m, on_branch.east_m, on_branch.tangent_rad + math.pi)
    along = state_at(on_branch.north_m, on_branch.east_m, on_branch.tangent_rad)
    assert lya.start(along, LEMNISCATE, GAINS).t == pytest.approx(0.3, abs=1e-3)
    other = lya.start(back, LEMNISCATE, GAINS).t
    assert abs(other - 0.3) > 2.0  # on the branch past the crossing (t near pi)
    p = LEMNISCATE.at(other)
    assert math.cos(p.tangent_rad - back.course_rad) > 0.0  # which runs the way the aircraft points


def test_the_case_the_paper_law_got_wrong_now_turns_right():
    # 300 m right of a north line on course 172 deg: right through 131 deg, not left through 229
    out, _ = lya.guide(
        state_at(1000.0, 300.0, math.radians(172)), Line(0, 0, 0, 5000), GAINS, lya.ParticleMemory(1000.0), 0.01
    )
    assert out.course_rate_rps > 0.0 and out.bank_rad > 0.0


@pytest.mark.parametrize("wind_mps", [0.0, 5.0])
@pytest.mark.parametrize("path_name", ["line", "sinusoid", "circle", "lemniscate"])
@pytest.mark.parametrize("offset_m", [0.0, 100.0, 300.0, 1000.0])
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 180.0, 270.0])
def test_lyapunov_joins_without_crossing_the_path_by_more_than_5_m_past_the_unavoidable(
    path_name, offset_m, heading_deg, wind_mps
):
    # GIVEN a start on or off a path, pointing along, across or back, in calm air or a 5 m/s
    # wind across it (the bench's grid); THEN the law joins and crosses the path by at most
    # 5 m more than a full-bank turn begun at once must (nothing, except when the start points
    # at a near path with the wind behind it: a circle's 100 m start in 5 m/s needs 21 m).
    # Covers the long-way acquisition kept in a crosswind, the turn away from a curve's
    # centre and the slower, curvature-aware join from inside a curve.
    path, t_ref = bench_paths()[path_name]
    (start_pose,) = dict(bench_starts(path, t_ref, offsets=(offset_m,), headings=(heading_deg,))).values()
    wind_north, wind_east = bench_wind(path, t_ref, wind_mps)
    cfg = KinematicConfig(dt_s=0.02, wind_north_mps=wind_north, wind_east_mps=wind_east)
    res = fly("lyapunov", path, start_pose, 90 + offset_m / 10.0, cfg, record_every=5)
    figures = track_figures(res.t_s, res.xtrack_m, wind_mps, (path, res.north_m, res.east_m))
    least = least_overshoot_m(
        path, start_pose, cfg.airspeed_mps, math.radians(cfg.bank_max_deg), cfg.wind_north_mps, cfg.wind_east_mps
    )
    assert figures["join_time_s"] is not None
    assert figures["overshoot_m"] <= least + 5.0


@pytest.mark.parametrize("wind_mps", [14.0, 17.0, 20.0])
def test_lyapunov_raises_airspeed_and_holds_a_line_in_a_crosswind_up_to_and_beyond_airspeed(wind_mps):
    # GIVEN a north line and a wind from the west at up to 20 m/s (cruise 17 m/s, envelope
    # 11..25 m/s); THEN the law asks for the airspeed that keeps the course reachable, joins
    # from 300 m and holds within the strong-wind bound.
    from sitl.runners.tracking import held_bound_m

    cfg = KinematicConfig(wind_east_mps=wind_mps, dt_s=0.02)
    res = fly("lyapunov", Line(0.0, 0.0, 0.0, 20_000.0), (500.0, -300.0, 0.0), 300, cfg, record_every=5)
    joined = join_time(res.t_s, res.xtrack_m)
    assert joined is not None
    after = [abs(x) for t, x in zip(res.t_s, res.xtrack_m, strict=True) if t >= joined]
    assert max(after) <= held_bound_m(wind_mps)
    out, _ = lya.guide(
        GuidanceState(0.0, 0.0, 0.0, 17.0, -0.9, 20.0, 0.0, wind_mps, 17.0),
        Line(0, 0, 0, 5000),
        GAINS,
        lya.ParticleMemory(0.0),
        0.01,
    )
    needed = math.hypot(wind_mps, lya.DEFAULT_GAINS.min_ground_speed_mps) + lya.FEASIBILITY_BUFFER_MPS
    if needed > 17.0:  # the course along the line needs more than the cruise airspeed
        assert out.airspeed_ref_mps == pytest.approx(needed)
    else:
        assert math.isnan(out.airspeed_ref_mps)


@pytest.mark.parametrize(
    "path_name, start_name",
    [
        ("lemniscate", "300m/270deg"),  # stood still heading into the wind, 63 m off, for 400 s
        ("line", "1000m/90deg"),  # blown 400 m further off in the turn, then 3 m/s back upwind
        ("lemniscate", "1000m/0deg"),
        ("circle", "0m/0deg"),  # swung 12.5 m out past downwind, the bank short even at ARSPD_MIN
        ("circle", "300m/180deg"),
    ],
    ids=[
        "figure eight, into the wind",
        "line, far and heading away",
        "figure eight, far",
        "circle, from on it",
        "circle, far and heading away",
    ],
)
def test_lyapunov_joins_and_holds_in_a_crosswind_faster_than_the_airspeed(path_name, start_name):
    """The bench's 18 m/s crosswind (cruise 17 m/s, envelope to 25): the ground speed never
    falls below LYA_GSP_MIN along the heading, nor along the commanded course."""
    from sitl.runners.tracking import held_bound_m

    path, t_ref = bench_paths()[path_name]
    start = dict(bench_starts(path, t_ref))[start_name]
    wind_north, wind_east = bench_wind(path, t_ref, 18.0)
    res = fly("lyapunov", path, start, 400.0, KinematicConfig(wind_north_mps=wind_north, wind_east_mps=wind_east))
    figures = track_figures(res.t_s, res.xtrack_m, 18.0, (path, res.north_m, res.east_m))
    assert figures["join_time_s"] is not None and figures["held"]
    assert figures["xtrack_max_after_join_m"] <= held_bound_m(18.0)


def test_lyapunov_never_asks_for_an_airspeed_the_wind_along_the_heading_holds_still():
    # 60 m left of a north line, 18 m/s blowing toward the south-east across the course to the
    # path (reachable at about 20 m/s), but heading into the wind: standing still over the
    # ground, the course is whatever the last centimetre per second says. The law asks for
    # at least 18 + LYA_GSP_MIN, so the ground speed (and the course) come back.
    to = math.radians(131.0)
    wind_n, wind_e = 18.0 * math.cos(to), 18.0 * math.sin(to)
    state = GuidanceState(0.0, -60.0, math.radians(40.0), 0.05, to - math.pi, 18.0, wind_n, wind_e, 17.0)
    out, _ = lya.guide(state, Line(0, 0, 0, 5000), GAINS, lya.ParticleMemory(0.0), 0.01)
    assert out.airspeed_ref_mps >= 18.0 + GAINS.min_ground_speed_mps - 1e-9


def test_lyapunov_stays_finite_and_within_its_bank_when_the_wind_beats_every_airspeed():
    # 30 m/s from the west, envelope up to 25 m/s: no course toward the path (west) is
    # reachable; the aircraft drifts downwind, its demands bounded and finite.
    cfg = KinematicConfig(wind_east_mps=30.0, dt_s=0.02)
    res = fly("lyapunov", Line(0.0, 0.0, 0.0, 20_000.0), (500.0, 200.0, 0.0), 120, cfg, record_every=5)
    assert all(math.isfinite(x) for x in res.xtrack_m)
    assert max(abs(b) for b in res.bank_cmd_rad) <= math.radians(17.0) + 1e-9


def test_lyapunov_slows_down_for_a_tight_curve_flown_downwind():
    # a 120 m circle with 10 m/s of wind: at cruise the downwind side needs a 30-degree bank
    circle = Circle(0.0, 0.0, 120.0, True)
    state = GuidanceState(120.0, 0.0, math.pi / 2, 27.0, math.pi / 2, 17.0, 0.0, 10.0, 17.0)
    out, _ = lya.guide(state, circle, GAINS, lya.start(state, circle, GAINS), 0.01)
    assert out.airspeed_ref_mps < 17.0


@pytest.mark.parametrize("wind_mps", [0.0, 5.0], ids=["calm", "5 m/s crosswind"])
def test_the_curvature_preview_does_not_step_over_a_curves_tightest_point(wind_mps):
    # GIVEN the bench's figure eight, whose lobes tighten over a few seconds of flight; THEN
    # from every particle position round it, the airspeed the preview allows is within 0.1 m/s
    # of the one a dense scan of the same stretch allows (points 2 s apart read up to 0.28 m/s
    # above it: a curve's tightest stretch fell between them)
    path, t_ref = bench_paths()["lemniscate"]
    wind_north, wind_east = bench_wind(path, t_ref, wind_mps)
    worst = 0.0
    for k in range(200):
        t = path.t_start + (path.t_end - path.t_start) * k / 200
        q = path.at(t)
        state = GuidanceState(
            q.north_m, q.east_m, q.tangent_rad, 17.0, q.tangent_rad, 17.0, wind_north, wind_east, 17.0
        )
        allowed = lya._curvature_airspeed(state, path, t, q.speed_m_per_t, GAINS)
        reach = 17.0 * lya.PREVIEW_S / q.speed_m_per_t
        scanned = [path.at(path.bound(t + reach * i / 400)) for i in range(401)]
        dense = min(
            (
                lya._curve_airspeed(state, abs(p.curvature_1pm), p.tangent_rad, GAINS.bank_max_rad)
                for p in scanned
                if abs(p.curvature_1pm) > 1e-9
            ),
            default=math.inf,
        )
        if dense < 17.0:  # where the curve caps the cruise airspeed
            worst = max(worst, allowed - dense)
    assert worst <= 0.1


@pytest.mark.parametrize(
    "wind_mps, floor_mps, expect_stretch",
    [(18.0, 11.0, True), (10.0, 11.0, False), (18.0, 6.0, False)],
    ids=["18 m/s at an 11 m/s floor", "10 m/s", "18 m/s at a 6 m/s floor"],
)
def test_a_bank_shortfall_ahead_is_found_and_offset_toward_the_curves_centre(wind_mps, floor_mps, expect_stretch):
    # GIVEN the bench's 250 m clockwise circle and its crosswind, the aircraft on the path 57 deg
    # round from the bench's starts, a few seconds before the downwind side; THEN only where the
    # downwind curve needs more than the whole bank at the airspeed floor (11 m/s in 18 m/s:
    # 29 m/s over the ground needs 3.4 m/s^2, the bank gives 3.0) is a stretch found, and the
    # offset is inward (right of a right turn), of the order of the 12.5 m swing flown without
    path, t_ref = bench_paths()["circle"]
    wind_north, wind_east = bench_wind(path, t_ref, wind_mps)
    t_ref = 1.0
    p = path.at(t_ref)
    ground = 17.0 + wind_north * math.cos(p.tangent_rad) + wind_east * math.sin(p.tangent_rad)
    state = GuidanceState(
        p.north_m, p.east_m, p.tangent_rad, ground, p.tangent_rad, 17.0, wind_north, wind_east, 17.0, floor_mps
    )
    shortfall = lya._bank_shortfall_ahead(state, path, t_ref, GAINS)
    if not expect_stretch:
        assert shortfall is None
        return
    assert shortfall is not None
    begins_s, offset_m = shortfall
    assert 0.0 < begins_s <= lya.OFFSET_LEAD_S
    assert 5.0 < offset_m < 20.0


def test_the_offset_moves_in_before_the_stretch_is_kept_through_it_and_moves_back_after():
    lead = lya.OFFSET_LEAD_S
    assert lya._offset_target((lead + 1.0, 3.0), 0.0) == 0.0  # too far ahead yet
    # a larger offset starts earlier, so that it is reached (at OFFSET_RATE_MPS) by the stretch
    assert lya._offset_target((lead + 1.0, (lead + 1.0) * lya.OFFSET_RATE_MPS), 0.0) > 0.0
    assert lya._offset_target((lead - 1.0, 6.0), 0.0) == 6.0
    assert lya._offset_target((0.0, 4.0), 6.0) == 6.0  # in the stretch: the one it entered with
    assert lya._offset_target(None, 6.0) == 0.0


@pytest.mark.parametrize("ed_m, saturated", [(300.0, True), (0.0, False)], ids=["turning-at-full-bank", "on-the-path"])
def test_lyapunov_does_not_speed_up_while_its_turn_takes_the_whole_bank(ed_m, saturated):
    # GIVEN the curve just flown had the airspeed held at 13 m/s and the path ahead now allows
    # the cruise airspeed; THEN while the law's turn takes the whole bank (300 m right of a line,
    # heading along it: a hard left onto the approach) the airspeed asked stays at 13 m/s, since
    # flying faster would widen the turn; on the path it returns to the cruise airspeed
    line = Line(0.0, 0.0, 0.0, 5000.0)
    state = GuidanceState(1000.0, ed_m, 0.0, 17.0, 0.0, 17.0, 0.0, 0.0, 17.0)
    memory = lya.ParticleMemory(1000.0, 0.0, curve_airspeed_mps=13.0, preview_in_s=0.0)
    out, after = lya.guide(state, line, GAINS, memory, 0.01)
    assert (abs(out.bank_rad) >= GAINS.bank_max_rad) == saturated
    if saturated:
        assert out.airspeed_ref_mps == pytest.approx(13.0) and after.curve_airspeed_mps == 13.0
    else:
        assert math.isnan(out.airspeed_ref_mps) and after.curve_airspeed_mps == math.inf


def test_a_pitot_reading_nothing_does_not_make_the_wind_look_stronger_than_the_aircraft():
    # after a restart (no airspeed sample yet) or with a blocked pitot the measured airspeed
    # is ~0: with 3 m/s of wind the law must still fly the path's law, not a downwind course
    line = Line(0, 0, 0, 5000)
    blind = GuidanceState(1000.0, 50.0, 0.0, 17.0, 0.0, 0.0, 0.0, 3.0, 17.0)
    seeing = GuidanceState(1000.0, 50.0, 0.0, 17.0, 0.0, 17.0, 0.0, 3.0, 17.0)
    out_blind, _ = lya.guide(blind, line, GAINS, lya.ParticleMemory(1000.0), 0.01)
    out_seeing, _ = lya.guide(seeing, line, GAINS, lya.ParticleMemory(1000.0), 0.01)
    assert out_blind.course_rate_rps == pytest.approx(out_seeing.course_rate_rps)
    assert math.isnan(out_blind.airspeed_ref_mps)


@settings(max_examples=300, deadline=None)
@given(st.floats(-20.0, 20.0), st.floats(0.0, 8.0))
def test_cos_extremes_over_an_interval_match_a_dense_scan(lo, width):
    # the acquisition's inward-swing check reads the extremes of cos over the turn's angles
    hi = lo + width
    scan = [math.cos(lo + width * i / 2000) for i in range(2001)]
    low, high = lya._cos_extremes(lo, hi)
    assert low == pytest.approx(min(scan), abs=1e-5) and high == pytest.approx(max(scan), abs=1e-5)


def test_the_kinematic_bench_times_every_law_call_so_periodic_work_counts_at_its_rate():
    # the Lyapunov law reads its curvature preview every PREVIEW_PERIOD_S (25 steps here): a
    # timing sampled every 50 steps saw only those steps, and its median was theirs
    path, t_ref = bench_paths()["lemniscate"]
    _, start = next(iter(bench_starts(path, t_ref)))
    res = fly("lyapunov", path, start, 20.0, KinematicConfig(), time_calls=True)
    assert len(res.law_call_us) == res.law_calls > 0
