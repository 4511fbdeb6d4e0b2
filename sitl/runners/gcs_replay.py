"""What QGroundControl and Mission Planner do when they connect, replayed step by step with
their timeouts (``docs/ground-stations.md``), against any peer: a pymavlink UDP
connection to a running daemon (wall clock), or an in-memory ground station whose clock is
the vehicle's. Neither ground station runs on these machines; this is the contract the tests
and ``minave bench link`` hold the daemon to.

Each step sends what the ground station sends, waits as long as it waits, retries as often
as it retries, and logs the outcome; ``connect`` raises ContractError naming the step that
failed. A step that needed a retry is logged with its tries, so a test can ask for none.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link import ftp_client
from autopilot.link.mission_client import MissionDownloadError, mission_download

__all__ = [
    "Peer",
    "UdpPeer",
    "SteppedPeer",
    "ContractError",
    "StepLog",
    "Replay",
    "qgc_connect",
    "mission_planner_connect",
    "ftp_read",
    "ftp_request",
]

M = mavlink
QGC_STEP_TIMEOUT_S = 5.0  # REQUEST_MESSAGE steps: 5 s and one retry
MESSAGE_AFTER_ACK_S = 1.0
QGC_STREAMS = {
    M.MAV_DATA_STREAM_RAW_SENSORS: 2,
    M.MAV_DATA_STREAM_EXTENDED_STATUS: 2,
    M.MAV_DATA_STREAM_RC_CHANNELS: 2,
    M.MAV_DATA_STREAM_POSITION: 3,
    M.MAV_DATA_STREAM_EXTRA1: 10,
    M.MAV_DATA_STREAM_EXTRA2: 10,
    M.MAV_DATA_STREAM_EXTRA3: 3,
}
TARGET = (1, 1)


class ContractError(AssertionError):
    """A ground station's connect sequence did not complete as the ground station needs."""


class Peer(Protocol):
    mav: Any

    def send(self, msg: Any) -> None: ...

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None: ...

    def now_s(self) -> float: ...


class UdpPeer:
    """A pymavlink connection (``udpin:HOST:PORT``), on the wall clock."""

    def __init__(self, url: str, system_id: int = 255, component_id: int = 190) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=component_id)
        self.mav = self.conn.mav

    def send(self, msg: Any) -> None:
        self.conn.mav.send(msg)

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if msg is not None and accept(msg):
                return msg

    def now_s(self) -> float:
        return time.monotonic()

    def close(self) -> None:
        self.conn.close()


class SteppedPeer:
    """An in-memory ground station (``autopilot.link.loopback.GroundStation``) whose waits
    advance the vehicle: ``step(dt)`` runs the daemon for dt seconds of its clock."""

    def __init__(self, station: Any, step: Callable[[float], None], clock_s: Callable[[], float]) -> None:
        self.station, self.step, self.clock_s = station, step, clock_s
        self.mav = station.mav
        self.pending: list[Any] = []

    def send(self, msg: Any) -> None:
        self.station.send(msg)

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None:
        deadline = self.clock_s() + timeout_s
        while True:
            self.pending.extend(self.station.pump())
            for i, msg in enumerate(self.pending):
                if accept(msg):
                    del self.pending[: i + 1]
                    return msg
            self.pending.clear()
            if self.clock_s() >= deadline:
                return None
            self.step(0.01)

    def now_s(self) -> float:
        return self.clock_s()


@dataclass
class StepLog:
    name: str
    seconds: float
    tries: int
    result: str


@dataclass
class Replay:
    steps: list[StepLog] = field(default_factory=list)
    capabilities: int = 0
    params: dict[str, float] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    banner: list[str] = field(default_factory=list)

    @property
    def retries(self) -> int:
        return sum(s.tries - 1 for s in self.steps)

    @property
    def seconds(self) -> float:
        return sum(s.seconds for s in self.steps)


def _is(msg_type: str, **fields: Any) -> Callable[[Any], bool]:
    def accept(msg: Any) -> bool:
        return msg.get_type() == msg_type and all(getattr(msg, k) == v for k, v in fields.items())

    return accept


