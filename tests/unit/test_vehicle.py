"""The vehicle in process on the null board: modes, missions, failsafes, arming, commands,
fault containment and in-flight restart, each against the daemon's real task table."""

from __future__ import annotations

import dataclasses
import json
import math
import time

import pytest

from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, Result
from autopilot.params import ParamError
from autopilot.vehicle import Mode
from autopilot.vehicle.persist import BootTime, StateFileError, load_fresh_state, save_state
from tests.fakes import HOME, Harness, World

LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}


def flying(cfg: dict | None = None, world: World | None = None, seconds: float = 3.0, **kw) -> Harness:
    h = Harness({"path": LINE} | (cfg or {}), world, **kw)
    h.run(seconds)
    return h


def wp(
    h: Harness, seq: int, north_m: float, east_m: float, alt_m: float = 100.0, command: int = Cmd.NAV_WAYPOINT, **params
) -> MissionItem:
    lat, lon = h.latlon(north_m, east_m)
    return MissionItem(
        seq,
        command,
        Frame.GLOBAL_RELATIVE_ALT_INT,
        lat_e7=round(lat * 1e7),
        lon_e7=round(lon * 1e7),
        alt_m=alt_m,
        **params,
    )


def home_item() -> MissionItem:
    return MissionItem(
        0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, lat_e7=round(HOME[0] * 1e7), lon_e7=round(HOME[1] * 1e7), alt_m=HOME[2]
    )


def reached_all(h: Harness) -> list[int]:
    return list(h.vehicle.missions.history)


# --- modes ---------------------------------------------------------------------------------------
def test_initialises_into_the_configured_mode_once_it_has_home_and_attitude():
    h = Harness({"path": LINE})
    assert h.vehicle.mode == Mode.INITIALISING
    h.run(1.0)
    assert h.vehicle.mode == Mode.AUTO and h.vehicle.armed and h.vehicle.nav.home is not None


def test_a_mode_requested_while_initialising_is_queued():
    h = Harness({"path": LINE})
    ok, text = h.vehicle.set_mode(Mode.LOITER)
    assert ok and "queued" in text
    h.run(1.0)
    assert h.vehicle.mode == Mode.LOITER


@pytest.mark.parametrize("mode", [m for m in Mode if m != Mode.INITIALISING])
def test_every_mode_can_be_entered_from_auto_and_flies_finite_outputs(mode):
    h = flying()
    ok, _ = h.vehicle.set_mode(mode)
    assert ok and h.vehicle.mode == mode
    h.run(2.0)
    assert all(math.isfinite(p) for p in h.null.servos.pulses_us)
    assert mode == Mode.AUTO or f"Mode {mode.name} (GCS)" in h.events


@pytest.mark.parametrize("bad", [-1, 3, 99, 2**40, Mode.INITIALISING])
def test_an_unknown_mode_is_refused_and_the_mode_kept(bad):
    h = flying()
    ok, text = h.vehicle.set_mode(bad)
    assert not ok and text and h.vehicle.mode == Mode.AUTO


# --- the loops fly the servo-driven world ----------------------------------------------------------
def test_loiter_holds_bank_altitude_and_airspeed_through_the_estimator_roll_tecs_and_mixer():
    h = flying(truth=False)
    v, w = h.vehicle, h.world
    v.set_mode(Mode.LOITER)
    h.run(20.0)  # on the circle
    bank_err = alt_err = speed_err = 0.0
    for _ in range(1000):
        h.run(0.01)
        bank_err = max(bank_err, abs(w.bank_rad - v.demands.roll_rad))
        alt_err = max(alt_err, abs(w.alt_m - v.demands.alt_rel_m))
        speed_err = max(speed_err, abs(w.airspeed_mps - v.demands.airspeed_mps))
    assert abs(v.demands.roll_rad) > math.radians(5.0)  # a real turn
    assert math.degrees(bank_err) < 1.0 and alt_err < 1.5 and speed_err < 1.0


def test_auto_climbs_to_the_waypoint_altitude_at_cruise_airspeed_and_holds_it():
    h = flying(seconds=2.0)
    h.vehicle.load_mission(Mission.from_items([home_item(), wp(h, 1, 3000, 0, alt_m=60.0)]))
    slowest = fastest = h.world.airspeed_mps
    for _ in range(40):
        h.run(1.0)
        slowest, fastest = min(slowest, h.world.airspeed_mps), max(fastest, h.world.airspeed_mps)
    assert abs(h.world.alt_m - 60.0) < 1.0 and abs(h.world.airspeed_mps - h.vehicle.params["TRIM_ARSPD"]) < 0.5
    assert slowest > 15.5 and fastest < 18.5  # TECS trades neither for the climb


