"""A pymavlink-scripted ground station against the real daemon flying SITL in real time."""

import time

import pytest
from pymavlink import mavutil

from tests.conftest import recv, upload

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

M = mavutil.mavlink


@pytest.fixture(scope="module")
def gcs(sitl_session):
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{sitl_session.gcs_port}", source_system=255, source_component=190
    )
    hb = conn.wait_heartbeat(timeout=15)
    assert hb is not None, "no heartbeat from the daemon"
    yield conn
    conn.close()


def collect(conn, kinds, seconds):
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kinds, blocking=True, timeout=0.1)
        if msg is not None:
            out.append(msg)
    return out


def send_heartbeat(conn):
    conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def command(conn, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return recv(conn, "COMMAND_ACK", condition=lambda m: m.command == cmd)


def test_heartbeat_is_an_arduplane_fixed_wing_in_auto(gcs):
    send_heartbeat(gcs)
    hb = recv(gcs, "HEARTBEAT", condition=lambda m: m.custom_mode != 16)
    assert hb.type == M.MAV_TYPE_FIXED_WING and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 10 and hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.parametrize(
    "kind",
    [
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "VFR_HUD",
        "SYS_STATUS",
        "GPS_RAW_INT",
        "NAV_CONTROLLER_OUTPUT",
        "SERVO_OUTPUT_RAW",
        "RC_CHANNELS",
        "MISSION_CURRENT",
        "SCALED_PRESSURE",
        "RAW_IMU",
    ],
)
def test_streams_telemetry(gcs, kind):
    msg = recv(gcs, kind)
    assert msg is not None, f"no {kind}"
    if kind == "VFR_HUD":  # within ARSPD_MIN..ARSPD_MAX: the law slows for its curves (the join's turn)
        assert 10.5 < msg.airspeed < 24.5
    if kind == "SYS_STATUS":
        gps = M.MAV_SYS_STATUS_SENSOR_GPS
        assert msg.onboard_control_sensors_present & gps and msg.onboard_control_sensors_health & gps


def test_full_parameter_list_arrives(gcs):
    gcs.mav.param_request_list_send(1, 1)
    first = recv(gcs, "PARAM_VALUE")
    names = {first.param_id}
    deadline = time.monotonic() + 5
    while len(names) < first.param_count and time.monotonic() < deadline:
        msg = recv(gcs, "PARAM_VALUE", timeout=1.0)
        if msg:
            names.add(msg.param_id)
    assert len(names) == first.param_count > 50


def test_param_set_takes_effect_and_out_of_range_is_refused_with_a_reason(gcs):
    gcs.mav.param_set_send(1, 1, b"LYA_K_S", 1.75, M.MAV_PARAM_TYPE_REAL32)
    ok = recv(gcs, "PARAM_VALUE", condition=lambda m: m.param_id == "LYA_K_S")
    assert ok.param_value == pytest.approx(1.75)
    gcs.mav.param_set_send(1, 1, b"LYA_K_S", 500.0, M.MAV_PARAM_TYPE_REAL32)
    seen = collect(gcs, ["PARAM_VALUE", "STATUSTEXT"], 2.0)
    values = [m.param_value for m in seen if m.get_type() == "PARAM_VALUE" and m.param_id == "LYA_K_S"]
    texts = [m.text for m in seen if m.get_type() == "STATUSTEXT"]
    assert values and all(v == pytest.approx(1.75) for v in values)
    assert any("Refused" in t and "LYA_K_S" in t for t in texts), texts
    gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    assert recv(gcs, "STATUSTEXT", condition=lambda m: "Unknown parameter" in m.text)


def home_of(gcs):
    pos = recv(gcs, "GLOBAL_POSITION_INT")
    return pos.lat, pos.lon


def waypoint(lat, lon, alt=100.0, command=M.MAV_CMD_NAV_WAYPOINT, p1=0.0):
    return (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, p1, 0.0, 0.0, 0.0, lat, lon, alt)


def test_mission_upload_download_and_a_bad_item_keeps_the_old_mission(gcs):
    lat, lon = home_of(gcs)
    items = [
        waypoint(lat, lon, 0.0),
        waypoint(lat + 60000, lon),
        waypoint(lat + 60000, lon + 60000),
        waypoint(lat, lon + 60000, command=M.MAV_CMD_NAV_LOITER_UNLIM),
    ]
    ack = upload(gcs, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    bad = items[:2] + [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 31337, 0, 0, 0, 0, lat, lon, 100.0)]
    ack = upload(gcs, bad)
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    gcs.mav.mission_request_list_send(1, 1, 0)
    count = recv(gcs, "MISSION_COUNT")
    assert count.count == 4
    gcs.mav.mission_request_int_send(1, 1, 3, 0)
    item = recv(gcs, "MISSION_ITEM_INT", condition=lambda m: m.seq == 3)
    assert item.command == M.MAV_CMD_NAV_LOITER_UNLIM and item.y == lon + 60000
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, 0)


