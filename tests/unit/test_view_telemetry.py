"""The view's sans-IO side: MAVLink messages folded into the page's snapshot, and the
commands the page may send, checked where they enter."""

import asyncio
import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

pytest.importorskip("aiohttp")

from autopilot.vehicle.core import all_params  # noqa: E402
from minave.view.server import COMMANDS, ViewServer  # noqa: E402
from minave.view.telemetry import (  # noqa: E402
    GAIN_SPECS,
    HISTORY_S,
    LINK_LOST_S,
    PLOTS,
    STATUSTEXT_LEN,
    Telemetry,
    gains_of_law,
)
from sitl.runners.orchestrate import free_tcp_port  # noqa: E402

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
        t.ingest(_msg(M.MAVLink_statustext_message, M.MAV_SEVERITY_WARNING, b"Refused: LYA_K_S: test"), 1.1)
    t.ingest(_param("LYA_K_S", echo), 1.2)
    change = t.snapshot(1.2)["changes"]["LYA_K_S"]
    assert change["state"] == state
    if state == "refused":
        assert change["reason"] == "test"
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


def _attitude(time_boot_ms, roll=0.0):
    return _msg(M.MAVLink_attitude_message, time_boot_ms, roll, 0.0, 0.0, 0.0, 0.0, 0.0)


def _refusal(text: bytes):
    return _msg(M.MAVLink_statustext_message, M.MAV_SEVERITY_WARNING, text)


def test_the_history_holds_the_last_minute_of_every_plot_by_the_vehicle_s_time():
    t = Telemetry()
    for i in range(900):  # 90 s at 10 Hz
        t.ingest(_attitude(100 * (i + 1)), i / 10)
        t.alt_m = 100.0 + i
        t.record()
        t.record()  # a second tick before the next message adds nothing
    h = t.history()
    assert h["window_s"] == HISTORY_S
    assert h["t_s"][-1] == 90.0 and h["t_s"][0] >= 90.0 - HISTORY_S and len(h["t_s"]) == 601
    assert set(h["series"]) == {key for key, *_ in PLOTS}
    assert all(len(values) == len(h["t_s"]) for values in h["series"].values())
    assert h["series"]["alt_m"][-1] == 100.0 + 899


def test_the_history_begins_again_when_the_vehicle_restarts():
    t = Telemetry()
    for ms in (50_000, 50_100, 50_200):
        t.ingest(_attitude(ms), 0.0)
        t.record()
    t.ingest(_attitude(300), 1.0)  # a reboot: its clock starts again
    t.record()
    assert t.history()["t_s"] == [0.3]


def test_every_plot_names_its_quantity_and_unit():
    plots = Telemetry().history()["plots"]
    assert len(plots) == 6
    assert all(p["quantity"] and p["symbol"] and p["unit"] for p in plots)


def test_a_new_socket_is_sent_the_plots_history_before_anything_else():
    from aiohttp.test_utils import TestClient, TestServer

    port = free_tcp_port()
    server = ViewServer("udpin:127.0.0.1:0", port=port)
    for ms in range(100, 20_100, 100):
        server.telemetry.ingest(_attitude(ms), 0.0)
        server.telemetry.record()

    async def first_message():
        async with TestClient(TestServer(server.app, host="127.0.0.1", port=port)) as client:
            ws = await client.ws_connect("/ws")
            first = json.loads((await ws.receive()).data)
            await ws.close()
            return first

    first = asyncio.run(first_message())
    assert first["type"] == "history"
    assert first["t_s"][0] == 0.1 and first["t_s"][-1] == 20.0
    assert [p["key"] for p in first["plots"]] == [key for key, *_ in PLOTS]


