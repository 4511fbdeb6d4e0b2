"""Landing, in process: NAV_LAND's stages over the fake world's ground, the belly touchdown
and slide, landing detection and the auto-disarm, go-arounds at every stage, the landing
sequence (DO_LAND_START) from an RTL, a command, the battery and the fence, the failsafes
during a takeoff and a landing, and what the ground station is told."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.streams import STREAM_BY_NAME
from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, Result
from autopilot.vehicle import Mode
from autopilot.vehicle.landing import Stage
from autopilot.vehicle.modes import ModeReason
from tests.fakes import Harness, World
from tests.unit.test_link_protocol import Gcs
from tests.unit.test_takeoff import SETTLE_S, throttle
from tests.unit.test_vehicle import home_item, wp

M = mavlink
FAST = {"LAND_DISARMDELAY": 5.0}
START_N = -1200.0  # the aircraft starts 1.2 km south of the land point (home), flying north


def in_the_air(params: dict | None = None, battery: bool = False, rc: tuple | None = None) -> Harness:
    """Home set on the ground, then flying north at 30 m from START_N."""
    cfg = {"params": {"set": FAST | (params or {})}}
    h = Harness(cfg, World(on_ground=True, rc=rc), battery=battery)
    h.run(SETTLE_S)
    w = h.world
    w.on_ground, w.alt_m, w.airspeed_mps, w.north_m = False, 30.0, 17.0, START_N
    h.run(2.0)
    return h


def land_mission(h: Harness, land_start: bool = False, abort_alt: float = 40.0) -> Mission:
    items = [home_item()]
    if land_start:
        items.append(MissionItem(1, Cmd.DO_LAND_START, Frame.MISSION))
    items.append(wp(h, len(items), -700.0, 0.0, 30.0))
    items.append(wp(h, len(items), 0.0, 0.0, 0.0, Cmd.NAV_LAND, param1=abort_alt))
    return Mission.from_items(items)


def landing_of(h: Harness):
    return h.vehicle.flight_mode.current_landing()


def run_to_stage(h: Harness, stage: Stage, seconds: float = 120.0) -> None:
    assert h.run_until(lambda: (L := landing_of(h)) is not None and L.stage == stage, seconds), f"no {stage.name}"


def landed_state(h: Harness) -> int:
    return STREAM_BY_NAME["EXTENDED_SYS_STATE"].build(h.daemon.adapter.core, h.now_us).landed_state


def heartbeat_state(h: Harness) -> int:
    return STREAM_BY_NAME["HEARTBEAT"].build(h.daemon.adapter.core, h.now_us).system_status


# --- the stages ---------------------------------------------------------------------------------
def test_a_landing_flies_its_stages_touches_down_on_the_belly_slides_to_rest_and_disarms():
    h = in_the_air()
    v, p = h.vehicle, h.vehicle.params
    v.load_mission(land_mission(h))
    run_to_stage(h, Stage.NORMAL)
    assert landed_state(h) == M.MAV_LANDED_STATE_LANDING and heartbeat_state(h) == M.MAV_STATE_ACTIVE
    run_to_stage(h, Stage.APPROACH)
    h.run(1.0)
    assert v.demands.airspeed_mps == (p["ARSPD_MIN"] + p["TRIM_ARSPD"]) / 2.0  # TECS_LAND_ARSPD -1
    run_to_stage(h, Stage.FINAL)
    assert v.nav.alt_rel_m <= p["LAND_FLARE_ALT"] + 0.5
    level = math.radians(p["LEVEL_ROLL_LIMIT"])
    assert h.run_until(lambda: h.world.touchdown is not None, 30.0)
    while h.world.sliding or not h.world.on_ground:  # the flare and the slide: throttle cut, wings level
        assert throttle(h) == 0.0 and abs(v.demands.roll_rad) <= level + 1e-9
        assert v.demands.pitch_rad >= math.radians(p["LAND_PITCH_DEG"]) - 1e-9
        h.run(0.1)
    north, east, sink, airspeed = h.world.touchdown
    assert -40.0 <= north <= 40.0 and abs(east) <= 5.0, h.world.touchdown
    assert sink <= 1.5 and airspeed < 13.0, h.world.touchdown
    assert h.run_until(lambda: not v.is_flying(), 10.0)
    assert v.armed and landed_state(h) == M.MAV_LANDED_STATE_ON_GROUND
    assert heartbeat_state(h) == M.MAV_STATE_STANDBY
    stopped = h.now_us
    assert h.run_until(lambda: not v.armed, 10.0)
    assert "Auto disarmed" in h.events
    assert 4.0 <= (h.now_us - stopped) * 1e-6 <= 6.0  # LAND_DISARMDELAY after it stopped flying
    assert len(v.mission) == 3 and v.missions.index == 2 and v.mode == Mode.AUTO  # the mission stays
    assert any("Flare" in text for _, _, text in v.event_log)


def test_a_head_wind_on_final_raises_the_approach_airspeed_and_the_touchdown_stays_near_the_point():
    """LAND_WIND_COMP: half the 6 m/s head wind on the approach, up to TRIM_ARSPD; without it
    the flare, short of ground speed, comes down over 45 m short of the land point."""
    h = in_the_air()
    v, p = h.vehicle, h.vehicle.params
    h.world.wind_ne_mps = (-6.0, 0.0)  # from the north: a head wind on the approach north
    v.load_mission(land_mission(h))
    run_to_stage(h, Stage.APPROACH, 300.0)
    assert h.run_until(lambda: abs(v.nav.wind_ne_mps[0] + 6.0) < 0.5, 60.0)
    h.run(1.0)
    base = (p["ARSPD_MIN"] + p["TRIM_ARSPD"]) / 2.0
    assert v.demands.airspeed_mps == pytest.approx(min(base + 0.5 * -v.nav.wind_ne_mps[0], p["TRIM_ARSPD"]))
    assert v.demands.airspeed_mps > base
    assert h.run_until(lambda: h.world.touchdown is not None, 300.0)
    north, east, sink, _ = h.world.touchdown
    assert -40.0 <= north <= 40.0 and abs(east) <= 5.0 and sink <= 1.5, h.world.touchdown


def test_without_land_disarmdelay_the_aircraft_stays_armed_on_the_ground():
    h = in_the_air({"LAND_DISARMDELAY": 0.0})
    h.vehicle.load_mission(land_mission(h))
    assert h.run_until(lambda: h.world.on_ground, 150.0)
    h.run(10.0)
    assert h.vehicle.armed and throttle(h) == 0.0 and not h.vehicle.is_flying()


# --- go-arounds ----------------------------------------------------------------------------------
@pytest.mark.parametrize("stage", [Stage.NORMAL, Stage.APPROACH, Stage.FINAL])
def test_a_go_around_at_any_stage_climbs_to_the_abort_altitude_and_the_mission_goes_on(stage):
    h = in_the_air()
    v = h.vehicle
    v.load_mission(land_mission(h, abort_alt=40.0))
    run_to_stage(h, stage)
    assert v.go_around(None) == (True, "go-around")
    assert landing_of(h).stage == Stage.ABORT and v.flight_mode.control == "tecs"
    assert v.go_around(None)[0] is False  # already going around
    h.run(1.0)
    assert throttle(h) > 0.9 and v.demands.pitch_min_rad == pytest.approx(math.radians(10.0))
    assert h.run_until(lambda: any(e.startswith("Go-around done") for e in h.events), 60.0)
    assert v.nav.alt_rel_m >= 37.0 and h.world.touchdown is None
    assert v.missions.index == 1 and landing_of(h) is None  # the waypoint before the landing again
    run_to_stage(h, Stage.APPROACH, 200.0)  # and the approach is flown again


def test_a_go_around_resumes_at_the_do_land_start_and_is_refused_once_landed():
    h = in_the_air()
    v = h.vehicle
    v.load_mission(land_mission(h, land_start=True))
    run_to_stage(h, Stage.APPROACH)
    assert v.go_around(50.0)[0]
    assert h.run_until(lambda: landing_of(h) is None, 60.0)
    assert v.missions.index == 1 and v.nav.alt_rel_m >= 47.0  # at the DO_LAND_START
    assert h.run_until(lambda: h.world.on_ground, 300.0)
    assert h.run_until(lambda: not v.is_flying(), 10.0)
    assert v.go_around(None) == (False, "landed: no go-around")
    assert v.go_around(math.nan)[0] is False


def test_the_throttle_stick_above_90_percent_aborts_a_landing_with_land_abort_thr():
    sticks = (1500, 1500, 1100, 1500, 1000, 1500, 1500, 1500)  # CH5 low: AUTO, throttle low
    h = in_the_air({"LAND_ABORT_THR": 1, "FLTMODE_CH": 5, "FLTMODE1": 10}, rc=(sticks, True))
    v = h.vehicle
    v.load_mission(land_mission(h))
    run_to_stage(h, Stage.APPROACH)
    h.world.rc = ((1500, 1500, 1890, 1500, 1000, 1500, 1500, 1500), True)
    h.run(0.2)
    assert landing_of(h).stage == Stage.ABORT and any(e.startswith("Landing aborted") for e in h.events)


def test_the_go_around_command_answers_denied_when_not_landing(tmp_path):
    g = Gcs(tmp_path)
    try:
        ack = g.command(M.MAV_CMD_DO_GO_AROUND, 0)
        assert ack.result == M.MAV_RESULT_DENIED
        ack = g.command(M.MAV_CMD_DO_LAND_START)
        assert ack.result == M.MAV_RESULT_DENIED and "Unable to start landing sequence" in g.h.events
    finally:
        g.close()


# --- the landing sequence -------------------------------------------------------------------------
def test_an_rtl_with_rtl_autoland_2_jumps_to_the_nearest_do_land_start():
    h = in_the_air({"RTL_AUTOLAND": 2})
    v = h.vehicle
    v.load_mission(land_mission(h, land_start=True))
    assert v.set_mode(Mode.RTL)[0]
    h.run(0.1)
    assert v.mode == Mode.AUTO and v.missions.index >= 2 and "Landing sequence start" in h.events
    run_to_stage(h, Stage.APPROACH)


def test_an_rtl_with_rtl_autoland_1_lands_once_home_at_the_rtl_altitude():
    h = in_the_air({"RTL_AUTOLAND": 1, "ALT_HOLD_RTL": 30.0})
    v = h.vehicle
    v.load_mission(land_mission(h, land_start=True))
    assert v.set_mode(Mode.RTL)[0]
    h.run(5.0)
    assert v.mode == Mode.RTL  # still far from home
    assert h.run_until(lambda: v.mode == Mode.AUTO, 150.0)
    assert math.dist(v.here_ne(), (0.0, 0.0)) <= 1.5 * v.params["LOITER_RAD"] + 5.0


def test_an_rtl_without_a_landing_sequence_orbits_home():
    h = in_the_air({"RTL_AUTOLAND": 2})
    v = h.vehicle
    v.load_mission(Mission.from_items([home_item(), wp(h, 1, 0.0, 800.0, 30.0)]))
    assert v.set_mode(Mode.RTL)[0]
    h.run(1.0)
    assert v.mode == Mode.RTL and "Unable to start landing sequence" in h.events


def test_the_do_land_start_command_flies_the_landing(tmp_path):
    cfg = {"params": {"set": FAST}}
    g = Gcs(tmp_path, cfg, World(alt_m=30.0))
    try:
        g.v.load_mission(land_mission(g.h, land_start=True))
        assert g.v.set_mode(Mode.LOITER)[0]
        ack = g.command(M.MAV_CMD_DO_LAND_START)
        assert ack.result == M.MAV_RESULT_ACCEPTED and g.v.mode == Mode.AUTO and g.v.missions.index == 1
    finally:
        g.close()


def test_the_battery_land_action_lands_in_the_air_and_rtls_without_a_sequence():
    for land_start, mode in ((True, Mode.AUTO), (False, Mode.RTL)):
        h = in_the_air(
            {"BATT_MONITOR": 4, "BATT_CRT_VOLT": 10.5, "BATT_FS_CRT_ACT": 2, "BATT_LOW_TIMER": 1.0}, battery=True
        )
        v = h.vehicle
        v.load_mission(land_mission(h, land_start=land_start))
        if land_start:
            v.set_mode(Mode.LOITER)
        h.world.battery = (9.9, 20.0)
        h.run(3.0)
        assert v.mode == mode and v.modes.reason == ModeReason.BATTERY_FAILSAFE, (land_start, v.mode)


def test_the_fence_autoland_action_flies_the_landing_sequence():
    h = in_the_air({"FENCE_ENABLE": 1, "FENCE_TYPE": 1, "FENCE_ALT_MAX": 20.0, "FENCE_ACTION": 8})
    v = h.vehicle
    v.load_mission(land_mission(h, land_start=True))
    v.set_mode(Mode.LOITER)
    h.run(2.0)
    assert v.mode == Mode.AUTO and v.modes.reason == ModeReason.FENCE_BREACHED
    index = v.missions.index
    h.run(3.0)
    assert v.missions.index >= index  # the fence does not restart the sequence at each check


# --- failsafes in a takeoff and a landing, and on the ground ---------------------------------------
def test_a_gcs_failsafe_waits_through_the_landing():
    h = in_the_air({"FS_GCS_ENABL": 1})
    v = h.vehicle
    v.load_mission(land_mission(h))
    while (L := landing_of(h)) is None or L.stage != Stage.APPROACH:  # the ground station is there
        v.gcs_heartbeat(h.now_us)
        h.run(0.5)
    h.run(v.params["FS_LONG_TMO"] + 1.0)
    assert v.failsafes.is_active("gcs") and v.mode == Mode.AUTO  # no RTL out of a landing
    assert h.run_until(lambda: not v.armed, 150.0)


def test_an_rc_loss_in_the_landing_changes_nothing_and_it_lands():
    sticks = (1500, 1500, 1100, 1500, 1000, 1500, 1500, 1500)  # CH5 low: AUTO
    h = in_the_air({"FLTMODE_CH": 5, "FLTMODE1": 10}, rc=(sticks, True))
    v = h.vehicle
    v.load_mission(land_mission(h))
    run_to_stage(h, Stage.APPROACH)
    h.world.rc = (sticks, False)
    h.run(v.params["FS_LONG_TMO"] + 1.0)
    assert v.failsafes.is_active("rc_long") and v.mode == Mode.AUTO
    assert h.run_until(lambda: not v.armed, 150.0) and h.world.touchdown is not None


def test_a_takeoff_reports_on_the_ground_then_taking_off_then_in_the_air():
    from tests.unit.test_takeoff import armed_with_takeoff_mission

    h = armed_with_takeoff_mission()
    h.run(1.0)
    assert landed_state(h) == M.MAV_LANDED_STATE_ON_GROUND and heartbeat_state(h) == M.MAV_STATE_STANDBY
    h.world.launch()
    h.run(2.0)
    assert landed_state(h) == M.MAV_LANDED_STATE_TAKEOFF and heartbeat_state(h) == M.MAV_STATE_ACTIVE
    assert h.run_until(lambda: h.vehicle.missions.index == 2, 40.0)
    h.run(0.5)
    assert landed_state(h) == M.MAV_LANDED_STATE_IN_AIR


def test_gps_loss_on_final_still_lands():
    h = in_the_air()
    v = h.vehicle
    v.load_mission(land_mission(h))
    run_to_stage(h, Stage.APPROACH)
    assert h.run_until(lambda: v.nav.alt_rel_m < 8.0, 60.0)
    h.world.gps = False
    assert h.run_until(lambda: h.world.touchdown is not None, 30.0)
    north, east, sink, _ = h.world.touchdown
    assert -60.0 <= north <= 60.0 and abs(east) <= 10.0 and sink <= 2.0, h.world.touchdown


def test_a_gcs_failsafe_in_the_takeoff_waits_on_the_ground_and_until_the_climb_is_done():
    from tests.unit.test_takeoff import HAND, takeoff_item

    cfg = {"vehicle": {"auto_arm": False}, "params": {"set": HAND}}
    h = Harness(cfg, World(on_ground=True))
    h.run(SETTLE_S)
    v = h.vehicle
    v.load_mission(Mission.from_items([home_item(), takeoff_item(40.0), wp(h, 2, 1500.0, 0.0, 60.0)]))
    assert v.arm()[0]
    v.gcs_heartbeat(h.now_us)  # then the link goes silent while it waits on the hand
    h.run(v.params["FS_LONG_TMO"] + 1.0)
    assert v.failsafes.is_active("gcs") and v.mode == Mode.AUTO and throttle(h) == 0.0  # no climb on the ground
    h.world.launch()
    assert h.run_until(lambda: v.mode == Mode.RTL, 40.0)
    assert any(e.startswith("Takeoff complete") for e in h.events) and v.nav.alt_rel_m > 35.0


def test_a_critical_battery_on_the_ground_disarms_and_in_the_air_returns():
    from tests.unit.test_takeoff import HAND

    cfg = {
        "vehicle": {"auto_arm": False},
        "params": {
            "set": HAND
            | {
                "BATT_MONITOR": 4,
                "BATT_LOW_VOLT": 0.0,
                "BATT_CRT_VOLT": 10.5,
                "BATT_LOW_TIMER": 1.0,
                "BATT_FS_CRT_ACT": 1,
            }
        },
    }
    h = Harness(cfg, World(on_ground=True, battery=(12.0, 1.0)), battery=True)
    h.run(SETTLE_S)
    v = h.vehicle
    assert v.arm()[0]
    h.world.battery = (9.9, 1.0)
    h.run(3.0)
    assert not v.armed and v.mode == Mode.AUTO and "Battery failsafe on the ground: disarmed" in h.events
    air = in_the_air(
        {"BATT_MONITOR": 4, "BATT_CRT_VOLT": 10.5, "BATT_LOW_TIMER": 1.0, "BATT_FS_CRT_ACT": 1}, battery=True
    )
    air.world.battery = (9.9, 20.0)
    air.run(3.0)
    assert air.vehicle.mode == Mode.RTL and air.vehicle.armed


# --- the items where they enter --------------------------------------------------------------------
def test_nav_land_and_do_land_start_are_accepted_at_upload_and_a_bad_abort_altitude_refused():
    h = Harness()
    m = land_mission(h, land_start=True)
    assert [it.command for it in m.items[1:]] == [Cmd.DO_LAND_START, Cmd.NAV_WAYPOINT, Cmd.NAV_LAND]
    bad = wp(h, 1, 0.0, 0.0, 0.0, Cmd.NAV_LAND, param1=-5.0)
    with pytest.raises(MissionError) as err:
        Mission.from_items([home_item(), bad])
    assert err.value.result == Result.INVALID_PARAM1
