"""The flight cycle's figures on synthetic trajectories, and the scenario's ground/launch/mission keys."""

import math
import tomllib

import pytest

from sitl.benches.landing import summarise, vary_circuit
from sitl.runners.landing import flight_cycle_metrics, land_axis, landing_ok
from sitl.sim.scenario import MissionStep, ScenarioError, load_scenario, parse_scenario

MISSION = (
    MissionStep("NAV_TAKEOFF", alt_m=30.0),
    MissionStep("NAV_WAYPOINT", north_m=0.0, east_m=400.0, alt_m=30.0),
    MissionStep("NAV_LAND"),
)  # final from the east, heading west to home


def trajectory(touch_east_m=-12.0, touch_north_m=3.0, climb_to=40.0, dips=0):
    """Launch at 1 s, climb, fly, final westward, touch down at (north, east), slide 10 m."""
    rows = []
    t = 0.0

    def add(n, e, alt, ground, roll=0.0, sink=0.0, airspeed=15.0):
        rows.append((t, n, e, alt, ground, roll, sink, airspeed))

    for _ in range(50):  # at rest
        add(0.0, 0.0, 0.07, 1.0, airspeed=0.0)
        t += 0.1
    for k in range(300):  # climb out
        add(0.0, -k * 1.0, min(climb_to, 0.5 + 0.2 * k), 0.0, roll=math.radians(3.0) if k < 20 else 0.0)
        t += 0.1
    for _ in range(dips):  # an approach down to 8 m and a climb back
        for h in [30.0 - k for k in range(23)] + [8.0 + k for k in range(30)]:
            add(0.0, 300.0, h, 0.0)
            t += 0.1
    for k in range(100):  # final: 30 m to 0.2 m over the last 400 m
        frac = k / 99
        add(
            touch_north_m * frac,
            400.0 - (400.0 - touch_east_m) * frac,
            min(30.0, climb_to - 1.0) * (1 - frac) + 0.2,
            0.0,
            sink=0.6,
            airspeed=11.0,
            roll=math.radians(6.0) if k > 95 else 0.0,
        )
        t += 0.1
    for k in range(30):  # belly slide
        add(touch_north_m, touch_east_m - k * 0.3, 0.07, 1.0, airspeed=5.0)
        t += 0.1
    keys = ("t_s", "north_m", "east_m", "alt_m", "on_ground", "roll_rad", "vel_down_mps", "airspeed_mps")
    return {k: [r[i] for r in rows] for i, k in enumerate(keys)}


def test_touchdown_along_and_across_are_measured_from_the_land_point_on_the_approach_axis():
    truth = trajectory(touch_east_m=-12.0, touch_north_m=3.0)
    m = flight_cycle_metrics(truth, MISSION, {}, {"start_s": 5.0, "release_s": 6.0}, {"disarmed_s": truth["t_s"][-1]})
    assert m["touchdown_along_m"] == pytest.approx(12.0, abs=0.01)  # flying west, 12 m past home
    assert m["touchdown_across_m"] == pytest.approx(3.0, abs=0.01)  # north of a westward approach: its right
    assert m["touchdown_sink_mps"] == pytest.approx(0.6) and m["touchdown_airspeed_mps"] == pytest.approx(11.0)
    assert m["launch_ok"] and m["takeoff_climb_s"] == pytest.approx(15.0, abs=0.2)  # 0.5 -> 30 m at 2 m/s
    assert m["bank_max_below_5m_deg"] == pytest.approx(6.0, abs=0.01)
    assert m["disarm_after_touchdown_s"] == pytest.approx(2.9, abs=0.11)
    assert m["go_arounds"] == 0


def test_a_dip_below_15_m_and_a_climb_back_counts_as_a_go_around():
    truth = trajectory(dips=2)
    m = flight_cycle_metrics(truth, MISSION, {}, {"start_s": 5.0, "release_s": 6.0}, None)
    assert m["go_arounds"] == 2 and m["disarm_after_touchdown_s"] is None