def test_commands_get_true_acks_and_unknown_ones_unsupported(gcs):
    assert command(gcs, 31000).result == M.MAV_RESULT_UNSUPPORTED
    assert command(gcs, M.MAV_CMD_DO_CHANGE_SPEED, 0, 99.0).result == M.MAV_RESULT_DENIED
    assert command(gcs, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == M.MAV_RESULT_ACCEPTED
    version = recv(gcs, "AUTOPILOT_VERSION")
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert command(gcs, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    assert recv(gcs, "HOME_POSITION") is not None


def test_set_message_interval_changes_the_stream_rate(gcs):
    ack = command(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SCALED_PRESSURE, 50_000)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    collect(gcs, ["SCALED_PRESSURE"], 0.5)
    n = len(collect(gcs, ["SCALED_PRESSURE"], 2.0))
    assert 30 <= n <= 50, f"{n} SCALED_PRESSURE in 2 s at 20 Hz"
    command(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SCALED_PRESSURE, 0)


def test_ping_and_timesync_are_answered(gcs):
    gcs.mav.ping_send(123456, 7, 0, 0)
    assert recv(gcs, "PING", condition=lambda m: m.seq == 7 and m.time_usec == 123456)
    gcs.mav.timesync_send(0, 987654321)
    assert recv(gcs, "TIMESYNC", condition=lambda m: m.ts1 == 987654321 and m.tc1 != 0)


def test_mode_changes_from_the_gcs_and_back_to_auto(gcs):
    ack = command(gcs, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 12)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert recv(gcs, "HEARTBEAT", condition=lambda m: m.custom_mode == 12)
    assert command(gcs, M.MAV_CMD_DO_SET_MODE, 1, 99).result == M.MAV_RESULT_DENIED
    gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 11)
    assert recv(gcs, "HEARTBEAT", condition=lambda m: m.custom_mode == 11)
    assert command(gcs, M.MAV_CMD_MISSION_START, 1).result == M.MAV_RESULT_ACCEPTED
    assert recv(gcs, "HEARTBEAT", condition=lambda m: m.custom_mode == 10)


def test_rc_override_flies_fbwa_from_a_joystick(gcs):
    assert command(gcs, M.MAV_CMD_DO_SET_MODE, 1, 5).result == M.MAV_RESULT_ACCEPTED
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3.0:
        gcs.mav.rc_channels_override_send(1, 1, 1900, 1500, 1600, 1500, 0, 0, 0, 0)
        time.sleep(0.05)
    att = collect(gcs, ["ATTITUDE"], 0.5)[-1]
    assert att.roll > 0.15, "full right stick should bank right in FBWA"
    assert command(gcs, M.MAV_CMD_DO_SET_MODE, 1, 10).result == M.MAV_RESULT_ACCEPTED