def _wait_heartbeat(peer: Peer, replay: Replay) -> None:
    t0 = peer.now_s()
    hb = peer.recv(
        lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and m.type != M.MAV_TYPE_GCS, 5.0
    )
    if hb is None:
        raise ContractError("no vehicle HEARTBEAT in 5 s")
    if hb.autopilot != M.MAV_AUTOPILOT_ARDUPILOTMEGA or hb.type != M.MAV_TYPE_FIXED_WING:
        raise ContractError(f"HEARTBEAT autopilot {hb.autopilot} type {hb.type}: not an ArduPilot plane")
    if not hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        raise ContractError("HEARTBEAT without CUSTOM_MODE_ENABLED")
    replay.steps.append(StepLog("heartbeat", peer.now_s() - t0, 1, "seen"))
    peer.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))


def _command(peer: Peer, command: int, params: tuple[float, ...], timeout_s: float, tries: int) -> tuple[Any, int]:
    for attempt in range(1, tries + 1):
        peer.send(M.MAVLink_command_long_message(*TARGET, command, attempt - 1, *params))
        ack = peer.recv(_is("COMMAND_ACK", command=command), timeout_s)
        if ack is not None:
            return ack, attempt
    return None, tries


def _request_message(peer: Peer, replay: Replay, name: str, msg_id: int, expect: int) -> Any:
    t0 = peer.now_s()
    ack, tries = _command(peer, M.MAV_CMD_REQUEST_MESSAGE, (msg_id, 0, 0, 0, 0, 0, 0), QGC_STEP_TIMEOUT_S, 2)
    if ack is None:
        raise ContractError(f"{name}: no COMMAND_ACK after {tries} tries")
    if ack.result != expect:
        raise ContractError(f"{name}: COMMAND_ACK result {ack.result}, expected {expect}")
    msg = None
    if expect == M.MAV_RESULT_ACCEPTED:
        wanted = mavlink.mavlink_map[msg_id].msgname
        msg = peer.recv(lambda m: m.get_type() == wanted, MESSAGE_AFTER_ACK_S)
        if msg is None:
            raise ContractError(f"{name}: ACCEPTED but no {wanted} within {MESSAGE_AFTER_ACK_S} s")
    replay.steps.append(StepLog(name, peer.now_s() - t0, tries, str(ack.result)))
    return msg


# --- MAVLink FTP, as QGC's and MAVProxy's clients speak it ------------------------------------
def ftp_request(
    peer: Peer, seq: int, session: int, opcode: int, data: bytes = b"", offset: int = 0, size: int | None = None
) -> Any:
    """One FTP request as the ground stations send it (``autopilot.link.ftp_client``)."""
    try:
        return ftp_client.ftp_request(peer, seq, session, opcode, data, offset, size)
    except ftp_client.FtpTimeout as err:
        raise ContractError(str(err)) from None


def ftp_read(peer: Peer, name: str, seq: int = 0) -> ftp_client.FtpRead:
    """A whole file read as the ground stations read it (``autopilot.link.ftp_client``)."""
    try:
        return ftp_client.ftp_read(peer, name, seq)
    except ftp_client.FtpTimeout as err:
        raise ContractError(str(err)) from None


def _parameters_over_ftp(peer: Peer, replay: Replay, name: str, with_defaults: bool) -> None:
    try:
        from MAVProxy.modules.lib.param_ftp import ftp_param_decode  # a real client's decoder
    except ImportError:
        raise ContractError("decoding param.pck needs MAVProxy (pip install -e '.[test]')") from None

    t0 = peer.now_s()
    data, err, _ = ftp_read(peer, "@PARAM/param.pck" + ("?withdefaults=1" if with_defaults else ""))
    if data is None:
        raise ContractError(f"{name}: FTP open refused with error {err}")
    decoded = ftp_param_decode(data)
    if decoded is None or not decoded.params:
        raise ContractError(f"{name}: param.pck did not decode")
    replay.params = {n.decode(): float(v) for n, v, _ in decoded.params}
    replay.steps.append(StepLog(name, peer.now_s() - t0, 1, f"{len(replay.params)} params"))


def _download(peer: Peer, replay: Replay, mission_type: int, name: str) -> None:
    t0 = peer.now_s()
    try:
        got = mission_download(peer, mission_type, TARGET)
    except MissionDownloadError as err:
        raise ContractError(f"{name}: {err}") from err
    replay.counts[mission_type] = len(got.items)
    replay.steps.append(StepLog(name, peer.now_s() - t0, got.tries, f"{len(got.items)} items"))


