"""Takeoff from the ground, in process: AUTO's NAV_TAKEOFF and the TAKEOFF mode, launch
detection over a thrown, a catapult, a bad and no launch, the climb's limits, the timeout,
and the NAV_TAKEOFF item and command where they enter."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, Result
from autopilot.vehicle import Mode
from tests.fakes import Harness, World
from tests.unit.test_link_protocol import Gcs
from tests.unit.test_vehicle import home_item, wp

HAND = {"TKOFF_THR_MINACC": 8.0, "TKOFF_THR_MINSPD": 4.0}  # a hand launch: below the throw's 10 m/s^2
SETTLE_S = 12.0  # the GPS checks hold home 10 s for a parked fix


def parked(params: dict | None = None, mode: str = "AUTO") -> Harness:
    """On the ground at home, disarmed, home set."""
    cfg = {"vehicle": {"auto_arm": False, "initial_mode": mode}, "params": {"set": HAND | (params or {})}}
    h = Harness(cfg, World(on_ground=True))
    h.run(SETTLE_S)
    assert h.vehicle.nav.home is not None
    return h


def takeoff_item(alt_m: float = 40.0, pitch_deg: float = 12.0, **kw) -> MissionItem:
    return MissionItem(1, Cmd.NAV_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT_INT, param1=pitch_deg, alt_m=alt_m, **kw)


def armed_with_takeoff_mission(params: dict | None = None, alt_m: float = 40.0) -> Harness:
    h = parked(params)
    v = h.vehicle
    v.load_mission(Mission.from_items([home_item(), takeoff_item(alt_m), wp(h, 2, 1500.0, 0.0, 60.0)]))
    assert v.arm() == (True, "armed")
    return h


def throttle(h: Harness) -> float:
    return (h.null.servos.pulses_us[2] - 1000.0) / 1000.0


class Recorder:
    """Runs the harness and keeps what each cycle flew."""

    def __init__(self, h: Harness) -> None:
        self.h, self.rows = h, []

    def run(self, seconds: float) -> None:
        h, v = self.h, self.h.vehicle
        for _ in range(round(seconds / 0.01)):
            h.run(0.01)
            w = h.world
            self.rows.append(
                (h.now_us * 1e-6, w.alt_m, w.bank_rad, throttle(h), v.demands.pitch_rad, v.missions.index, w.sliding)
            )


# --- launch detection -----------------------------------------------------------------------------
def test_armed_on_the_ground_the_throttle_stays_idle_until_a_throw_is_detected():
    h = armed_with_takeoff_mission()
    h.run(20.0)  # no launch: nothing happens
    assert throttle(h) == 0.0 and h.world.on_ground and h.vehicle.missions.index == 1
    assert not any("Triggered" in e for e in h.events)
    h.world.launch()  # thrown by hand: 10 m/s^2 for 1 s
    rec = Recorder(h)
    rec.run(1.0)
    assert any(e.startswith("Triggered AUTO") for e in h.events)
    assert h.vehicle.flight_mode.control == "tecs" and throttle(h) == 1.0


def test_a_thrown_takeoff_climbs_wings_level_at_full_throttle_then_flies_on_to_the_next_item():
    h = armed_with_takeoff_mission()
    v, p = h.vehicle, h.vehicle.params
    h.world.launch()
    rec = Recorder(h)
    rec.run(30.0)
    t0 = next(r[0] for r in rec.rows if r[3] > 0.0)  # the trigger
    for t, alt, bank, thr, pitch, index, sliding in rec.rows:
        assert not sliding, f"touched the ground at {t:.2f} s"
        if 0.0 <= t - t0 < p["TKOFF_THR_MAX_T"]:
            assert thr == 1.0, f"throttle {thr} at {t - t0:.2f} s after the trigger"
        if index == 1 and alt < p["TKOFF_LVL_ALT"]:
            assert abs(bank) <= math.radians(p["LEVEL_ROLL_LIMIT"]) + 0.01, (
                f"bank {math.degrees(bank):.1f} at {alt:.1f} m"
            )
        if index == 1 and thr > 0.0 and alt < 30.0:  # before the level-off
            assert pitch >= math.radians(12.0) - 1e-9, f"pitch {math.degrees(pitch):.1f} at {alt:.1f} m"
    assert any(e.startswith("Holding course 0") for e in h.events)
    assert any(e.startswith("Takeoff level-off starting") for e in h.events)
    assert any(e.startswith("Takeoff complete at 4") for e in h.events)
    assert v.missions.index == 2 and 1 in v.missions.history
    assert h.world.alt_m > 45.0 and v.demands.alt_rel_m == 60.0 and v.demands.pitch_min_rad is None


def test_a_catapult_launch_is_detected_after_its_delay():
    h = armed_with_takeoff_mission({"TKOFF_THR_MINACC": 12.0, "TKOFF_THR_DELAY": 0.5})
    h.world.launch(accel_mps2=15.0, duration_s=2.0)
    h.run(0.5)
    assert throttle(h) == 0.0  # the delay runs
    h.run(1.0)
    assert any(e.startswith("Triggered AUTO") for e in h.events) and throttle(h) == 1.0
    h.run(15.0)
    assert h.world.alt_m > 20.0


def test_a_nose_down_throw_is_a_bad_launch_and_the_motor_never_starts():
    h = armed_with_takeoff_mission()
    h.world.launch(pitch_deg=-40.0)
    rec = Recorder(h)
    rec.run(5.0)
    assert "Bad launch AUTO" in h.events
    assert all(r[3] == 0.0 for r in rec.rows) and not any("Triggered" in e for e in h.events)
    assert h.world.on_ground or h.world.sliding


def test_a_throw_too_slow_for_tkoff_thr_minspd_times_out_and_the_motor_stays_idle():
    h = armed_with_takeoff_mission({"TKOFF_THR_MINSPD": 8.0, "TKOFF_THR_MINACC": 5.0})
    h.world.launch(accel_mps2=10.0, duration_s=0.4)  # 4 m/s
    rec = Recorder(h)
    rec.run(4.0)
    assert "Timeout AUTO" in h.events and all(r[3] == 0.0 for r in rec.rows)


def test_without_launch_detection_the_throttle_opens_at_once_and_tkoff_timeout_disarms_a_belly_that_cannot_roll():
    h = armed_with_takeoff_mission({"TKOFF_THR_MINACC": 0.0, "TKOFF_THR_MINSPD": 0.0, "TKOFF_TIMEOUT": 5.0})
    h.run(0.5)
    assert any(e.startswith("Triggered AUTO") for e in h.events) and throttle(h) == 1.0
    h.run(6.0)
    v = h.vehicle
    assert any(e.startswith("Takeoff timeout") for e in h.events)
    assert not v.armed and throttle(h) == 0.0 and v.missions.index == 1


def test_a_takeoff_restarts_its_launch_check_after_a_disarm():
    h = armed_with_takeoff_mission()
    h.run(1.0)
    assert h.vehicle.disarm() == (True, "disarmed")
    h.world.launch()
    h.run(2.0)
    assert not any("Triggered" in e for e in h.events) and throttle(h) == 0.0


# --- TAKEOFF mode --------------------------------------------------------------------------------
def test_takeoff_mode_waits_for_the_throw_climbs_to_tkoff_alt_and_orbits_tkoff_dist_ahead():
    h = parked({"TKOFF_ALT": 30.0, "TKOFF_DIST": 300.0}, mode="TAKEOFF")
    v = h.vehicle
    assert v.mode == Mode.TAKEOFF and v.arm()[0]
    h.run(3.0)
    assert throttle(h) == 0.0
    h.world.launch()
    h.run(25.0)
    assert any(e.startswith("Triggered TAKEOFF") for e in h.events)
    assert any(e.startswith("Takeoff done at") for e in h.events)
    target = v.flight_mode.shown_target()
    assert target is not None and abs(target[0] - 300.0) < 5.0 and abs(target[1]) < 5.0
    h.run(40.0)
    assert abs(v.nav.alt_rel_m - 30.0) < 4.0 and v.mode == Mode.TAKEOFF
    assert abs(math.dist(v.here_ne(), target) - v.params["LOITER_RAD"]) < 20.0


def test_nav_takeoff_command_enters_takeoff_mode_with_its_altitude(tmp_path):
    cfg = {"vehicle": {"auto_arm": False}, "params": {"set": HAND}}
    g = Gcs(tmp_path, cfg, World(on_ground=True), seconds=SETTLE_S)
    try:
        ack = g.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 25.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        v = g.v
        assert v.mode == Mode.TAKEOFF and v.demands.alt_rel_m == 25.0
        ack = g.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 25.0)
        assert ack.result == mavlink.MAV_RESULT_DENIED  # already taking off
        assert g.v.takeoff(-5.0)[0] is False and g.v.takeoff(math.inf)[0] is False
    finally:
        g.close()


# --- the item where it enters ---------------------------------------------------------------------
def test_nav_takeoff_is_accepted_at_upload_with_a_nan_yaw_and_refused_with_a_bad_pitch_or_frame():
    ok = [home_item(), takeoff_item(param4=math.nan)]
    assert len(Mission.from_items(ok)) == 2
    for bad, result in (
        (takeoff_item(pitch_deg=120.0), Result.INVALID_PARAM1),
        (takeoff_item(alt_m=-3.0), Result.INVALID_PARAM7),
        (MissionItem(1, Cmd.NAV_TAKEOFF, Frame.GLOBAL_TERRAIN_ALT_INT, alt_m=30.0), Result.UNSUPPORTED_FRAME),
        (takeoff_item(param3=math.nan), Result.INVALID),
    ):
        with pytest.raises(MissionError) as err:
            Mission.from_items([home_item(), bad])
        assert err.value.result == result


# --- on the ground -----------------------------------------------------------------------------
def test_armed_on_the_ground_an_automatic_mode_keeps_the_throttle_idle_until_the_aircraft_moves():
    h = parked()
    v = h.vehicle
    v.load_mission(Mission.from_items([home_item(), wp(h, 1, 1500.0, 0.0, 60.0)]))  # no takeoff item
    assert v.arm()[0]
    h.run(10.0)
    assert throttle(h) == 0.0 and v.throttle_suppressed()
    h.world.launch()
    h.run(1.0)
    assert not v.throttle_suppressed() and throttle(h) > 0.5
    h.run(20.0)
    assert h.world.alt_m > 20.0


def test_the_pilot_has_the_throttle_on_the_ground_in_a_stick_mode():
    sticks = (1500, 1500, 1900, 1500, 1500, 1500, 1500, 1500)
    cfg = {"vehicle": {"auto_arm": False, "initial_mode": "FBWA"}, "params": {"set": {"FLTMODE_CH": 0}}}
    h = Harness(cfg, World(on_ground=True, rc=(sticks, True)))
    h.run(SETTLE_S)
    assert h.vehicle.arm()[0]
    h.run(0.5)
    assert throttle(h) > 0.7


@pytest.mark.parametrize("mode", [Mode.RTL, Mode.LOITER, Mode.GUIDED, Mode.CIRCLE])
def test_arming_is_refused_in_a_mode_that_would_climb_away(mode):
    h = parked()
    v = h.vehicle
    assert v.set_mode(mode)[0]
    ok, text = v.arm()
    assert not ok and f"mode {mode.name} not armable" in text and not v.armed
    assert v.arm(force=True)[0]


def test_arming_is_refused_with_a_landing_sequence_that_rtl_autoland_would_never_fly():
    h = parked()
    v = h.vehicle
    land_start = MissionItem(2, Cmd.DO_LAND_START, Frame.MISSION)
    v.load_mission(Mission.from_items([home_item(), takeoff_item(), land_start, wp(h, 3, 0.0, 0.0, 0.0, Cmd.NAV_LAND)]))
    ok, text = v.arm()
    assert not ok and "RTL_AUTOLAND" in text
    v.params.set("RTL_AUTOLAND", 2.0)
    assert v.arm() == (True, "armed")


def test_after_an_auto_disarm_the_ground_keeps_the_throttle_idle_when_armed_again():
    h = armed_with_takeoff_mission()
    h.world.launch()
    h.run(20.0)
    v = h.vehicle
    assert v.disarm(force=True)[0] and v.mission.items[1].command == Cmd.NAV_TAKEOFF
    w = h.world
    w.alt_m, w.sliding, w.on_ground, w.airspeed_mps = 0.0, False, True, 0.0  # back on the ground
    h.run(5.0)
    assert v.arm()[0]
    assert v.throttle_suppressed() or v.flight_mode.control == "attitude"
    h.run(2.0)
    assert throttle(h) == 0.0