# --- missions ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "jumps",
    [
        [(2, 3, -1), (3, 2, -1)],  # two DO_JUMPs at each other, forever
        [(2, 3, 5), (3, 2, 5)],  # the same, a few times: still no waypoint inside
        [(2, 4, -1), (3, 2, 1), (4, 3, 1)],
    ],
)
def test_a_do_jump_cycle_with_no_waypoint_inside_is_refused_at_upload(jumps):
    h = flying()
    items = [home_item(), wp(h, 1, 500, 0)]
    for seq, target, repeat in jumps:
        items.append(MissionItem(seq, Cmd.DO_JUMP, Frame.MISSION, float(target), float(repeat)))
    items.append(wp(h, len(items), 900, 0))
    with pytest.raises(MissionError, match="cycle") as err:
        Mission.from_items(items)
    assert err.value.result == Result.INVALID_PARAM1 and err.value.seq == jumps[0][0]


def test_a_do_jump_to_itself_is_refused():
    items = [home_item(), MissionItem(1, Cmd.DO_JUMP, Frame.MISSION, 1.0, 2.0)]
    with pytest.raises(MissionError, match="itself"):
        Mission.from_items(items)


def test_a_do_jump_loop_through_a_waypoint_is_flown_its_repeat_count():
    h = flying()
    items = [
        home_item(),
        wp(h, 1, 300, 0),
        wp(h, 2, 600, 0),
        MissionItem(3, Cmd.DO_JUMP, Frame.MISSION, 1.0, 1.0),
        wp(h, 4, 900, 0),
    ]
    h.vehicle.load_mission(Mission.from_items(items))
    h.run_until(lambda: 4 in reached_all(h), 300)
    assert reached_all(h) == [1, 2, 1, 2, 4]


def test_home_item_zero_is_validated():
    bad = MissionItem(0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, alt_m=math.nan)
    with pytest.raises(MissionError, match="item 0"):
        Mission.from_items([bad])


@pytest.mark.parametrize(
    "legs_m",
    [
        [(40, 40), (80, 0), (120, 40), (160, 0), (200, 40)],  # zig-zag 40 m apart
        [(300, 0), (0, 0), (300, 0)],  # reversals A -> B -> A
        [(200, 0), (200, 0.5), (400, 0)],  # a zero-length leg
        [(150, 0), (150, 150), (0, 150), (0, 0)],  # a box tighter than WP_RADIUS
    ],
    ids=["zigzag", "reversal", "zero_leg", "tight_box"],
)
def test_every_waypoint_is_flown_and_reported_in_order(legs_m):
    h = flying(seconds=2.0)
    items = [home_item()] + [wp(h, i, n, e) for i, (n, e) in enumerate(legs_m, 1)]
    h.vehicle.load_mission(Mission.from_items(items))
    done = h.run_until(lambda: h.vehicle.mode == Mode.RTL, 400)
    assert done, (reached_all(h), h.events[-5:])
    assert reached_all(h) == list(range(1, len(legs_m) + 1))
    assert "Mode RTL (mission complete)" in h.events
    assert h.vehicle.demands.alt_rel_m == h.vehicle.params["ALT_HOLD_RTL"]


def test_each_waypoint_is_reached_near_it():
    h = flying(seconds=2.0)
    legs = [(40, 40), (80, 0), (120, 40), (160, 0)]
    items = [home_item()] + [wp(h, i, n, e) for i, (n, e) in enumerate(legs, 1)]
    h.vehicle.load_mission(Mission.from_items(items))
    seen = 0
    closest = {}
    for _ in range(40_000):
        h.run(0.01)
        for seq in reached_all(h)[seen:]:
            n, e = legs[seq - 1]
            closest[seq] = math.dist((h.world.north_m, h.world.east_m), (n, e))
        seen = len(reached_all(h))
        if h.vehicle.mode == Mode.RTL:
            break
    assert sorted(closest) == [1, 2, 3, 4]
    assert max(closest.values()) < h.vehicle.params["WP_RADIUS"]