def test_a_launch_that_never_reaches_the_takeoff_altitude_is_not_ok():
    truth = trajectory(climb_to=20.0)
    m = flight_cycle_metrics(truth, MISSION, {}, {"start_s": 5.0, "release_s": 6.0}, None)
    assert m["launch_ok"] is False and m["takeoff_climb_s"] is None
    assert flight_cycle_metrics(truth, MISSION, {}, {"start_s": None, "release_s": None}, None)["launch_ok"] is False


def test_the_land_axis_runs_from_the_last_position_before_nav_land():
    (point, unit, height, length) = land_axis(MISSION)
    assert point == (0.0, 0.0) and unit == pytest.approx((0.0, -1.0)) and (height, length) == (30.0, 400.0)
    assert land_axis(MISSION[:2]) is None


def test_a_landing_is_good_inside_the_box_and_the_summary_counts_it():
    good = {
        "touchdown_along_m": 5.0,
        "touchdown_across_m": -4.0,
        "touchdown_sink_mps": 1.0,
        "launch_ok": True,
        "bank_max_below_5m_deg": 4.0,
        "disarm_after_touchdown_s": 2.0,
    }
    long = good | {"touchdown_along_m": 41.0}
    hard = good | {"touchdown_sink_mps": 1.6}
    wide = good | {"touchdown_across_m": 5.5}
    assert landing_ok(good) and not landing_ok(long) and not landing_ok(hard) and not landing_ok(wide)
    s = summarise([good, long, hard, {"launch_ok": False}])
    assert s["launches_ok"] == 3 and s["landings_ok"] == 1 and s["disarmed"] == 3
    assert s["along_p95_m"] == 41.0 and s["sink_p95_mps"] == 1.6


def test_the_bench_turns_the_circuit_so_that_it_lands_into_the_drawn_wind():
    sc = load_scenario("circuit")
    for seed in range(5):
        v = vary_circuit(sc, seed)
        (_, unit, _, _) = land_axis(v.mission)
        into_wind = math.radians(v.wind_from_deg)
        assert unit[0] * math.cos(into_wind) + unit[1] * math.sin(into_wind) == pytest.approx(1.0, abs=1e-6)
        assert 0.0 <= v.wind_speed_mps <= 8.0 and v.turbulence == "light"


BASE = '[start]\nlat_deg = 19.5\nlon_deg = -99.1\n[path]\ntype = "line"\nbearing_deg = 0.0\nlength_m = 100.0\n'


@pytest.mark.parametrize(
    "extra, message",
    [
        ("on_ground = 1\n", "[start] on_ground must be true or false"),
        ("terrain_m = 9000.0\n", "[start] terrain_m = 9000.0 outside"),
        ('[launch]\nkind = "hand"\n', "[launch] needs [start] on_ground = true"),
        ('on_ground = true\n[launch]\nkind = "sling"\n', "[launch] kind 'sling' unknown"),
        ('on_ground = true\n[launch]\ntrigger = "radio"\n', "[launch] trigger 'radio' unknown"),
        ('on_ground = true\n[launch]\nbad = "sideways"\n', "[launch] bad 'sideways' unknown"),
        ("on_ground = true\n[launch]\nservo_channel = 10\n", "[launch] servo_channel = 10 outside [1, 9]"),
        ("on_ground = true\n[launch]\naccel = 3.0\n", "[launch] unknown key(s) accel"),
        ('[[mission.item]]\ncommand = "NAV_FLY"\n', "[[mission.item]] #1 command 'NAV_FLY' unknown"),
        ('[[mission.item]]\ncommand = "NAV_LAND"\nheight = 3.0\n', "[[mission.item]] #1: unknown key(s) height"),
        ('[[mission.item]]\ncommand = "NAV_LAND"\nalt_m = "low"\n', "[mission #1] alt_m must be a number"),
        ("[landing]\ngo_around_below_m = -1.0\n", "[landing] go_around_below_m = -1.0 outside"),
    ],
)
def test_ground_launch_and_mission_keys_are_checked_with_a_one_line_error(extra, message):
    text = BASE.replace("[path]", extra + "[path]", 1) if not extra.startswith("[") else BASE + extra
    if extra.startswith("terrain") or extra.startswith("on_ground"):
        text = BASE.replace("lon_deg = -99.1\n", "lon_deg = -99.1\n" + extra)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(tomllib.loads(text), "s.toml")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_launch_takes_its_kinds_defaults_and_the_airborne_start_stays_the_default():
    text = BASE.replace("lon_deg = -99.1\n", "lon_deg = -99.1\non_ground = true\n") + '[launch]\nkind = "bungee"\n'
    sc = parse_scenario(tomllib.loads(text), "s.toml")
    assert (sc.launch.accel_mps2, sc.launch.duration_s) == (7.0, 4.0)
    paper = load_scenario("paper_sinusoid")
    assert not paper.on_ground and paper.launch is None and paper.alt_m == 100.0


