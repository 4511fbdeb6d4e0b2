"""The link core in process: a ground station on a memory transport talks to the daemon's
real task table on the null board, every wait on the vehicle clock (no sockets, no sleeps)."""

from __future__ import annotations

import math

import pytest
from MAVProxy.modules.lib.param_ftp import ftp_param_decode
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.loopback import GroundStation
from autopilot.link.param_protocol import param_type
from autopilot.link.streams import STREAMS
from autopilot.mission import Frame
from autopilot.vehicle import Mode
from sitl.runners.gcs_replay import SteppedPeer, ftp_read, ftp_request, mission_planner_connect, qgc_connect
from tests.fakes import Harness, World

M = mavlink
T = (1, 1)


class Gcs:
    """A Harness and an in-memory ground station on it."""

    def __init__(self, tmp_path, cfg: dict | None = None, world: World | None = None, seconds: float = 3.0) -> None:
        cfg = dict(cfg or {})
        cfg["link"] = {"urls": [], "ftp_root": str(tmp_path)} | cfg.get("link", {})
        self.h = Harness(cfg, world)
        self.station = GroundStation.attach(self.h.daemon.adapter)
        self.peer = SteppedPeer(self.station, self.h.run, lambda: self.h.now_us / 1e6)
        self.h.run(seconds)
        self.station.pump()
        self.station.inbox.clear()

    @property
    def v(self):
        return self.h.vehicle

    def send(self, msg) -> None:
        self.station.send(msg)

    def expect(self, msg_type: str, within_s: float = 1.0, **fields):
        msg = self.peer.recv(
            lambda m: m.get_type() == msg_type and all(getattr(m, k) == v for k, v in fields.items()), within_s
        )
        assert msg is not None, f"no {msg_type} {fields} within {within_s} s of vehicle time"
        return msg

    def command(self, command: int, *params: float, within_s: float = 0.5):
        p = (list(params) + [0.0] * 7)[:7]
        self.send(M.MAVLink_command_long_message(*T, command, 0, *p))
        return self.expect("COMMAND_ACK", within_s, command=command)

    def texts(self) -> list[str]:
        return [m.text for m in self.station.take("STATUSTEXT")]

    def upload(self, mission_type: int, items: list[tuple]) -> object:
        """(frame, command, p1, lat, lon, alt) items; returns the MISSION_ACK."""
        self.send(M.MAVLink_mission_count_message(*T, len(items), mission_type))
        for _ in items:
            req = self.peer.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), 2.0)
            assert req is not None
            if req.get_type() == "MISSION_ACK":
                return req
            frame, command, p1, lat, lon, alt = items[req.seq]
            self.send(
                M.MAVLink_mission_item_int_message(
                    *T,
                    req.seq,
                    frame,
                    command,
                    0,
                    1,
                    p1,
                    0,
                    0,
                    0,
                    round(lat * 1e7),
                    round(lon * 1e7),
                    alt,
                    mission_type,
                )
            )
        return self.expect("MISSION_ACK", 2.0)

    def close(self) -> None:
        self.h.close()


# --- the ground stations' connect sequences ---------------------------------------------------
def test_qgc_connect_sequence_completes_with_no_error_and_no_retry_within_2_s(gcs):
    replay = qgc_connect(gcs.peer)
    assert replay.retries == 0, replay.steps
    assert replay.seconds <= 2.0, replay.steps
    caps = replay.capabilities
    for bit in (
        "MAVLINK2",
        "MISSION_INT",
        "COMMAND_INT",
        "PARAM_ENCODE_C_CAST",
        "FTP",
        "MISSION_FENCE",
        "MISSION_RALLY",
    ):
        assert caps & getattr(M, f"MAV_PROTOCOL_CAPABILITY_{bit}"), bit
    reg = gcs.v.params
    assert set(replay.params) == set(reg.names())
    for name, value in replay.params.items():
        assert value == pytest.approx(reg[name], rel=1e-6), name
    assert replay.counts == {0: 1, 1: 0, 2: 0}  # the mission holds home only


def test_mission_planner_connect_reads_the_banner_version_and_both_parameter_paths(gcs):
    replay = mission_planner_connect(gcs.peer)
    assert replay.banner[0].startswith("minave V0.1.0 (")
    assert replay.retries == 0
    assert len(replay.params) == len(gcs.v.params)