def test_each_waypoint_of_a_run_is_flown_at_its_own_altitude():
    h = flying(seconds=2.0)
    legs = [(600, 0, 40.0), (1200, 0, 10.0), (1800, 0, 10.0)]
    h.vehicle.load_mission(Mission.from_items([home_item()] + [wp(h, i, *leg) for i, leg in enumerate(legs, 1)]))
    alt_at = {}
    while len(alt_at) < 2 and h.now_us < 200e6:
        h.run(0.1)
        for seq in reached_all(h):
            alt_at.setdefault(seq, h.world.alt_m)
    assert abs(alt_at[1] - 40.0) < 3.0 and abs(alt_at[2] - 10.0) < 3.0, alt_at


def test_loiter_time_do_change_speed_and_nav_rtl_items():
    h = flying(seconds=2.0)
    items = [
        home_item(),
        MissionItem(1, Cmd.DO_CHANGE_SPEED, Frame.MISSION, 0.0, 14.0),
        wp(h, 2, 400, 0, command=Cmd.NAV_LOITER_TIME, param1=5.0, param3=80.0),
        MissionItem(3, Cmd.NAV_RETURN_TO_LAUNCH, Frame.MISSION),
    ]
    h.vehicle.load_mission(Mission.from_items(items))
    h.run(0.1)
    assert h.vehicle.airspeed_target == 14.0
    assert h.run_until(lambda: h.vehicle.mode == Mode.RTL, 200)
    assert reached_all(h) == [1, 2, 3] and "Mode RTL (mission RTL)" in h.events  # the RTL item reached too


@pytest.mark.parametrize(
    "command,param1,seconds,done",
    [
        (Cmd.NAV_LOITER_TURNS, 1.0, 150, True),  # one turn of 80 m at 17 m/s: about 30 s on the circle
        (Cmd.NAV_LOITER_UNLIM, 0.0, 150, False),  # never done
    ],
)
def test_loiter_turns_complete_and_loiter_unlimited_holds(command, param1, seconds, done):
    h = flying(seconds=2.0)
    items = [home_item(), wp(h, 1, 300, 0, command=command, param1=param1, param3=-80.0), wp(h, 2, 900, 0)]
    h.vehicle.load_mission(Mission.from_items(items))
    h.run(seconds)
    assert (1 in reached_all(h)) == done
    circle = h.vehicle.follower.path if not done else None
    if circle is not None:
        assert circle.sign == -1.0 and circle.radius == 80.0  # param3 < 0: counter-clockwise


def test_mission_walk_is_bounded_even_for_a_cycle_that_bypassed_validation():
    h = flying()
    items = (
        home_item(),
        MissionItem(1, Cmd.DO_JUMP, Frame.MISSION, 2.0, -1.0),
        MissionItem(2, Cmd.DO_JUMP, Frame.MISSION, 1.0, -1.0),
    )
    h.vehicle.load_mission(Mission(items))  # not through from_items: no validation
    h.run(3.0)  # returns: the walk raised, was contained
    assert h.vehicle.fault_counts["navigate: MissionWalkError"] >= 1
    assert h.vehicle.mode == Mode.RTL and h.null.servos.pulses_us is not None


# --- fault containment ----------------------------------------------------------------------------
def test_an_exception_in_navigate_is_contained_reported_once_then_wings_level_and_rtl():
    h = flying()
    v = h.vehicle
    v.follower.step = lambda state, dt: 1 / 0
    h.run(0.05)
    assert v.faults_total == 1 and h.events.count("Fault navigate: ZeroDivisionError") == 1
    assert v.mode == Mode.RTL and "Internal fault: wings level, RTL" in h.events
    h.run(0.9)
    assert v.demands.roll_rad == 0.0  # wings level for SAFE_HOLD_S before RTL flies
    h.run(3.0)
    assert v.telemetry.guidance is not None and v.faults_total == 1
    assert all(math.isfinite(p) for p in h.null.servos.pulses_us)


def test_a_nan_bank_demand_never_reaches_a_servo():
    h = flying()
    v = h.vehicle
    real = v.follower.step

    def nan_bank(state, dt):
        return dataclasses.replace(real(state, dt), bank_rad=math.nan)

    v.follower.step = nan_bank
    h.run(0.3)
    assert v.fault_counts["navigate: NonFiniteOutput"] >= 1
    aileron = h.null.servos.pulses_us[0]
    assert math.isfinite(aileron) and abs(aileron - v.params["SERVO1_TRIM"]) < 100