def test_the_mission_path_stays_on_the_map_after_an_rtl():
    t = Telemetry()
    t.ingest(_msg(M.MAVLink_home_position_message, 195100000, -991300000, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), 0.0)
    mission_path = [(19.5100 + i * 1e-4, -99.13) for i in range(50)]
    loiter = [(19.5101, -99.1301), (19.5102, -99.1300), (19.5101, -99.1299)]
    t.layers_read(mission_path, [], [], in_auto_throughout=True)
    t.layers_read(loiter, [], [], in_auto_throughout=False)  # RTL: the vehicle follows a loiter now
    layers = t.map_layers()
    assert len(layers["auto_path"]) == 50
    assert layers["auto_path"][-1][0] == pytest.approx(542.4, abs=1.0)  # 49e-4 deg north of home
    assert len(layers["path"]) == 3
    t.layers_read([], [], [], in_auto_throughout=True)  # a read that failed keeps it too
    assert len(t.map_layers()["auto_path"]) == 50


def test_every_law_s_gains_carry_their_unit_range_and_description_from_the_specs():
    registry = all_params()
    names = {name for code in range(3) for name in gains_of_law(code)}
    assert names and names <= set(GAIN_SPECS)
    for name in names:
        spec = registry.spec(name)
        assert GAIN_SPECS[name] == {
            "unit": spec.unit,
            "min": spec.min,
            "max": spec.max,
            "default": spec.default,
            "description": spec.description,
        }
    assert Telemetry().history()["gain_specs"]["LYA_K_S"]["unit"] == "1/s"


def test_a_refusal_s_reason_is_given_once_without_the_name_the_row_shows():
    t = Telemetry()
    t.ingest(_param("LYA_K_S", 1.5), 0.0)
    t.param_asked("LYA_K_S", 500.0, 1.0)
    t.ingest(_refusal(b"Refused: LYA_K_S: 50 1/s outside range [0.01, 20]"), 1.1)
    t.ingest(_param("LYA_K_S", 1.5), 1.2)
    change = t.snapshot(1.2)["changes"]["LYA_K_S"]
    assert change["reason"] == "50 1/s outside range [0.01, 20]" and not change["cut"]


def test_a_reason_that_fills_its_statustext_is_marked_as_maybe_cut():
    t = Telemetry()
    t.ingest(_param("THR_MIN", 0.0), 0.0)
    t.param_asked("THR_MIN", 0.9, 1.0)
    text = b"Refused: THR_MIN 0.9 must stay below THR_MAX 0.8 a"[:STATUSTEXT_LEN]
    assert len(text) == STATUSTEXT_LEN
    t.ingest(_refusal(text), 1.1)
    t.ingest(_param("THR_MIN", 0.0), 1.2)
    change = t.snapshot(1.2)["changes"]["THR_MIN"]
    assert change["cut"] and change["reason"] == text.decode().removeprefix("Refused: THR_MIN ")


def test_a_long_refusal_in_statustext_chunks_is_shown_once_and_whole():
    from autopilot.link.statustext import StatusTextIds, chunks

    t = Telemetry()
    t.ingest(_param("THR_MIN", 0.0), 0.0)
    t.param_asked("THR_MIN", 0.9, 1.0)
    text = "Refused: THR_MIN 0.9 must stay below THR_MAX 0.8 (the throttle's range would be empty)"
    for part, text_id, seq in chunks(text, StatusTextIds()):
        t.ingest(_msg(M.MAVLink_statustext_message, M.MAV_SEVERITY_WARNING, part, text_id, seq), 1.1)
    t.ingest(_param("THR_MIN", 0.0), 1.2)
    snap = t.snapshot(1.2)
    change = snap["changes"]["THR_MIN"]
    assert not change["cut"] and change["reason"] == text.removeprefix("Refused: THR_MIN ")
    assert [line["text"] for line in snap["console"]] == [text]  # one line, not one per chunk


def test_the_camera_s_trigger_count_is_its_newest_feedback_s_image_index():
    t = Telemetry()
    assert t.snapshot(0.0)["photos"] == 0

    def feedback(index: int):
        return _msg(
            M.MAVLink_camera_feedback_message, 0, 1, 0, index, 195100000, -991300000, 2340.0, 100.0, 0, 0, 0, 0, 0
        )

    for index in (1, 2, 4):  # the third one's feedback lost on the link: still four photos
        t.ingest(feedback(index), 1.0)
    assert t.snapshot(1.0)["photos"] == 4