def test_autopilot_version_reports_a_dev_build_and_the_git_commit(gcs):
    gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    msg = gcs.expect("AUTOPILOT_VERSION")
    assert msg.flight_sw_version & 0xFF == M.FIRMWARE_VERSION_TYPE_DEV
    assert msg.flight_sw_version >> 8 == (0 << 16 | 1 << 8 | 0)
    custom = bytes(msg.flight_custom_version).decode()
    assert len(custom) == 8 and all(c in "0123456789abcdef" for c in custom)


def test_home_position_before_a_fix_is_temporarily_rejected_then_sent(tmp_path):
    g = Gcs(tmp_path, world=World(gps=False), seconds=1.0)
    try:
        ack = g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
        g.h.world.gps = True
        g.h.run(2.0)
        assert g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
        assert abs(g.expect("HOME_POSITION").latitude * 1e-7 - 19.5) < 1e-3
    finally:
        g.close()


@pytest.mark.parametrize(("msg_id", "what"), [(435, "AVAILABLE_MODES"), (397, "COMPONENT_METADATA"), (60000, "none")])
def test_a_message_that_is_not_built_is_unsupported_at_once(gcs, msg_id, what):
    ack = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id, within_s=0.02)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED


def test_every_default_stream_arrives_at_its_rate(gcs):
    gcs.h.run(3.0)
    got = [m.get_type() for m in gcs.station.pump()]
    for stream in STREAMS:
        if stream.default_hz > 0 and stream.name != "FENCE_STATUS":  # FENCE_STATUS only with the fence on
            assert got.count(stream.name) >= stream.default_hz * 3 - 1, stream.name


def test_sys_status_carries_the_prearm_check_bit_and_unknown_battery_values(gcs):
    msg = gcs.expect("SYS_STATUS", 1.5)
    prearm = 0x10000000
    assert msg.onboard_control_sensors_present & prearm and msg.onboard_control_sensors_health & prearm
    assert msg.voltage_battery == 0xFFFF and msg.battery_remaining == -1
    gcs.h.world.baro = False
    gcs.h.run(1.5)
    msg = gcs.expect("SYS_STATUS", 1.5)
    assert not msg.onboard_control_sensors_health & prearm  # a stale barometer: not ready to fly


def test_extended_sys_state_says_in_air_while_flying(gcs):
    assert gcs.expect("EXTENDED_SYS_STATE", 1.5).landed_state == M.MAV_LANDED_STATE_IN_AIR


# --- parameters ---------------------------------------------------------------------------------
def test_integer_parameters_travel_c_cast_and_a_set_echoes_name_type_and_value(gcs):
    gcs.send(M.MAVLink_param_request_read_message(*T, b"FLTMODE1", -1))
    msg = gcs.expect("PARAM_VALUE", param_id="FLTMODE1")
    assert msg.param_type == M.MAV_PARAM_TYPE_INT8 and msg.param_value == 11.0
    gcs.send(M.MAVLink_param_set_message(*T, b"FLTMODE1", 5.0, M.MAV_PARAM_TYPE_INT8))
    echo = gcs.expect("PARAM_VALUE", 1.0, param_id="FLTMODE1")
    assert (echo.param_value, echo.param_type, echo.param_count) == (5.0, M.MAV_PARAM_TYPE_INT8, len(gcs.v.params))


def test_a_refused_set_echoes_the_kept_value_and_says_why(gcs):
    gcs.send(M.MAVLink_param_set_message(*T, b"FENCE_ACTION", 7.0, M.MAV_PARAM_TYPE_INT8))
    echo = gcs.expect("PARAM_VALUE", 1.0, param_id="FENCE_ACTION")
    assert echo.param_value == 1.0
    assert any("not one of 0, 1, 6, 8" in t for t in gcs.texts())


def test_param_pck_with_defaults_decodes_with_mavproxys_decoder(gcs):
    gcs.v.params.set("LOITER_RAD", 150.0)
    data, _, _ = ftp_read(gcs.peer, "@PARAM/param.pck?withdefaults=1")
    decoded = ftp_param_decode(data)
    values = {n.decode(): v for n, v, _ in decoded.params}
    defaults = {n.decode(): v for n, v, _ in decoded.defaults}
    assert values["LOITER_RAD"] == 150.0 and defaults["LOITER_RAD"] == 120.0
    assert values["FLTMODE_CH"] == gcs.v.params["FLTMODE_CH"]
    types = {n.decode(): t for n, _, t in decoded.params}
    assert types["FLTMODE1"] == 1 and types["STAT_FLTTIME"] == 3 and types["LOITER_RAD"] == 4
    assert param_type(gcs.v.params.spec("RC1_MIN")) == M.MAV_PARAM_TYPE_REAL32