def test_a_control_fault_writes_trim_surfaces_and_the_loop_goes_on():
    h = flying()
    v = h.vehicle
    v.gains = None  # control will raise on every cycle
    writes = h.null.servos.writes
    h.run(0.5)
    assert h.null.servos.writes > writes
    pulses = h.null.servos.pulses_us
    assert pulses[0] == pytest.approx(v.params["SERVO1_TRIM"] + v.params["TRIM_AIL"] * 500, abs=1)
    assert v.fault_counts["control: AttributeError"] >= 40


def test_a_telemetry_fault_is_reported_but_does_not_change_the_flight():
    h = flying()
    next(t for t in h.daemon.scheduler.tasks if t.name == "telemetry").run = lambda now_us: [][1]
    h.run(1.0)
    assert "Fault telemetry: IndexError" in h.events and h.vehicle.mode == Mode.AUTO


def test_a_non_finite_sensor_sample_is_refused_at_entry():
    h = flying(truth=False)
    from hal.contracts import ImuSample

    h.null.imu.put(ImuSample(h.now_us, (math.nan, 0.0, -9.8), (0.0, 0.0, 0.0)))
    h.vehicle.estimate(h.now_us)
    assert h.vehicle.estimator.rejected_samples == 1 and math.isfinite(h.vehicle.nav.roll_rad)


# --- failsafes ------------------------------------------------------------------------------------
RC_AUTO = (1500, 1500, 1500, 1500, 1000, 1500, 1500, 1500)  # CH5 low: AUTO (config/minave1.toml)
RC_FBWA = (1500, 1500, 1500, 1500, 1400, 1500, 1500, 1500)  # position 3
SWITCH = {"params": {"set": {"FLTMODE_CH": 5, "FLTMODE1": 10, "FLTMODE6": 0}}}


def with_receiver(channels=RC_AUTO) -> Harness:
    return flying(SWITCH, World(rc=(channels, True)))


def test_rc_short_failsafe_circles_out_of_fbwa_and_gives_the_mode_back():
    h = with_receiver(RC_FBWA)
    assert h.vehicle.mode == Mode.FBWA
    h.world.rc = (RC_FBWA, False)
    h.run(2.0)
    assert h.vehicle.mode == Mode.CIRCLE and "RC short failsafe" in h.events
    h.world.rc = (RC_FBWA, True)
    h.run(0.5)
    assert h.vehicle.mode == Mode.FBWA and "RC short failsafe cleared" in h.events


def test_rc_long_failsafe_rtls_and_stays_until_the_switch_moves():
    h = with_receiver(RC_FBWA)
    h.world.rc = (RC_FBWA, False)
    h.run(6.0)
    assert h.vehicle.mode == Mode.RTL and "RC long failsafe" in h.events
    h.world.rc = (RC_FBWA, True)
    h.run(1.0)
    assert h.vehicle.mode == Mode.RTL  # the switch has not moved
    h.world.rc = (RC_AUTO, True)
    h.run(0.5)
    assert h.vehicle.mode == Mode.AUTO


def test_rc_loss_in_auto_keeps_flying_the_mission():
    h = with_receiver(RC_AUTO)
    h.world.rc = (RC_AUTO, False)
    h.run(7.0)
    assert h.vehicle.mode == Mode.AUTO and "RC long failsafe" in h.events


def test_gcs_failsafe_rtls_after_fs_long_tmo_and_stays():
    h = flying()
    v = h.vehicle
    v.gcs_heartbeat(h.now_us)
    h.run(4.9)
    assert v.mode == Mode.AUTO
    h.run(0.3)
    assert v.mode == Mode.RTL and "GCS failsafe: RTL" in h.events
    v.gcs_heartbeat(h.now_us)
    h.run(0.2)
    assert v.mode == Mode.RTL and "GCS link regained" in h.events


