"""The ground start and the launcher in the real JSBSim model (lockstep), and the daemon on the ground."""

import json
import math
import tomllib

from sitl.runners.orchestrate import run_sitl
from sitl.sim.jsbsim_model import REST_AGL_M, REST_PITCH_DEG
from sitl.sim.scenario import load_scenario, parse_scenario
from sitl.sim.simulator import Simulation

GROUND = """
[start]
lat_deg = 19.51
lon_deg = -99.13
heading_deg = 45.0
on_ground = true
terrain_m = 2240.0
[path]
type = "line"
bearing_deg = 45.0
length_m = 2000.0
[sensors]
noise = false
"""


def ground_scenario(extra: str = ""):
    return parse_scenario(tomllib.loads(GROUND + extra), "test", "ground")


def fly(sim: Simulation, seconds: float) -> None:
    for _ in range(round(seconds * sim.frame_hz)):
        sim.advance()


def test_the_aircraft_rests_level_on_its_belly_at_home_for_20_s_while_the_daemon_arms_and_sets_home(tmp_path):
    extra = "[run]\nduration_s = 25.0\n[params]\nTHR_MAX = 0.0\nTRIM_THR = 0.0\n"
    noisy = GROUND.replace("noise = false", "noise = true")  # the GPS settles as a real one must
    (tmp_path / "ground.toml").write_text(noisy + extra)  # the simulator process reads it from disk
    sc = load_scenario(str(tmp_path / "ground.toml"))
    run_sitl(sc, lockstep=True, out=tmp_path, gcs=None, report=False, progress=False)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["t_s"][-1] >= 24.9
    # held by static friction while the daemon works the surfaces
    assert max(math.hypot(n, e) for n, e in zip(truth["north_m"], truth["east_m"], strict=True)) < 0.02
    assert max(abs(r) for r in truth["roll_rad"] + truth["pitch_rad"]) < math.radians(1.0)
    assert min(truth["on_ground"]) == 1.0 and max(truth["alt_m"]) < 0.1  # the CG 7.5 cm above the grass
    events = [e["text"] for e in json.loads((tmp_path / "events.json").read_text())]
    home = next(text for text in events if text.startswith("Home "))
    lat, lon = map(float, home.split()[1:3])
    assert abs(lat - 19.51) < 2e-5 and abs(lon + 99.13) < 2e-5  # a settled fix at the aircraft
    vehicle = json.loads((tmp_path / "bus.json").read_text())["vehicle"]
    assert vehicle["armed_s"] is not None and 9.0 < vehicle["armed_s"] < 15.0  # after the GPS checks' 10 s
    assert not vehicle["flew"] and vehicle["finished_s"] is None


def test_the_accelerometer_reads_one_g_up_and_the_baro_the_terrain_height_at_rest():
    sim = Simulation(ground_scenario(), noise=False)
    fly(sim, 2.0)
    imu, gps = sim.sensor_readings()
    assert abs(imu.accel_mps2[2] + 9.81) < 0.05 and abs(imu.accel_mps2[0]) < 0.1
    assert abs(imu.pressure_alt_m - 2240.0) < 1.0
    assert sim.truth.on_ground and math.hypot(*sim.truth.vel_ned_mps) < 1e-3
    # where the model's contacts carry it: the start the simulator gives it, so no bounce at t = 0
    assert abs(sim.truth.alt_agl_m - REST_AGL_M) < 1e-3
    assert abs(math.degrees(sim.truth.pitch_rad) - REST_PITCH_DEG) < 0.05


def test_a_hand_throw_of_the_unpowered_aircraft_releases_it_at_the_throw_speed_on_its_heading():
    sim = Simulation(ground_scenario('[launch]\nkind = "hand"\nafter_s = 1.0\n'), noise=False)
    sim.armed_s = 0.5
    fly(sim, 1.6)
    assert sim.launcher.start_s is not None and abs(sim.launcher.start_s - 1.5) < 0.05
    fly(sim, 0.84)  # the hand lifts it to a shoulder's height in 1 s, held still
    assert sim.launcher.push_s is None
    assert abs(sim.truth.alt_agl_m - 1.575) < 0.05 and math.hypot(*sim.truth.vel_ned_mps[:2]) < 0.05
    fly(sim, 1.1)
    assert abs(sim.launcher.push_s - 2.5) < 0.05
    assert sim.launcher.release_s is not None
    vn, ve, vd = sim.truth.vel_ned_mps
    speed = math.sqrt(vn * vn + ve * ve + vd * vd)
    assert 9.0 < speed < 10.5  # 10 m/s^2 for 1 s, less the drag
    assert abs(math.degrees(math.atan2(ve, vn)) - 45.0) < 2.0
    assert math.degrees(math.atan2(-vd, math.hypot(vn, ve))) > 5.0  # along the 10 deg line
    assert not sim.truth.on_ground and sim.truth.alt_agl_m > 2.2  # from 1.6 m up a 10 deg line