def test_ftp_lists_and_downloads_the_onboard_logs(tmp_path):
    g = Gcs(tmp_path, cfg={"log": {"dir": str(tmp_path / "log")}, "link": {"tlog": str(tmp_path / "flight.tlog")}})
    try:
        g.h.run(2.0)
        listing = ftp_request(g.peer, 0, 0, 3, b"/")
        names = listing["data"].split(b"\0")
        assert b"D@PARAM" in names and b"Dlog" in names and any(n.startswith(b"Fflight.tlog\t") for n in names)
        entries = [n[1:].split(b"\t") for n in ftp_request(g.peer, 2, 0, 3, b"/log")["data"].split(b"\0") if n]
        name, size = max(((e[0].decode(), int(e[1])) for e in entries if len(e) == 2), key=lambda e: e[1])
        assert size > 0, entries
        data, err, _ = ftp_read(g.peer, f"/log/{name}", seq=10)
        assert err == 0 and len(data) >= size and data[:size] == (tmp_path / "log" / name).read_bytes()[:size]
    finally:
        g.close()


# --- missions, fence and rally --------------------------------------------------------------------
def test_a_stalled_upload_is_retried_on_the_vehicle_clock_then_cancelled(gcs):
    before = gcs.v.mission
    gcs.send(M.MAVLink_mission_count_message(*T, 3, 0))
    t0 = gcs.h.now_us
    requests = []
    while gcs.h.now_us - t0 < 10e6:
        gcs.h.run(0.05)
        for m in gcs.station.pump():
            if m.get_type() == "MISSION_REQUEST_INT" and m.seq == 0:  # each round asks the window from 0
                requests.append((gcs.h.now_us - t0) / 1e6)
            if m.get_type() == "MISSION_ACK":
                assert m.type == M.MAV_MISSION_OPERATION_CANCELLED
                break
        else:
            continue
        break
    assert len(requests) == 6  # the first request and five retries
    gaps = [b - a for a, b in zip(requests, requests[1:], strict=False)]
    assert all(1.45 <= g <= 1.6 for g in gaps), gaps
    assert gcs.v.mission == before
    assert any("timed out" in t for t in gcs.texts())


def _box(h: Harness, half_m: float) -> list[tuple]:
    corners = [(half_m, -half_m), (half_m, half_m), (-half_m, half_m), (-half_m, -half_m)]
    return [(Frame.GLOBAL_INT, 5001, 4.0, *h.latlon(n, e), 0.0) for n, e in corners]


@pytest.mark.parametrize(
    ("action", "mode"),
    [(1, Mode.RTL), (6, Mode.GUIDED), (0, Mode.AUTO)],
    ids=["rtl", "guided-to-return-point", "report-only"],
)
def test_flying_out_of_an_inclusion_polygon_breaches_acts_and_reports(gcs, action, mode):
    ret = (Frame.GLOBAL_INT, 5000, 0.0, *gcs.h.latlon(50.0, 50.0), 0.0)
    ack = gcs.upload(1, [ret, *_box(gcs.h, 600.0)])
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == 1
    gcs.v.params.set("FENCE_ACTION", action)
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 1).result == M.MAV_RESULT_ACCEPTED
    gcs.h.run(1.0)
    assert not gcs.v.fence.breached
    gcs.h.world.north_m = 700.0  # outside the box
    gcs.h.run(0.5)
    assert gcs.v.fence.breached and gcs.v.mode == mode
    assert any("Fence breach: boundary" in t for t in gcs.texts())
    status = gcs.expect("FENCE_STATUS", 1.5)
    assert (status.breach_status, status.breach_type, status.breach_count) == (1, 3, 1)
    if mode == Mode.GUIDED:
        n, e = gcs.v.guided_target
        assert math.hypot(n - 50.0, e - 50.0) < 1.0
    gcs.h.run(2.0)
    assert gcs.v.fence.breach_count == 1  # only a new breach acts


def test_disabling_the_fence_returns_to_the_mode_the_breach_interrupted(gcs):
    gcs.upload(1, _box(gcs.h, 600.0))
    gcs.v.params.set("FENCE_ENABLE", 1)
    gcs.h.world.north_m = 700.0
    gcs.h.run(0.5)
    assert gcs.v.mode == Mode.RTL
    gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 0)
    gcs.h.run(0.1)
    assert gcs.v.mode == Mode.AUTO and not gcs.v.fence.breached