def test_gps_loss_in_auto_dead_reckons_loiters_and_resumes_the_mission():
    h = flying(seconds=2.0, truth=False)  # the estimator's own dead reckoning, not the truth record
    items = [home_item(), wp(h, 1, 3000, 0), wp(h, 2, 6000, 0)]
    h.vehicle.load_mission(Mission.from_items(items))
    h.run(2.0)
    h.world.gps = False
    worst_m = 0.0

    def fly_blind(seconds: float) -> None:
        nonlocal worst_m
        for _ in range(round(seconds / 0.1)):
            h.run(0.1)
            here = (h.world.north_m, h.world.east_m)
            worst_m = max(worst_m, math.dist(here, (h.vehicle.nav.north_m, h.vehicle.nav.east_m)))

    fly_blind(10.0)
    assert h.vehicle.mode == Mode.AUTO and "GPS lost: dead reckoning" in h.events
    fly_blind(12.0)
    assert h.vehicle.mode == Mode.LOITER and "GPS failsafe: LOITER" in h.events
    assert worst_m < 10.0  # 370 m flown on airspeed and heading alone (calm air)
    h.world.gps = True
    h.run(1.0)
    assert h.vehicle.mode == Mode.AUTO and "GPS regained" in h.events
    assert h.vehicle.mission_current == 1


def test_a_gps_jump_is_rejected_as_a_glitch_and_the_position_kept():
    h = flying(truth=False)
    v = h.vehicle
    before = (v.nav.north_m, v.nav.east_m)
    real = h.world.frame

    class Jumped:
        alt0_m = real.alt0_m

        def to_lla(self, n, e, d):
            return real.to_lla(n + 150.0, e, d)

    h.world.frame = Jumped()
    h.run(1.0)
    assert "GPS glitch: fix rejected" in h.events
    assert abs(v.nav.north_m - (before[0] + 17.0)) < 10.0  # flew on its inertial estimate
    h.world.frame = real
    h.run(1.0)
    assert "GPS glitch cleared" in h.events


def test_airspeed_failure_is_announced_and_replaced():
    from autopilot.estimation.wind import WIND_SETTLED_S

    h = flying(truth=False, seconds=WIND_SETTLED_S + 2.0)  # the check starts once the wind is learnt
    original = h.world.airspeed_mps

    class Blocked:
        def read(self):
            from hal.contracts import AirspeedSample

            return AirspeedSample(h.now_us, 0.0)

    h.vehicle.board.airspeed = Blocked()  # the pitot blocks: reads zero from now on
    h.run(4.0)
    assert "Airspeed failed: synthetic" in h.events
    assert abs(h.vehicle.nav.airspeed_mps - original) < 3.0


@pytest.mark.parametrize("sensor,attr", [("imu", "imu"), ("baro", "baro"), ("airspeed", "pitot")])
def test_a_silent_sensor_is_announced_stale_and_fresh_again(sensor, attr):
    h = flying()
    setattr(h.world, attr, False)
    h.run(1.0)
    assert f"Stale sensor: {sensor}" in h.events
    setattr(h.world, attr, True)
    h.run(0.5)
    assert f"Sensor fresh: {sensor}" in h.events


def test_a_frozen_imu_is_not_integrated_and_the_surfaces_go_to_trim():
    h = flying(truth=False)
    v = h.vehicle
    h.world.freeze_imu = True
    h.run(0.6)
    assert "Stale sensor: imu" in h.events
    roll_at_freeze = v.nav.roll_rad
    h.run(1.0)
    assert v.nav.roll_rad == roll_at_freeze  # the frozen samples are not integrated
    assert h.null.servos.pulses_us[0] == pytest.approx(v.params["SERVO1_TRIM"] + v.params["TRIM_AIL"] * 500, abs=1)


# --- RC mode switch --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "pulse,position",
    [
        (1000, 1),
        (1230, 1),
        (1231, 2),
        (1360, 2),
        (1361, 3),
        (1490, 3),
        (1491, 4),
        (1620, 4),
        (1621, 5),
        (1749, 5),
        (1750, 6),
        (2100, 6),
    ],
)
def test_mode_switch_bands_are_arduplanes(pulse, position):
    from autopilot.vehicle.rc import switch_position

    assert switch_position(pulse) == position


@pytest.mark.parametrize("pulse", [0, 800, 2200, 65535])
def test_mode_switch_ignores_pulses_outside_800_to_2200(pulse):
    from autopilot.vehicle.rc import switch_position

    assert switch_position(pulse) is None


