"""The view's sans-IO side: MAVLink messages folded into the page's snapshot, and the
commands the page may send, checked where they enter."""

import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

pytest.importorskip("aiohttp")

from minave.view.server import COMMANDS, ViewServer  # noqa: E402
from minave.view.telemetry import LINK_LOST_S, Telemetry  # noqa: E402

MAV = M.MAVLink(None)


def _msg(cls, *args):
    msg = cls(*args)
    msg.pack(MAV)  # as it arrives: packed and parsed by pymavlink
    return MAV.decode(msg.get_msgbuf())


def _heartbeat(mode=10, armed=True, status=M.MAV_STATE_ACTIVE):
    return _msg(
        M.MAVLink_heartbeat_message,
        M.MAV_TYPE_FIXED_WING,
        M.MAV_AUTOPILOT_ARDUPILOTMEGA,
        128 if armed else 0,
        mode,
        status,
        3,
    )


def _param(name, value):
    return _msg(M.MAVLink_param_value_message, name.encode(), value, M.MAV_PARAM_TYPE_REAL32, 10, 0)


def test_heartbeats_give_mode_arming_and_the_link_until_it_is_silent():
    t = Telemetry()
    assert not t.snapshot(0.0)["link_ok"]
    t.ingest(_heartbeat(mode=12), 1.0)
    s = t.snapshot(1.5)
    assert s["link_ok"] and s["mode"] == "LOITER" and s["armed"]
    assert not t.snapshot(1.0 + LINK_LOST_S + 0.1)["link_ok"]


def test_a_critical_heartbeat_is_a_failsafe_with_the_last_warning_as_its_reason():
    t = Telemetry()
    t.ingest(_msg(M.MAVLink_statustext_message, M.MAV_SEVERITY_CRITICAL, b"Failsafe: GCS link lost, RTL"), 0.5)
    t.ingest(_heartbeat(mode=11, status=M.MAV_STATE_CRITICAL), 1.0)
    assert t.snapshot(1.0)["failsafe"] == "Failsafe: GCS link lost, RTL"
    t.ingest(_heartbeat(mode=11), 2.0)
    assert t.snapshot(2.0)["failsafe"] == ""


def test_positions_are_north_east_metres_about_home():
    t = Telemetry()
    t.ingest(_msg(M.MAVLink_home_position_message, 195100000, -991300000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), 0.0)
    t.ingest(_msg(M.MAVLink_global_position_int_message, 0, 195109000, -991300000, 100000, 100000, 0, 0, 0, 0), 0.1)
    s = t.snapshot(0.1)
    assert s["north_m"] == pytest.approx(99.5, abs=1.0) and abs(s["east_m"]) < 0.5
    assert t.map_layers()["track"] == [(s["north_m"], s["east_m"])]


@pytest.mark.parametrize(
    "echo, state",
    [(1.25, "accepted"), (1.5, "refused")],
    ids=["echoed-as-asked", "echoed-old-value"],
)
def test_a_parameter_change_is_settled_by_the_vehicles_echo(echo, state):
    t = Telemetry()
    t.ingest(_param("NAV_LAW", 0), 0.0)
    t.ingest(_param("LYA_K_S", 1.5), 0.0)
    t.param_asked("LYA_K_S", 1.25, 1.0)
    assert t.snapshot(1.0)["changes"]["LYA_K_S"]["state"] == "pending"
    if state == "refused":
        t.ingest(_msg(M.MAVLink_statustext_message, M.MAV_SEVERITY_WARNING, b"LYA_K_S 1.25 refused: test"), 1.1)
    t.ingest(_param("LYA_K_S", echo), 1.2)
    change = t.snapshot(1.2)["changes"]["LYA_K_S"]
    assert change["state"] == state
    if state == "refused":
        assert "LYA_K_S 1.25 refused" in change["reason"]
    assert t.snapshot(1.2)["gains"]["LYA_K_S"] == pytest.approx(echo)


def test_the_gains_shown_are_the_active_laws():
    t = Telemetry()
    for name, value in (("NAV_LAW", 1), ("L1_PERIOD", 17.0), ("LYA_K_S", 1.5)):
        t.ingest(_param(name, value), 0.0)
    s = t.snapshot(0.0)
    assert s["law"] == "l1" and "L1_PERIOD" in s["gains"] and "LYA_K_S" not in s["gains"]


@pytest.mark.parametrize(
    "command, problem",
    [
        ("not json", "Expecting value"),
        (json.dumps(["mode"]), "op must be one of"),
        (json.dumps({"op": "reboot"}), "op must be one of"),
        (json.dumps({"op": "mode", "mode": "ACRO"}), "mode must be one of"),
        (json.dumps({"op": "arm", "arm": "yes"}), "arm must be true or false"),
        (json.dumps({"op": "param", "name": "X" * 17, "value": 1}), "1..16 ASCII"),
        (json.dumps({"op": "param", "name": "LYA_K_S", "value": "NaN"}), "finite number"),
        (json.dumps({"op": "goto", "north_m": 1e9, "east_m": 0}), "outside"),
        (json.dumps({"op": "goto", "north_m": 10, "east_m": 10}), "no home position"),
    ],
)
def test_the_view_refuses_a_bad_command_with_a_reason_and_sends_nothing(command, problem):
    server = ViewServer("udpin:127.0.0.1:0")
    try:
        reply = server.handle_command(command)
        assert not reply["ok"] and problem in reply["error"]
        assert server.link.outbox.empty()
    finally:
        server.link.conn.close()


def test_a_good_command_is_queued_for_the_link():
    server = ViewServer("udpin:127.0.0.1:0")
    try:
        reply = server.handle_command(json.dumps({"op": "mode", "mode": "RTL"}))
        assert reply == {"ok": True, "sent": "DO_SET_MODE RTL"}
        assert not server.link.outbox.empty()
        assert set(COMMANDS) == {"param", "mode", "arm", "goto"}
    finally:
        server.link.conn.close()


def test_a_message_with_a_non_finite_field_is_dropped_where_it_enters():
    t = Telemetry()
    t.ingest(_msg(M.MAVLink_attitude_message, 1000, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0)
    t.ingest(_msg(M.MAVLink_attitude_message, 2000, float("nan"), 0.0, 0.0, 0.0, 0.0, 0.0), 0.1)
    s = t.snapshot(0.1)
    assert t.rejected == 1 and s["time_boot_ms"] == 1000
    json.dumps(s, allow_nan=False)  # the page's JSON stays valid
