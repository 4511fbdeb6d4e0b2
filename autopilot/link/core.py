"""The link core, sans-IO: bytes or messages in, messages out, the vehicle clock passed in.

Theory of operation
-------------------
The core owns the channels (one per ground-station transport, plus the tlog's) and the
protocol rooms: streams (``streams.py``), commands (``commands.py``), parameters
(``param_protocol.py``), missions, fence and rally (``mission_protocol.py``), MAVLink FTP
(``ftp.py``), log download (``log_protocol.py``) and signing (``signing.py``); the rooms
know the core only as their ``context.LinkContext``. ``receive_bytes(channel, data, now_us)`` decodes
with the channel's codec and hands each message to ``handle``, which looks its type up in
one explicit table (``self.handlers``) after the target check; a message that breaks its
handler is refused with a STATUSTEXT and counted, never fatal. ``poll(now_us)`` does the
timed work: the vehicle's STATUSTEXT (a long one in MAVLink 2 chunks, ``statustext.py``) and
MISSION_ITEM_REACHED, MISSION_CURRENT when the current item changes, HOME_POSITION whenever home
is set or moves (as ArduPilot sends it on a change), queued parameters, mission retries and
timeouts, FTP replies and burst data, the 1 Hz HEARTBEAT and every stream that is due, all on
the vehicle clock. Replies and telemetry go to each channel's outbox; the adapter (or an
in-memory ground station in a test) encodes and carries them. Nothing here touches a socket, a
file descriptor or the wall clock, except the signing timestamp: FTP's file store is reached
through the IO worker (``autopilot.io_worker``), its replies polled.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.geodesy import LocalFrame
from autopilot.io_worker import IoWorker
from autopilot.link.channel import Channel
from autopilot.link.commands import LONG_FRAMES, CommandRequest, run_command
from autopilot.link.ftp import FTP_QUOTA_BYTES, FtpServer
from autopilot.link.log_protocol import LogProtocol
from autopilot.link.mission_protocol import MissionProtocol, MissionStore
from autopilot.link.param_protocol import ParamProtocol, param_pck
from autopilot.link.signing import disable_signing, enable_signing
from autopilot.link.statustext import StatusTextIds, chunks
from autopilot.link.streams import DEFAULT_RATES_HZ, GROUPS, STREAM_BY_NAME, heartbeat
from autopilot.mission import MAX_ITEMS, Mission, MissionItem
from autopilot.vehicle import Vehicle
from autopilot.vehicle.fence import MAX_FENCE_ITEMS
from autopilot.vehicle.rally import MAX_RALLY_POINTS

__all__ = ["LinkCore", "FTP_PACKETS_PER_POLL"]

M = mavlink
FTP_PACKETS_PER_POLL = 64
HEARTBEAT_PERIOD_US = 1_000_000
UNSET_CHANNELS = (0, 0, 0, 0)  # override channels a GCS does not set: "no pulse", ignored


class LinkCore:
    def __init__(
        self,
        vehicle: Vehicle,
        system_id: int = 1,
        signing_key: bytes | None = None,
        require_signing: bool = False,
        ftp_root: Path | None = None,
        on_params_changed: Callable[[], None] | None = None,
        load_report: Callable[[], dict] | None = None,
        io: IoWorker | None = None,
        ftp_quota_bytes: int = FTP_QUOTA_BYTES,
        log_dir: Path | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.system_id = system_id
        self.signing_key = signing_key
        self.require_signing = require_signing
        self.on_params_changed = on_params_changed
        self.load_report = load_report or (lambda: {})
        self.channels: list[Channel] = []
        self.params = ParamProtocol(self)
        self.missions = MissionProtocol(self, self._stores())
        self.ftp = FtpServer(
            ftp_root,
            {"@PARAM/param.pck": self._param_file, "@MINAVE/path.json": self._path_file},
            io=io,
            quota_bytes=ftp_quota_bytes,
        )
        self.logs = LogProtocol(self, log_dir, io)
        self.next_heartbeat_us = 0
        self.home_sent: LocalFrame | None = None  # the home the last HOME_POSITION announced
        self.mission_current_sent: tuple[int, ...] | None = None  # the MISSION_CURRENT last announced
        self.statustext_sent = 0
        self.statustext_ids = StatusTextIds()
        self.handler_errors = 0
        self.handlers: dict[str, Callable[[Channel, Any, int], None]] = {
            "HEARTBEAT": self.on_heartbeat,
            "PING": self.on_ping,
            "TIMESYNC": self.on_timesync,
            "REQUEST_DATA_STREAM": self.on_request_data_stream,
            "SETUP_SIGNING": self.on_setup_signing,
            "MANUAL_CONTROL": self.on_manual_control,
            "RC_CHANNELS_OVERRIDE": self.on_rc_channels_override,
            "SET_MODE": self.on_set_mode,
            "COMMAND_LONG": self.on_command_long,
            "COMMAND_INT": self.on_command_int,
            "PARAM_REQUEST_LIST": self.params.on_request_list,
            "PARAM_REQUEST_READ": self.params.on_request_read,
            "PARAM_SET": self.params.on_set,
            "MISSION_COUNT": self.missions.on_count,
            "MISSION_ITEM": self.missions.on_item,
            "MISSION_ITEM_INT": self.missions.on_item,
            "MISSION_REQUEST_LIST": self.missions.on_request_list,
            "MISSION_REQUEST": self.missions.on_request,
            "MISSION_REQUEST_INT": self.missions.on_request,
            "MISSION_ACK": self.missions.on_ack,
            "MISSION_CLEAR_ALL": self.missions.on_clear_all,
            "MISSION_SET_CURRENT": self.missions.on_set_current,
            "FILE_TRANSFER_PROTOCOL": self.on_file_transfer,
            "LOG_REQUEST_LIST": self.logs.on_request_list,
            "LOG_REQUEST_DATA": self.logs.on_request_data,
            "LOG_REQUEST_END": self.logs.on_request_end,
            "LOG_ERASE": self.logs.on_erase,
        }

    # --- stores and files --------------------------------------------------------------------
    def _stores(self) -> dict[int, MissionStore]:
        v = self.vehicle

        def mission_items() -> tuple[MissionItem, ...]:
            if len(v.mission) or v.nav.home is None:
                return v.mission.items
            h = v.nav.home  # an empty mission still downloads home as item 0
            return (MissionItem(0, 16, 0, lat_e7=int(h.lat0_deg * 1e7), lon_e7=int(h.lon0_deg * 1e7), alt_m=h.alt0_m),)

        def install_mission(items: list[MissionItem]) -> str:
            mission = Mission.from_items(items) if items else Mission()
            v.load_mission(mission)
            return f"Mission: {max(len(mission) - 1, 0)} items accepted"

        def check_mission_item(item: MissionItem, count: int) -> None:
            item.validate(count)

        return {
            M.MAV_MISSION_TYPE_MISSION: MissionStore(
                "Mission", mission_items, check_mission_item, install_mission, MAX_ITEMS
            ),
            M.MAV_MISSION_TYPE_FENCE: MissionStore(
                "Fence", v.fence_items, v.check_fence_item, v.load_fence, MAX_FENCE_ITEMS
            ),
            M.MAV_MISSION_TYPE_RALLY: MissionStore(
                "Rally", v.rally_items, v.check_rally_item, v.load_rally, MAX_RALLY_POINTS
            ),
        }

    def _param_file(self, query: str) -> bytes:
        return param_pck(self.vehicle.params, with_defaults="withdefaults=1" in query)

    def _path_file(self, query: str) -> bytes:
        """The path the vehicle follows now, sampled as [lat, lon] pairs (for a map)."""
        return json.dumps({"points": self.vehicle.path_samples()}, separators=(",", ":")).encode()

    # --- channels ----------------------------------------------------------------------------
    def open_channel(self, name: str) -> Channel:
        ch = Channel.open(name, len(self.channels), self.system_id, DEFAULT_RATES_HZ)
        if self.signing_key is not None:
            enable_signing(ch.codec, self.signing_key, ch.number, self.require_signing)
        self.channels.append(ch)
        return ch

    def params_changed(self) -> None:
        if self.on_params_changed is not None:
            self.on_params_changed()

    def statustext(self, severity: int, text: str, only: Channel | None = None) -> None:
        """``text`` to every channel (or ``only`` one), in chunks when it is longer than 50 bytes."""
        messages = [
            M.MAVLink_statustext_message(severity, part, i, seq) for part, i, seq in chunks(text, self.statustext_ids)
        ]
        for ch in self.channels if only is None else [only]:
            for message in messages:
                ch.send(message)
        self.statustext_sent += 1

    # --- in ----------------------------------------------------------------------------------
    def receive_bytes(self, ch: Channel, data: bytes, now_us: int) -> None:
        codec = ch.codec
        before = codec.signing.reject_count + codec.signing.badsig_count
        try:
            messages = codec.parse_buffer(data) or []
        except Exception:  # robust parsing returns BAD_DATA; anything else is a refused frame
            messages = []
            ch.rejected += 1
        ch.rejected += codec.signing.reject_count + codec.signing.badsig_count - before
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                ch.rejected += 1
                continue
            ch.received += 1
            self.handle(ch, msg, now_us)

    def handle(self, ch: Channel, msg: Any, now_us: int) -> None:
        handler = self.handlers.get(msg.get_type())
        if handler is None or not self._for_us(msg):
            return
        try:
            handler(ch, msg, now_us)
        except Exception as err:  # a message that breaks its handler is refused, never fatal
            self.handler_errors += 1
            self.statustext(M.MAV_SEVERITY_WARNING, f"Bad {msg.get_type()}: {err}", only=ch)

    def _for_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, M.MAV_COMP_ID_AUTOPILOT1)

    # --- out ---------------------------------------------------------------------------------
    def poll(self, now_us: int) -> None:
        v = self.vehicle
        while v.messages:
            severity, text = v.messages.popleft()
            self.statustext(severity, text)
        if v.nav.home is not None and v.nav.home != self.home_sent:
            self.home_sent = v.nav.home
            home = STREAM_BY_NAME["HOME_POSITION"].build(self, now_us)
            for ch in self.channels:
                ch.send(home)
        reached = v.missions.reached
        while reached:
            seq = reached.popleft()
            for ch in self.channels:
                ch.send(M.MAVLink_mission_item_reached_message(seq))
        for owner, payload in self.ftp.poll(now_us):
            self._send_ftp(owner, payload)
        while self.ftp.notices:
            self.statustext(M.MAV_SEVERITY_WARNING, self.ftp.notices.popleft())
        self.logs.poll()
        current = STREAM_BY_NAME["MISSION_CURRENT"].build(self, now_us)
        key = (current.seq, current.total, current.mission_state, current.mission_mode)
        if key != self.mission_current_sent:  # on a change, as well as on its stream
            self.mission_current_sent = key
            for ch in self.channels:
                ch.send(current)
        for ch in self.channels:
            self.params.poll(ch)
            self.missions.poll(ch, now_us)
            self._pump_ftp(ch)
        if now_us >= self.next_heartbeat_us:
            self.next_heartbeat_us = now_us + HEARTBEAT_PERIOD_US
            beat = heartbeat(self, now_us)
            for ch in self.channels:
                ch.send(beat)
        built: dict[str, Any] = {}  # one message per stream per poll, shared by the channels
        for ch in self.channels:
            for name, hz in ch.rates_hz.items():
                if hz <= 0:
                    continue
                due = ch.next_due_us.get(name, 0)
                if now_us < due:
                    continue
                ch.next_due_us[name] = max(due + int(1e6 / hz), now_us)
                if name not in built:
                    built[name] = STREAM_BY_NAME[name].build(self, now_us)
                if built[name] is not None:
                    ch.send(built[name])

    def _pump_ftp(self, ch: Channel) -> None:
        for owner in {b.owner for b in self.ftp.bursts if b.owner[0] == ch.number}:
            for payload in self.ftp.pump(owner, FTP_PACKETS_PER_POLL):
                ch.send(M.MAVLink_file_transfer_protocol_message(0, owner[1], owner[2], payload))

    def _send_ftp(self, owner: tuple[int, int, int], payload: bytes) -> None:
        self.channels[owner[0]].send(M.MAVLink_file_transfer_protocol_message(0, owner[1], owner[2], payload))

    # --- handlers: link ----------------------------------------------------------------------
    def on_heartbeat(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.vehicle.gcs_heartbeat(now_us)

    def on_ping(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.target_system == 0:
            ch.send(M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def on_timesync(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.tc1 == 0:
            ch.send(M.MAVLink_timesync_message(now_us * 1000, msg.ts1))

    def on_request_data_stream(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
            names = [name for group in GROUPS.values() for name in group]
        else:
            names = list(GROUPS.get(msg.req_stream_id, ()))
        rate = float(msg.req_message_rate) if msg.start_stop else 0.0
        for name in names:
            ch.rates_hz[name] = rate

    def on_setup_signing(self, ch: Channel, msg: Any, now_us: int) -> None:
        key = bytes(msg.secret_key)
        if not any(key):
            if self.require_signing:
                self.statustext(M.MAV_SEVERITY_WARNING, "Signing required: disable refused")
                return
            disable_signing(ch.codec)
            self.statustext(M.MAV_SEVERITY_INFO, "Signing disabled")
            return
        self.signing_key = key
        for each in self.channels:
            enable_signing(each.codec, key, each.number, self.require_signing)
        self.statustext(M.MAV_SEVERITY_INFO, "Signing key set")

    def on_file_transfer(self, ch: Channel, msg: Any, now_us: int) -> None:
        """A session is its client's: the channel, system and component ids, as ArduPilot's."""
        self.ftp.handle(bytes(msg.payload), (ch.number, msg.get_srcSystem(), msg.get_srcComponent()), now_us)

    # --- handlers: sticks --------------------------------------------------------------------
    def on_manual_control(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.target not in (0, self.system_id):
            return

        def stick(axis: int) -> int:
            return int(1500 + max(-1000, min(1000, axis)) / 2)

        throttle = int(1000 + max(0, min(1000, msg.z)))
        self.vehicle.rc_override((stick(msg.y), stick(-msg.x), throttle, stick(msg.r), *UNSET_CHANNELS), now_us)

    def on_rc_channels_override(self, ch: Channel, msg: Any, now_us: int) -> None:
        raw = [getattr(msg, f"chan{i}_raw") for i in range(1, 9)]
        override = self.vehicle.rc.override
        prev = override[0] if override else (1500, 1500, 1000, 1500, *UNSET_CHANNELS)
        channels = tuple(r if 800 <= r <= 2200 else p for r, p in zip(raw, prev, strict=True))
        self.vehicle.rc_override(channels, now_us)  # refused while a receiver with signal flies

    # --- handlers: modes and commands --------------------------------------------------------
    def on_set_mode(self, ch: Channel, msg: Any, now_us: int) -> None:
        if msg.target_system != self.system_id:
            return
        ok, text = self.vehicle.set_mode(msg.custom_mode)
        if not ok:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mode change refused: {text}")

    def on_command_long(self, ch: Channel, msg: Any, now_us: int) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(ch, msg, p, LONG_FRAMES.get(msg.command, M.MAV_FRAME_GLOBAL_RELATIVE_ALT), now_us)

    def on_command_int(self, ch: Channel, msg: Any, now_us: int) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x * 1e-7, msg.y * 1e-7, msg.z)
        self._command(ch, msg, p, msg.frame, now_us)

    def _command(self, ch: Channel, msg: Any, p: tuple, frame: int, now_us: int) -> None:
        outcome = run_command(self, CommandRequest(ch, msg.command, p, frame, now_us))
        ch.send(
            M.MAVLink_command_ack_message(
                msg.command, outcome.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )
        for reply in outcome.follow:
            ch.send(reply)
        if outcome.text and outcome.result != M.MAV_RESULT_ACCEPTED:
            self.statustext(M.MAV_SEVERITY_WARNING, outcome.text)