def test_a_switch_change_applies_after_200_ms_even_after_a_gcs_mode_change():
    h = with_receiver(RC_AUTO)
    assert h.vehicle.mode == Mode.AUTO
    h.vehicle.set_mode(Mode.LOITER)
    h.run(0.5)
    assert h.vehicle.mode == Mode.LOITER  # an unchanged switch does not override
    manual = RC_AUTO[:4] + (2000,) + RC_AUTO[5:]
    h.world.rc = (manual, True)
    h.run(0.15)
    assert h.vehicle.mode == Mode.LOITER  # not held 200 ms yet
    h.run(0.1)
    assert h.vehicle.mode == Mode.MANUAL and "Mode MANUAL (RC switch)" in h.events


def test_the_minave1_two_position_switch_engages_the_autopilot_from_manual():
    from autopilot.daemon import load_config
    from tests.conftest import ROOT

    board_cfg = load_config(ROOT / "config" / "minave1.toml")
    cfg = {
        "params": {"set": board_cfg.params.set},
        "vehicle": {"initial_mode": board_cfg.vehicle.initial_mode, "auto_arm": board_cfg.vehicle.auto_arm},
    }
    assert cfg["vehicle"]["initial_mode"] == "MANUAL"
    h = flying(cfg, World(rc=(RC_AUTO[:4] + (2000,) + RC_AUTO[5:], True)))
    assert h.vehicle.mode == Mode.MANUAL
    h.world.rc = (RC_AUTO, True)  # CH5 low: the pilot hands over
    h.run(0.3)
    assert h.vehicle.mode == Mode.AUTO
    h.world.rc = (RC_AUTO[:4] + (2000,) + RC_AUTO[5:], True)
    h.run(0.3)
    assert h.vehicle.mode == Mode.MANUAL  # and takes it back


# --- arming ----------------------------------------------------------------------------------------
def test_arming_checks_name_every_problem_and_force_overrides():
    h = Harness({"path": LINE, "vehicle": {"auto_arm": False}})
    h.world.gps = False
    h.run(1.0)
    ok, text = h.vehicle.arm()
    assert not ok and "no GPS home" in text and text.startswith("PreArm:")
    ok, _ = h.vehicle.arm(force=True)
    assert ok and h.vehicle.armed


def test_throttle_is_at_its_minimum_while_disarmed():
    h = Harness({"path": LINE, "vehicle": {"auto_arm": False}})
    h.run(2.0)
    assert not h.vehicle.armed and h.null.servos.pulses_us[2] == h.vehicle.params["SERVO3_MIN"]


def test_disarm_in_flight_is_refused_without_force():
    h = flying()
    ok, text = h.vehicle.disarm()
    assert not ok and "in flight" in text and h.vehicle.armed
    assert h.vehicle.disarm(force=True)[0] and not h.vehicle.armed


# --- parameters and commands -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "setup,name,value,other",
    [
        ({"TRIM_THR": 0.5, "THR_MAX": 0.6}, "THR_MIN", 0.7, "THR_MAX"),
        ({}, "THR_MAX", 0.1, "TRIM_THR"),
        ({}, "THR_MIN", 0.9, "TRIM_THR"),
        ({}, "SERVO1_MIN", 1900.0, "SERVO1_TRIM"),
        ({}, "SERVO2_MAX", 1100.0, "SERVO2_TRIM"),
        ({}, "ARSPD_MIN", 18.0, "TRIM_ARSPD"),
        ({}, "ARSPD_MIN", 7.0, "AIRSPEED_STALL"),
        ({"ARSPD_MAX": 20.0}, "TRIM_ARSPD", 21.0, "ARSPD_MAX"),
    ],
)
def test_paired_limits_are_cross_checked_and_the_old_value_kept(setup, name, value, other):
    from autopilot.vehicle import all_params

    p = all_params()
    p.update(setup)
    old = p[name]
    with pytest.raises(ParamError, match=other):
        p.set(name, value)
    assert p[name] == old


def test_trim_arspd_acts_in_flight():
    h = flying()
    h.vehicle.params.set("TRIM_ARSPD", 15.0)
    h.run(0.1)
    assert h.vehicle.demands.airspeed_mps == 15.0