def test_a_slow_throw_leaves_at_under_half_the_speed():
    sim = Simulation(ground_scenario('[launch]\nkind = "hand"\nafter_s = 0.0\nbad = "slow"\n'), noise=False)
    sim.armed_s = 0.0
    fly(sim, 2.1)
    assert sim.launcher.release_s is not None and math.hypot(*sim.truth.vel_ned_mps) < 5.0


def test_a_nose_down_throw_leaves_from_the_shoulder_pointing_and_heading_below_the_horizon():
    sim = Simulation(ground_scenario('[launch]\nkind = "hand"\nafter_s = 0.0\nbad = "nose_down"\n'), noise=False)
    sim.armed_s = 0.0
    fly(sim, 2.1)
    vn, ve, vd = sim.truth.vel_ned_mps
    assert sim.launcher.release_s is not None and vd > 1.0  # descending at release
    assert -12.0 < math.degrees(sim.truth.pitch_rad) < -3.0  # held near the line, 10 deg down
    assert sim.truth.alt_agl_m < 1.0  # 1.5 m up, then 0.9 m down the line


def test_the_catapult_fires_when_its_servo_goes_high_and_not_before():
    from hal.codecs import mnav

    sim = Simulation(ground_scenario('[launch]\nkind = "catapult"\ntrigger = "servo"\nduration_s = 1.0\n'), noise=False)
    low = [mnav.pulse_to_counts(1500.0)] * 9
    low[mnav.SERVO_CHANNELS["throttle"]] = mnav.pulse_to_counts(1000.0)  # the motor stopped
    sim.apply_servo(mnav.MnavServo(tuple(low)))
    fly(sim, 1.0)
    assert sim.launcher.start_s is None and sim.truth.on_ground
    high = list(low)
    high[6] = mnav.pulse_to_counts(2000.0)  # servo 7, as ArduPilot's tests fire their launcher
    sim.apply_servo(mnav.MnavServo(tuple(high)))
    fly(sim, 1.2)
    assert sim.launcher.release_s is not None and math.hypot(*sim.truth.vel_ned_mps) > 13.0


def test_the_thrown_glider_lands_on_its_belly_and_slides_to_a_stop_in_a_plausible_distance():
    sim = Simulation(ground_scenario('[launch]\nkind = "hand"\nafter_s = 0.0\n'), noise=False)
    sim.armed_s = 0.0
    fly(sim, 2.2)
    touchdown = None
    for _ in range(round(20 * sim.frame_hz)):
        sim.advance()
        if touchdown is None and sim.truth.on_ground:
            touchdown = sim.log["north_m"][-1], sim.log["east_m"][-1], math.hypot(*sim.truth.vel_ned_mps[:2])
    assert touchdown is not None and touchdown[2] > 5.0
    assert math.hypot(*sim.truth.vel_ned_mps) < 0.01 and sim.truth.on_ground
    slide = math.hypot(sim.log["north_m"][-1] - touchdown[0], sim.log["east_m"][-1] - touchdown[1])
    # on grass (dynamic friction 0.35): v^2 / (2 mu g) is 3.6-15 m from 5-10 m/s
    assert 2.0 < slide < 20.0
    assert abs(math.degrees(sim.truth.roll_rad)) < 2.0


def test_the_thrower_throws_a_set_time_after_the_daemon_says_it_is_armed(tmp_path):
    extra = (
        '[launch]\nkind = "hand"\nafter_s = 3.0\n[run]\nduration_s = 25.0\n[params]\nTHR_MAX = 0.0\nTRIM_THR = 0.0\n'
    )
    (tmp_path / "throw.toml").write_text(GROUND + extra)
    m = run_sitl(
        load_scenario(str(tmp_path / "throw.toml")), lockstep=True, out=tmp_path, gcs=None, report=False, progress=False
    )
    bus = json.loads((tmp_path / "bus.json").read_text())
    armed_s, launch = bus["vehicle"]["armed_s"], bus["launch"]
    assert armed_s is not None and launch["start_s"] is not None
    assert abs(launch["start_s"] - (armed_s + 3.0)) < 0.05  # heard in the frame the daemon said it
    assert abs(launch["push_s"] - launch["start_s"] - 1.0) < 0.05  # the hand's lift
    assert abs(launch["release_s"] - launch["push_s"] - 1.0) < 0.05
    # the unpowered glider comes down again on its belly: a touchdown the metrics find
    assert m["touchdown_sink_mps"] is not None and m["touchdown_airspeed_mps"] > 4.0
    assert not m["completed"]  # the daemon never disarmed: no flight to its end