def test_a_failing_recovery_trips_the_backup_fence(gcs):
    gcs.v.params.update({"FENCE_TYPE": 2, "FENCE_RADIUS": 300.0, "FENCE_ENABLE": 1})
    gcs.h.world.north_m = 350.0
    gcs.h.run(0.5)
    assert gcs.v.fence.breach_count == 1 and gcs.v.mode == Mode.RTL
    gcs.h.world.north_m = 450.0  # beyond the circle by more than the 100 m backup
    gcs.h.run(0.5)
    assert gcs.v.fence.breach_count == 2
    assert any("backup" in t for t in gcs.texts())


@pytest.mark.parametrize(
    ("items", "result"),
    [
        ([(Frame.GLOBAL_INT, 5001, 4.0, 19.5, -99.1, 0.0)] * 3, M.MAV_MISSION_INVALID_PARAM1),
        ([(Frame.GLOBAL_INT, 5001, 2.0, 19.5, -99.1, 0.0)] * 2, M.MAV_MISSION_INVALID_PARAM1),
        ([(Frame.GLOBAL_INT, 5003, -5.0, 19.5, -99.1, 0.0)], M.MAV_MISSION_INVALID_PARAM1),
        ([(Frame.GLOBAL_INT, 16, 0.0, 19.5, -99.1, 0.0)], M.MAV_MISSION_UNSUPPORTED),
        ([(Frame.GLOBAL_INT, 5003, 50.0, 0.0, 0.0, 0.0)], M.MAV_MISSION_INVALID_PARAM5_X),
    ],
    ids=["polygon-short", "polygon-of-two", "negative-radius", "not-a-fence-item", "no-position"],
)
def test_a_bad_fence_is_refused_with_its_reason_and_the_old_fence_kept(gcs, items, result):
    gcs.upload(1, _box(gcs.h, 600.0))
    ack = gcs.upload(1, items)
    assert ack.type == result
    assert len(gcs.v.fence_items()) == 4
    assert any("Fence refused" in t for t in gcs.texts())


@pytest.mark.parametrize(
    ("here_north_m", "target_north_m"),
    [(350.0, 400.0), (50.0, 0.0)],
    ids=["rally-nearer-than-home", "home-nearer"],
)
def test_rtl_goes_to_the_nearest_rally_point_when_it_is_closer_than_home(gcs, here_north_m, target_north_m):
    ack = gcs.upload(2, [(Frame.GLOBAL_RELATIVE_ALT_INT, 5100, 0.0, *gcs.h.latlon(400.0, 0.0), 80.0)])
    assert ack.type == M.MAV_MISSION_ACCEPTED
    gcs.h.world.north_m = here_north_m
    gcs.h.run(0.3)
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    gcs.h.run(0.1)
    n, _ = gcs.v.rtl_target_ne
    assert abs(n - target_north_m) < 1.0
    if target_north_m:
        assert gcs.v.demands.alt_rel_m == 80.0


def test_fence_and_rally_download_as_they_were_uploaded(gcs):
    gcs.upload(1, _box(gcs.h, 300.0))
    gcs.upload(2, [(Frame.GLOBAL_RELATIVE_ALT_INT, 5100, 0.0, *gcs.h.latlon(400.0, 0.0), 80.0)])
    for kind, n, command in ((1, 4, 5001), (2, 1, 5100)):
        gcs.send(M.MAVLink_mission_request_list_message(*T, kind))
        assert gcs.expect("MISSION_COUNT", mission_type=kind).count == n
        gcs.send(M.MAVLink_mission_request_int_message(*T, 0, kind))
        item = gcs.expect("MISSION_ITEM_INT", mission_type=kind)
        assert item.command == command


# --- commands -----------------------------------------------------------------------------------------
def test_set_mode_message_and_do_set_mode_both_change_mode(gcs):
    gcs.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(Mode.LOITER)))
    gcs.h.run(0.05)
    assert gcs.v.mode == Mode.LOITER
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, int(Mode.AUTO)).result == M.MAV_RESULT_ACCEPTED
    assert gcs.v.mode == Mode.AUTO