@pytest.mark.parametrize(
    "lat,lon,alt,relative,why",
    [
        (19.51, -99.1, 100_000.0, True, "altitude"),
        (19.51, -99.1, math.inf, True, "finite"),
        (91.0, -99.1, 100.0, True, "latitude"),
        (0.0, 0.0, 100.0, True, "0, 0"),
        (19.51, -99.1, 100.0, False, "altitude"),  # AMSL 100 m is 2140 m below home
    ],
)
def test_reposition_refuses_bad_targets_and_keeps_the_mode(lat, lon, alt, relative, why):
    h = flying()
    ok, text = h.vehicle.reposition(lat, lon, alt, relative)
    assert not ok and why in text and h.vehicle.mode == Mode.AUTO


def test_reposition_in_either_frame_flies_guided_at_that_altitude():
    h = flying()
    lat, lon = h.latlon(500, 500)
    assert h.vehicle.reposition(lat, lon, h.vehicle.nav.home.alt0_m + 150.0, relative_alt=False)[0]
    assert h.vehicle.mode == Mode.GUIDED and h.vehicle.demands.alt_rel_m == pytest.approx(150.0)
    assert h.vehicle.reposition(lat, lon, 80.0, relative_alt=True)[0]
    assert h.vehicle.demands.alt_rel_m == 80.0


@pytest.mark.parametrize("alt", [math.nan, math.inf, 1e6])
def test_set_home_refuses_a_bad_altitude(alt):
    h = flying()
    before = h.vehicle.nav.home
    ok, text = h.vehicle.set_home(HOME[0], HOME[1], alt)
    assert not ok and "home" in text and h.vehicle.nav.home == before


# --- in-flight restart -------------------------------------------------------------------------------
def restarted(h: Harness, cfg: dict) -> Harness:
    """A new daemon on the same restart state file, the same aircraft flying on."""
    return Harness(cfg, h.world, truth=False)


def position_error_m(h: Harness) -> float:
    """The estimate's horizontal distance from the aircraft (both as latitude and longitude)."""
    n, e, _ = h.world.frame.to_ned(h.vehicle.nav.lat_deg, h.vehicle.nav.lon_deg, 0.0)
    return math.hypot(n - h.world.north_m, e - h.world.east_m)


def test_a_restarted_vehicle_resumes_armed_in_its_mode_with_its_home_and_position(tmp_path):
    cfg = {"path": LINE, "vehicle": {"state_file": str(tmp_path / "state.json")}}
    h = flying(cfg, seconds=2.0, truth=False)
    items = [home_item(), wp(h, 1, 2000, 0), wp(h, 2, 4000, 0)]
    h.vehicle.load_mission(Mission.from_items(items))
    h.run(5.0)
    h.daemon._save_state(h.now_us)
    assert h.daemon.io.drain(5.0)
    again = restarted(h, cfg)
    again.vehicle.load_mission(h.vehicle.mission)
    again.run(1.5)
    v = again.vehicle
    assert v.armed and v.mode == Mode.AUTO and v.mission_current == 1
    assert v.nav.home == h.vehicle.nav.home and abs(v.nav.alt_rel_m - again.world.alt_m) < 3
    assert position_error_m(again) < 10.0
    assert any(e.startswith("WDG: resumed armed AUTO") for e in again.events)


def test_a_restart_650_m_from_home_navigates_on_the_first_fix_within_10_m(tmp_path):
    """The filter is reset to the restarted daemon's first fix, not blended toward it from
    home (where the restored home alone puts it) and then glitch-rejected."""
    cfg = {"path": LINE, "vehicle": {"state_file": str(tmp_path / "state.json")}}
    h = Harness(cfg, truth=False)
    assert h.run_until(lambda: math.hypot(h.world.north_m, h.world.east_m) >= 650.0, 60.0)
    h.daemon._save_state(h.now_us)
    assert h.daemon.io.drain(5.0)
    again = restarted(h, cfg)
    again.run(0.01)  # the world publishes its first fix at once
    assert again.vehicle.nav.gps_ok
    again.run(1.0)
    assert position_error_m(again) <= 10.0, "more than 10 m off 1 s after the first fix"
    worst = 0.0
    for _ in range(150):  # the glitch window (EKF_GLITCH_S) and beyond
        again.run(0.1)
        worst = max(worst, position_error_m(again))
    v = again.vehicle
    assert worst <= 10.0 and not v.nav.gps_glitch
    assert v.armed and v.mode == Mode.AUTO