def test_the_approach_and_touchdown_figures_are_drawn(tmp_path):
    from sitl.runners.landing import draw_approach, draw_touchdowns

    truth = trajectory()
    assert draw_approach(truth, MISSION, {"LAND_FLARE_ALT": 4.0}, tmp_path / "approach.png")
    assert (tmp_path / "approach.png").stat().st_size > 10_000
    assert not draw_approach(truth, MISSION[:2], {}, tmp_path / "none.png") and not (tmp_path / "none.png").exists()
    rows = [{"touchdown_along_m": 3.0 * k, "touchdown_across_m": k - 2.0} for k in range(5)] + [{}]
    draw_touchdowns(rows, tmp_path / "touchdowns.png")
    assert (tmp_path / "touchdowns.png").stat().st_size > 10_000


def test_without_a_launcher_the_climb_is_timed_from_the_lift_off_and_a_launcher_that_never_fired_is_a_bad_launch():
    truth = trajectory()
    unthrown = flight_cycle_metrics(truth, MISSION, {}, None, None)
    assert unthrown["launch_ok"] and unthrown["takeoff_climb_s"] == pytest.approx(14.5, abs=0.2)  # from 1.1 m
    slid_off = flight_cycle_metrics(truth, MISSION, {}, {"start_s": None, "release_s": None}, None)
    assert slid_off["launch_ok"] is False and slid_off["touchdown_along_m"] == pytest.approx(12.0, abs=0.01)
    at_rest = {k: v[:50] for k, v in truth.items()}
    assert flight_cycle_metrics(at_rest, MISSION, {}, None, None)["launch_ok"] is False


def test_the_scenario_mission_reaches_the_daemon_as_a_wpl_file_home_first(tmp_path):
    from autopilot.estimation.geodesy import LocalFrame
    from autopilot.mission import read_wpl, write_wpl
    from sitl.sim.scenario import mission_items

    sc = load_scenario("circuit_go_around")
    write_wpl(tmp_path / "m.waypoints", mission_items(sc))
    items = read_wpl(tmp_path / "m.waypoints")
    assert len(items) == len(sc.mission) + 1
    assert (items[0].command, items[0].alt_m) == (16, 2240.0)  # home, on the ground, above sea level
    frame = LocalFrame(sc.lat_deg, sc.lon_deg, sc.terrain_m)
    for item, step in zip(items[1:], sc.mission, strict=True):
        assert item.command == step.command_id and item.alt_m == step.alt_m
        if step.command in ("NAV_WAYPOINT", "NAV_LAND", "DO_LAND_START"):
            n, e, _ = frame.to_ned(item.lat_deg, item.lon_deg, sc.terrain_m)
            assert (n, e) == (pytest.approx(step.north_m, abs=0.05), pytest.approx(step.east_m, abs=0.05))
    assert [i.command for i in items[1:3]] == [22, 16]  # NAV_TAKEOFF (pitch 10 deg), then the climb-out
    assert items[1].param1 == 10.0
