"""The commands a ground station's fly view sends a fixed wing, through the link in process:
pause/continue, set the mission item, GUIDED altitude and position targets, servo and relay,
the reboot, the motor test and flight termination, each accepted or refused as ArduPlane."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import Cmd, Frame, MissionItem
from autopilot.vehicle import Mode
from tests.fakes import World
from tests.unit.test_link_protocol import Gcs
from tests.unit.test_mission_commands import at, home_item, load

M = mavlink
T = (1, 1)


def test_pause_loiters_where_it_is_and_holds_the_mission_continue_flies_on(gcs):
    h, v = gcs.h, gcs.v
    n0 = h.world.north_m
    load(h, [at(h, 1, n0 + 3000, 0), at(h, 2, n0 + 3000, 2000)])
    h.run(2.0)
    assert gcs.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 0).result == M.MAV_RESULT_ACCEPTED
    paused = (h.world.north_m, h.world.east_m)
    h.run(120.0)
    assert v.mode == Mode.AUTO and v.missions.index == 1
    assert ((h.world.north_m - paused[0]) ** 2 + (h.world.east_m - paused[1]) ** 2) ** 0.5 < 200.0
    assert gcs.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 1).result == M.MAV_RESULT_ACCEPTED
    assert h.run_until(lambda: 1 in v.missions.history, 300)


def test_pause_is_refused_outside_auto(gcs):
    gcs.v.set_mode(Mode.LOITER)
    assert gcs.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 0).result == M.MAV_RESULT_DENIED


def test_set_mission_current_by_command_and_by_message(gcs):
    h, v = gcs.h, gcs.v
    n0 = h.world.north_m
    load(h, [at(h, 1, n0 + 3000, 0), at(h, 2, n0 + 3000, 2000), at(h, 3, n0 + 6000, 2000)])
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3).result == M.MAV_RESULT_ACCEPTED
    assert v.missions.index == 3
    assert gcs.expect("MISSION_CURRENT", 1.5).seq == 3
    gcs.send(M.MAVLink_mission_set_current_message(*T, 2))
    h.run(0.2)
    assert v.missions.index == 2
    assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 9).result == M.MAV_RESULT_DENIED


def test_change_altitude_sets_the_guided_altitude_in_its_frame(gcs):
    h, v = gcs.h, gcs.v
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert gcs.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, 150, rel).result == M.MAV_RESULT_DENIED
    assert v.reposition(*h.latlon(h.world.north_m + 500, 0), 100.0, relative_alt=True)[0]
    assert gcs.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, 150, rel).result == M.MAV_RESULT_ACCEPTED
    assert v.demands.alt_rel_m == 150.0
    home_amsl = v.nav.home.alt0_m
    assert gcs.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, home_amsl + 90, M.MAV_FRAME_GLOBAL).result == M.MAV_RESULT_ACCEPTED
    assert v.demands.alt_rel_m == pytest.approx(90.0)
    assert h.run_until(lambda: abs(v.nav.alt_rel_m - 90.0) < 5.0, 120)


def _target(h, north_m: float, east_m: float, alt: float, mask: int = 0, frame: int = 6):
    lat, lon = h.latlon(north_m, east_m)
    return M.MAVLink_set_position_target_global_int_message(
        0, *T, frame, mask, round(lat * 1e7), round(lon * 1e7), alt, 0, 0, 0, 0, 0, 0, 0, 0
    )


def test_set_position_target_global_int_moves_the_guided_point_and_altitude(gcs):
    h, v = gcs.h, gcs.v
    gcs.send(_target(h, 800, 800, 120))
    h.run(0.2)
    assert v.mode == Mode.AUTO  # ignored outside GUIDED
    v.set_mode(Mode.GUIDED)
    gcs.send(_target(h, 800, 800, 120))
    h.run(0.2)
    assert v.guided.target == pytest.approx((800.0, 800.0), abs=1.0) and v.demands.alt_rel_m == 120.0
    xy_ignored = M.POSITION_TARGET_TYPEMASK_X_IGNORE | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    gcs.send(_target(h, 0, 0, 80, mask=xy_ignored))
    h.run(0.2)
    assert v.guided.target == pytest.approx((800.0, 800.0), abs=1.0) and v.demands.alt_rel_m == 80.0
    gcs.send(_target(h, 0, 0, 80, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT))
    h.run(0.2)
    assert any("Position target" in t for t in gcs.texts())


def test_servo_relay_and_repeat_commands_act_on_the_board_outputs(gcs):
    h = gcs.h
    assert gcs.command(M.MAV_CMD_DO_SET_SERVO, 7, 1800).result == M.MAV_RESULT_ACCEPTED
    h.run(0.1)
    assert h.null.servos.pulses_us[6] == 1800.0
    assert gcs.command(M.MAV_CMD_DO_SET_RELAY, 2, 1).result == M.MAV_RESULT_ACCEPTED
    assert h.null.relays.states[2]
    assert gcs.command(M.MAV_CMD_DO_REPEAT_SERVO, 5, 2000, 2, 1).result == M.MAV_RESULT_ACCEPTED
    h.run(3.0)
    assert h.null.servos.pulses_us[4] == 1500.0
    assert gcs.command(M.MAV_CMD_DO_SET_SERVO, 3, 1000).result == M.MAV_RESULT_FAILED  # the throttle
    assert gcs.command(M.MAV_CMD_DO_SET_RELAY, 1, 7).result == M.MAV_RESULT_DENIED


def test_change_speed_by_command_reads_its_type_and_throttle(gcs):
    v = gcs.v
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, -1, 60).result == M.MAV_RESULT_ACCEPTED
    assert v.params["TRIM_THR"] == pytest.approx(0.60) and v.airspeed_target == v.params["TRIM_ARSPD"]
    assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 13).result == M.MAV_RESULT_ACCEPTED
    assert v.min_groundspeed_mps == 13.0


def test_reboot_is_refused_armed_unless_forced_and_ends_the_loop(gcs):
    h = gcs.h
    assert gcs.v.armed
    assert gcs.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_FAILED
    assert not h.daemon.stop
    assert gcs.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, 20190226).result == M.MAV_RESULT_ACCEPTED
    assert h.daemon.stop


def test_a_disarmed_reboot_is_accepted(gcs):
    gcs.v.disarm(True)
    assert gcs.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_ACCEPTED
    assert gcs.h.daemon.stop


def test_motor_test_spins_the_throttle_on_the_ground_disarmed_for_its_time(tmp_path):
    g = Gcs(tmp_path, world=World(on_ground=True), seconds=6.0)
    try:
        h, v = g.h, g.v
        assert v.arm(True)[0]
        assert g.command(M.MAV_CMD_DO_MOTOR_TEST, 1, 0, 30, 2).result == M.MAV_RESULT_DENIED  # armed
        v.disarm(True)
        assert g.command(M.MAV_CMD_DO_MOTOR_TEST, 1, 0, 30, 2).result == M.MAV_RESULT_ACCEPTED
        h.run(0.5)
        thr = v.servo_channels[2]
        assert h.null.servos.pulses_us[2] == pytest.approx(thr.min_us + 0.3 * (thr.max_us - thr.min_us), abs=1.0)
        h.run(2.0)
        assert h.null.servos.pulses_us[2] == pytest.approx(thr.min_us, abs=1.0)
    finally:
        g.close()


def test_flight_termination_needs_afs_enable_and_cuts_the_throttle_surfaces_to_their_setting(gcs):
    h, v = gcs.h, gcs.v
    assert gcs.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == M.MAV_RESULT_DENIED
    v.params.set("AFS_ENABLE", 1.0)
    assert gcs.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == M.MAV_RESULT_ACCEPTED
    h.run(0.2)
    ail, elev, thr, rud = v.servo_channels
    assert h.null.servos.pulses_us[:4] == (ail.max_us, elev.max_us, thr.min_us, rud.max_us)
    assert "Flight terminated" in h.events


def test_flight_termination_is_refused_disarmed(gcs):
    gcs.v.params.set("AFS_ENABLE", 1.0)
    gcs.v.disarm(True)
    assert gcs.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == M.MAV_RESULT_DENIED


def test_a_mission_item_and_its_command_share_one_check(gcs):
    """DO_SET_SERVO's channel 0 is refused the same way by both."""
    assert gcs.command(M.MAV_CMD_DO_SET_SERVO, 0, 1500).result == M.MAV_RESULT_DENIED
    item = MissionItem(1, Cmd.DO_SET_SERVO, Frame.MISSION, 0.0, 1500.0)
    with pytest.raises(Exception, match="servo output 0"):
        item.validate(2)
    assert home_item().seq == 0