@pytest.mark.parametrize(
    ("frame", "alt", "expect_rel"),
    [(M.MAV_FRAME_GLOBAL, 100.0, 100.0), (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, 80.0, 80.0)],
    ids=["amsl", "relative"],
)
def test_command_int_reposition_reads_its_frame(gcs, frame, alt, expect_rel):
    lat, lon = gcs.h.latlon(500.0, 0.0)
    if frame == M.MAV_FRAME_GLOBAL:
        alt += gcs.v.nav.home.alt0_m  # AMSL
    gcs.send(
        M.MAVLink_command_int_message(
            *T, frame, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), alt
        )
    )
    assert gcs.expect("COMMAND_ACK", command=M.MAV_CMD_DO_REPOSITION).result == M.MAV_RESULT_ACCEPTED
    assert gcs.v.mode == Mode.GUIDED and gcs.v.demands.alt_rel_m == pytest.approx(expect_rel, abs=0.5)


def test_the_guided_mission_item_fallback_flies_there(gcs):
    lat, lon = gcs.h.latlon(-400.0, 200.0)
    gcs.send(
        M.MAVLink_mission_item_int_message(
            *T, 0, Frame.GLOBAL_RELATIVE_ALT_INT, 16, 2, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 90.0, 0
        )
    )
    assert gcs.expect("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    n, e = gcs.v.guided_target
    assert gcs.v.mode == Mode.GUIDED and math.hypot(n + 400.0, e - 200.0) < 1.0


def test_an_unknown_command_is_unsupported_at_once(gcs):
    assert gcs.command(31999, within_s=0.02).result == M.MAV_RESULT_UNSUPPORTED


def test_a_corrupt_ftp_payload_is_refused_never_fatal(gcs):
    gcs.send(M.MAVLink_file_transfer_protocol_message(0, *T, bytes([1, 0, 0, 4, 200, 0, 0, 0]) + b"\xff" * 243))
    reply = gcs.expect("FILE_TRANSFER_PROTOCOL")
    assert bytes(reply.payload)[3] == 129  # NAK
    gcs.h.run(0.2)
    assert gcs.v.mode == Mode.AUTO


# --- ground calibration -----------------------------------------------------------------------
def test_the_gyro_and_level_calibrations_store_the_boards_errors_and_say_so(tmp_path):
    accel_bias, gyro_bias = (0.0, 0.17, 0.0), (0.005, -0.003, 0.002)  # 1 degree of false bank
    param_file = tmp_path / "board.param"
    g = Gcs(
        tmp_path,
        {"vehicle": {"auto_arm": False, "initial_mode": "MANUAL"}, "params": {"file": str(param_file)}},
        World(on_ground=True, accel_bias_mps2=accel_bias, gyro_bias_rads=gyro_bias),
    )
    try:
        assert g.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 1).result == M.MAV_RESULT_ACCEPTED
        assert g.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2).result == M.MAV_RESULT_ACCEPTED
        p = g.v.params
        assert (p["INS_GYROFFS_X"], p["INS_GYROFFS_Y"], p["INS_GYROFFS_Z"]) == pytest.approx(gyro_bias, abs=2e-4)
        assert p["AHRS_TRIM_X"] == pytest.approx(math.atan2(-accel_bias[1], 9.80665), abs=1e-4)
        assert p["AHRS_TRIM_Y"] == pytest.approx(0.0, abs=1e-3)
        texts = g.texts()
        assert any(t.startswith("Gyro offsets") for t in texts) and any(t.startswith("Level trim") for t in texts)
        assert g.h.daemon.io.drain(5.0)  # the IO worker writes the file
        stored = param_file.read_text()
        assert "AHRS_TRIM_X" in stored and "INS_GYROFFS_Z" in stored  # kept as a PARAM_SET would be
    finally:
        g.close()


def test_a_calibration_is_refused_in_flight_and_nothing_is_changed(gcs):
    names = ("AHRS_TRIM_X", "AHRS_TRIM_Y", "INS_GYROFFS_X", "INS_GYROFFS_Y", "INS_GYROFFS_Z")
    before = [gcs.v.params[n] for n in names]
    ack = gcs.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 1, 0, 0, 0, 2)
    assert ack.result == M.MAV_RESULT_DENIED
    assert any("armed" in t for t in gcs.texts())
    assert [gcs.v.params[n] for n in names] == before


@pytest.mark.parametrize(
    "params, named",
    [((0, 1), "compass"), ((0, 0, 1), "pressure"), ((0, 0, 0, 0, 1), "accel"), ((0, 0, 0, 1), "radio")],
)
def test_a_calibration_that_is_not_built_is_unsupported_by_name(gcs, params, named):
    ack = gcs.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, *params)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    assert any(named in t for t in gcs.texts())