@pytest.mark.parametrize("step_s", [3600.0, -120.0])
def test_a_wall_clock_step_between_save_and_restart_still_resumes(tmp_path, monkeypatch, step_s):
    cfg = {"path": LINE, "vehicle": {"state_file": str(tmp_path / "state.json")}}
    h = flying(cfg, seconds=5.0, truth=False)
    h.daemon._save_state(h.now_us)
    assert h.daemon.io.drain(5.0)
    wall = time.time
    monkeypatch.setattr(time, "time", lambda: wall() + step_s)
    again = restarted(h, cfg)
    again.run(1.5)
    assert again.vehicle.armed and again.vehicle.mode == Mode.AUTO
    assert any(e.startswith("WDG: resumed armed AUTO") for e in again.events), again.events
    assert position_error_m(again) < 10.0


@pytest.mark.parametrize(
    "field, value",
    [
        ("baro_offset_m", math.nan),
        ("armed", "false"),
        ("armed", 1),
        ("home_lat_deg", 400.0),
        ("home_alt_m", math.inf),
        ("mission_index", "1"),
        ("mission_index", -1),
        ("mode", 99),
        ("mode", int(Mode.INITIALISING)),
        ("alt_demand_m", None),
        ("yaw_rad", 1e9),
    ],
)
def test_a_restart_state_with_a_bad_field_is_refused_with_its_reason(tmp_path, capsys, field, value):
    cfg = {"path": LINE, "vehicle": {"state_file": str(tmp_path / "state.json")}}
    h = flying(cfg, seconds=5.0, truth=False)
    h.daemon._save_state(h.now_us)
    assert h.daemon.io.drain(5.0)
    path = tmp_path / "state.json"
    path.write_text(json.dumps(json.loads(path.read_text()) | {field: value}))
    again = restarted(h, cfg)
    lines = [line for line in capsys.readouterr().err.splitlines() if "restart state" in line]
    assert len(lines) == 1 and field in lines[0] and "starting afresh" in lines[0], lines
    assert again.vehicle.resume_state is None
    again.run(3.0)
    assert not any(e.startswith("WDG") for e in again.events) and not again.vehicle.fault_counts


def test_a_restart_state_from_another_boot_or_too_old_is_refused(tmp_path):
    h = flying()
    path = tmp_path / "state.json"
    state = h.vehicle.flight_state(BootTime("boot-a", 1000.0))
    save_state(path, state)
    assert load_fresh_state(path, 10.0, BootTime("boot-a", 1009.0)) == state
    with pytest.raises(StateFileError, match="another boot"):
        load_fresh_state(path, 10.0, BootTime("boot-b", 1001.0))
    with pytest.raises(StateFileError, match="old"):
        load_fresh_state(path, 10.0, BootTime("boot-a", 1011.0))
    assert load_fresh_state(tmp_path / "none.json", 10.0) is None


def test_a_resumed_guided_flies_to_its_saved_target(tmp_path):
    cfg = {"path": LINE, "vehicle": {"state_file": str(tmp_path / "state.json")}}
    h = flying(cfg, seconds=5.0, truth=False)
    target_ne = (h.world.north_m + 300.0, h.world.east_m + 600.0)
    assert h.vehicle.reposition(*h.latlon(*target_ne), 100.0, relative_alt=True)[0]
    h.run(2.0)
    h.daemon._save_state(h.now_us)
    assert h.daemon.io.drain(5.0)
    again = restarted(h, cfg)
    again.run(60.0)
    distances = []
    for _ in range(200):
        again.run(0.1)
        distances.append(math.dist((again.world.north_m, again.world.east_m), target_ne))
    radius = again.vehicle.params["LOITER_RAD"]
    assert again.vehicle.mode == Mode.GUIDED and again.vehicle.armed
    assert max(distances) < radius + 60.0, f"orbits {min(distances):.0f}..{max(distances):.0f} m from the target"


def test_a_restart_on_the_ground_starts_afresh():
    h = flying(cfg={"vehicle": {"auto_arm": False}})
    h.vehicle.arm(force=True)
    state = h.vehicle.flight_state(BootTime.now())
    ground = World(on_ground=True)
    again = Harness({"path": LINE, "vehicle": {"auto_arm": False}}, ground)
    again.vehicle.resume(state)
    again.run(4.0)
    assert not again.vehicle.armed and "Restart state ignored: not flying" in again.events