def _streams(peer: Peer, replay: Replay) -> None:
    t0 = peer.now_s()
    for stream, hz in QGC_STREAMS.items():
        peer.send(M.MAVLink_request_data_stream_message(*TARGET, stream, hz, 1))
    tries = 1
    for msg_id in (M.MAVLINK_MSG_ID_HOME_POSITION, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        ack, n = _command(peer, M.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, 1e6, 0, 0, 0, 0, 0), 3.0, 3)
        tries = max(tries, n)
        if ack is None or ack.result != M.MAV_RESULT_ACCEPTED:
            raise ContractError(f"SET_MESSAGE_INTERVAL {msg_id}: {ack}")
    seen = set()
    needed = {"BATTERY_STATUS", "EXTENDED_SYS_STATE", "SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD"}
    deadline = peer.now_s() + 3.0
    while seen < needed and peer.now_s() < deadline:
        msg = peer.recv(lambda m: m.get_type() in needed, max(deadline - peer.now_s(), 0.01))
        if msg is not None:
            seen.add(msg.get_type())
    if seen < needed:
        raise ContractError(f"streams: never saw {sorted(needed - seen)}")
    replay.steps.append(StepLog("streams", peer.now_s() - t0, tries, "all seen"))


def qgc_connect(peer: Peer) -> Replay:
    """QGroundControl's InitialConnectStateMachine for an ArduPilot vehicle, then its streams."""
    replay = Replay()
    _wait_heartbeat(peer, replay)
    version = _request_message(
        peer, replay, "AUTOPILOT_VERSION", M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, M.MAV_RESULT_ACCEPTED
    )
    replay.capabilities = version.capabilities
    for name, msg_id in (("AVAILABLE_MODES", 435), ("COMPONENT_METADATA", 397), ("COMPONENT_INFORMATION", 395)):
        _request_message(peer, replay, name, msg_id, M.MAV_RESULT_UNSUPPORTED)
    _parameters_over_ftp(peer, replay, "parameters", with_defaults=False)
    _download(peer, replay, M.MAV_MISSION_TYPE_MISSION, "mission")
    if replay.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE:
        _download(peer, replay, M.MAV_MISSION_TYPE_FENCE, "fence")
    if replay.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY:
        _download(peer, replay, M.MAV_MISSION_TYPE_RALLY, "rally")
    _streams(peer, replay)
    return replay


def mission_planner_connect(peer: Peer) -> Replay:
    """Mission Planner's getParamList path: two heartbeats, the banner, AUTOPILOT_VERSION,
    then parameters over FTP with defaults (its FTP bit check), else PARAM_REQUEST_LIST."""
    replay = Replay()
    _wait_heartbeat(peer, replay)
    if peer.recv(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1, 3.0) is None:
        raise ContractError("no second HEARTBEAT")
    t0 = peer.now_s()
    peer.send(M.MAVLink_command_long_message(*TARGET, M.MAV_CMD_DO_SEND_BANNER, 0, *(0,) * 7))
    ack = text = None
    while ack is None or text is None:  # the banner and the ACK, in either order
        msg = peer.recv(
            lambda m: (
                (m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_DO_SEND_BANNER)
                or (m.get_type() == "STATUSTEXT" and " V" in m.text)
            ),
            3.0,
        )
        if msg is None:
            raise ContractError(f"DO_SEND_BANNER: ACK {ack}, banner {text}")
        if msg.get_type() == "COMMAND_ACK":
            ack = msg
        else:
            text = msg
    if ack.result != M.MAV_RESULT_ACCEPTED:
        raise ContractError(f"DO_SEND_BANNER: result {ack.result}")
    replay.banner.append(text.text)
    replay.steps.append(StepLog("banner", peer.now_s() - t0, 1, text.text))
    version = _request_message(
        peer, replay, "AUTOPILOT_VERSION", M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, M.MAV_RESULT_ACCEPTED
    )
    replay.capabilities = version.capabilities
    if replay.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP:
        _parameters_over_ftp(peer, replay, "parameters (FTP, with defaults)", with_defaults=True)
    t0 = peer.now_s()
    peer.send(M.MAVLink_param_request_list_message(*TARGET))
    values: dict[int, Any] = {}
    total = None
    while total is None or len(values) < total:
        msg = peer.recv(_is("PARAM_VALUE"), 3.0)
        if msg is None:
            raise ContractError(f"PARAM_REQUEST_LIST: stalled at {len(values)} of {total}")
        if total is not None and msg.param_count != total:
            raise ContractError(f"param_count changed from {total} to {msg.param_count}")
        total = msg.param_count
        values[msg.param_index] = msg
    replay.steps.append(StepLog("parameters (list)", peer.now_s() - t0, 1, f"{total} params"))
    return replay
