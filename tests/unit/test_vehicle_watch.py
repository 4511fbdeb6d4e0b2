"""The simulator's ear on the daemon's MAVLink: arming, flying, the disarm on the ground that ends a run."""

import socket

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.sim.vehicle_watch import VehicleWatch

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def pair(go_around_below_m=0.0):
    watch_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    watch_sock.bind(("127.0.0.1", 0))
    daemon = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    daemon.bind(("127.0.0.1", 0))
    daemon.settimeout(2.0)
    return VehicleWatch(watch_sock, go_around_below_m), daemon, watch_sock.getsockname()


def say(daemon, where, msg, component=mavlink.MAV_COMP_ID_AUTOPILOT1):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=component)
    daemon.sendto(msg.pack(mav), where)


def heartbeat(armed):
    return mavlink.MAVLink_heartbeat_message(1, 3, ARMED if armed else 0, 10, 4 if armed else 3, 3)


def landed(state):
    return mavlink.MAVLink_extended_sys_state_message(0, state)


def settle(watch, t_s):
    import time

    time.sleep(0.02)
    watch.poll(t_s)


def test_the_flight_is_over_once_the_daemon_that_flew_says_disarmed_on_the_ground():
    watch, daemon, where = pair()
    say(daemon, where, heartbeat(False))
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_ON_GROUND))
    settle(watch, 1.0)
    assert watch.armed_s is None and not watch.finished
    say(daemon, where, heartbeat(True))
    settle(watch, 10.0)
    assert watch.armed_s == 10.0 and not watch.finished  # armed on the ground: not a flight yet
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_IN_AIR))
    say(daemon, where, mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))  # not decoded
    settle(watch, 20.0)
    assert watch.flew and not watch.finished
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_ON_GROUND))
    settle(watch, 300.0)
    assert not watch.finished  # landed, still armed: the slide and the disarm delay
    say(daemon, where, heartbeat(False))
    settle(watch, 305.0)
    assert watch.finished and watch.finished_s == 305.0 and watch.disarmed_s == 305.0
    assert watch.armed_s == 10.0  # the first arming, kept


def test_a_daemon_disarmed_in_the_air_or_another_component_does_not_end_the_flight():
    watch, daemon, where = pair()
    say(daemon, where, heartbeat(True))
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_IN_AIR))
    say(daemon, where, heartbeat(False))
    settle(watch, 5.0)
    assert watch.flew and not watch.finished
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_ON_GROUND), component=mavlink.MAV_COMP_ID_CAMERA)
    settle(watch, 6.0)
    assert not watch.finished


def test_the_ground_station_command_goes_back_to_where_the_daemon_speaks_from():
    watch, daemon, where = pair()
    assert not watch.command(1.0, mavlink.MAV_CMD_DO_GO_AROUND, 20.0)  # nothing heard: nowhere to send
    say(daemon, where, heartbeat(True))
    settle(watch, 2.0)
    assert watch.command(2.0, mavlink.MAV_CMD_DO_GO_AROUND, 20.0)
    data = daemon.recv(512)
    msg = mavlink.MAVLink(None).parse_char(data)
    assert msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_DO_GO_AROUND and msg.param1 == 20.0
    assert watch.report()["commands_sent"] == [(2.0, mavlink.MAV_CMD_DO_GO_AROUND)]


def test_the_go_around_is_called_once_on_the_way_down_after_the_climb_out():
    watch, daemon, where = pair(go_around_below_m=8.0)
    say(daemon, where, heartbeat(True))
    settle(watch, 1.0)
    for t_s, height in ((10.0, 5.0), (20.0, 30.0), (60.0, 12.0)):  # the climb-out low, then high
        watch.observe(t_s, height, on_ground=False)
    assert watch.commands_sent == []
    watch.observe(70.0, 7.5, on_ground=False)
    watch.observe(71.0, 6.0, on_ground=False)
    assert watch.commands_sent == [(70.0, mavlink.MAV_CMD_DO_GO_AROUND)]
    msg = mavlink.MAVLink(None).parse_char(daemon.recv(512))
    assert msg.command == mavlink.MAV_CMD_DO_GO_AROUND


def test_a_daemon_restarted_in_the_air_saying_disarmed_on_the_ground_does_not_end_the_flight():
    watch, daemon, where = pair()
    say(daemon, where, heartbeat(True))
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_IN_AIR))
    watch.observe(20.0, 100.0, on_ground=False)
    time_s = 30.0
    say(daemon, where, heartbeat(False))  # kill -9, and the new daemon's first words, before it resumes
    say(daemon, where, landed(mavlink.MAV_LANDED_STATE_ON_GROUND))
    import time

    time.sleep(0.02)
    watch.observe(time_s, 100.0, on_ground=False)
    assert watch.flew and not watch.finished
    say(daemon, where, heartbeat(False))
    time.sleep(0.02)
    watch.observe(400.0, 0.0, on_ground=True)  # landed for real
    assert watch.finished
