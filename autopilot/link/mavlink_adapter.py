"""The MAVLink adapter: the only code that knows MAVLink (pymavlink's generated codec).

Theory of operation
-------------------
Each :class:`Link` pairs a byte transport (UDP in/out, serial) with its own codec instance
(sequence numbers, signing state) and its own stream rates. ``service(now_us)`` is called
by the scheduler: it drains every transport without blocking, decodes, dispatches each
message to a handler, and then sends whatever telemetry is due. Handlers talk to the
vehicle through its public methods (modes, arming, missions, parameters); nothing else in
the autopilot imports pymavlink. Where the spec leaves room, ArduPlane is the contract:
ArduPilot's dialect and MAV_AUTOPILOT_ARDUPILOTMEGA in the heartbeat (so ground stations
use ArduPlane's custom_mode table), its stream groups for REQUEST_DATA_STREAM, its
parameter and mission protocol behaviour. Incoming bytes per service call, queued
parameter sends and mission transfers are all bounded, so a flood cannot grow memory.
With signing required, messages that are unsigned or wrongly signed are dropped by the
codec (counted), except HEARTBEAT and RADIO_STATUS, which may arrive unsigned.
The tlog records every message received and the telemetry of its own link (a link that
sends nowhere), so every run is logged with or without a ground station.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.tlog import TlogWriter
from autopilot.mission import Mission, MissionError, MissionItem
from autopilot.params import ParamError
from autopilot.vehicle import Mode, Vehicle
from autopilot.vehicle.arming import FORCE_MAGIC
from hal.atmosphere import GRAVITY_MPS2, RHO0_KGPM3

__all__ = ["MavlinkAdapter", "Link", "UdpTransport", "SerialTransport", "parse_link_url"]

M = mavlink
MAX_BYTES_PER_SERVICE = 64 * 1024
PARAMS_PER_SERVICE = 40
MISSION_TIMEOUT_S = 1.5
MISSION_RETRIES = 5

# ArduPilot stream groups (REQUEST_DATA_STREAM ids) and what each sends.
STREAM_GROUPS = {
    M.MAV_DATA_STREAM_RAW_SENSORS: ("RAW_IMU", "SCALED_IMU", "SCALED_PRESSURE"),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "NAV_CONTROLLER_OUTPUT", "MISSION_CURRENT"),
    M.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),
    M.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT",),
    M.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    M.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    M.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME",),
}
DEFAULT_RATES_HZ = {
    "SYS_STATUS": 1,
    "GPS_RAW_INT": 2,
    "NAV_CONTROLLER_OUTPUT": 2,
    "MISSION_CURRENT": 1,
    "GLOBAL_POSITION_INT": 4,
    "ATTITUDE": 10,
    "VFR_HUD": 4,
    "SERVO_OUTPUT_RAW": 2,
    "RC_CHANNELS": 2,
    "SCALED_PRESSURE": 1,
    "RAW_IMU": 1,
}
# Override channels a GCS does not set carry 0 ("no pulse"): the mode switch ignores them.
UNSET_CHANNELS = (0, 0, 0, 0)
UNSIGNED_ALLOWED = {M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_RADIO_STATUS}


class UdpTransport:
    """udpout: send to a fixed address (and take replies); udpin: bind, answer the sender."""

    def __init__(self, mode: str, host: str, port: int) -> None:
        self.mode = mode
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        if mode == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))
            self.peer: tuple[str, int] | None = None
        else:
            self.sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
            self.peer = (host, port)
        self.name = f"{mode}:{host}:{port}"

    def read(self) -> bytes:
        chunks, total = [], 0
        while total < MAX_BYTES_PER_SERVICE:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            if self.mode == "udpin":
                self.peer = addr
            chunks.append(data)
            total += len(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            pass

    def close(self) -> None:
        self.sock.close()


class TlogTransport:
    """The onboard log as a link of its own: it records the default telemetry streams even
    when no ground station is connected; it never receives."""

    name = "tlog"

    def read(self) -> bytes:
        return b""

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


class SerialTransport:
    """The XBee telemetry radio: a transparent serial pipe (pyserial)."""

    def __init__(self, port: str, baud: int) -> None:
        import serial

        self.port = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=0)
        self.name = f"serial:{port}:{baud}"

    def read(self) -> bytes:
        return self.port.read(MAX_BYTES_PER_SERVICE)

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except Exception:  # a full radio buffer drops telemetry, never blocks the loop
            pass

    def close(self) -> None:
        self.port.close()


def parse_link_url(url: str):
    """udpout:HOST:PORT, udpin:HOST:PORT or serial:DEVICE:BAUD -> a transport."""
    try:
        kind, rest = url.split(":", 1)
        host, port = rest.rsplit(":", 1)
        number = int(port)
    except ValueError:
        raise ValueError(f"link {url!r} is not KIND:HOST:PORT (udpin, udpout, serial)") from None
    if kind in ("udpin", "udpout"):
        return UdpTransport(kind, host, number)
    if kind == "serial":
        return SerialTransport(host, number)
    raise ValueError(f"link {url!r}: kind {kind!r} unknown; expected udpin, udpout or serial")


@dataclass
class _Upload:
    count: int
    items: list[MissionItem | None]
    next_seq: int = 0
    last_request_s: float = 0.0
    retries: int = 0
    mission_type: int = 0
    gcs: tuple[int, int] = (255, 0)


class Transport(Protocol):
    name: str

    def read(self) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


@dataclass
class Link:
    transport: Transport
    mav: mavlink.MAVLink
    rates_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    next_due_us: dict[str, int] = field(default_factory=dict)
    param_queue: deque[int] = field(default_factory=deque)
    upload: _Upload | None = None
    download_active: bool = False
    rejected: int = 0
    received: int = 0


class MavlinkAdapter:
    def __init__(
        self,
        vehicle: Vehicle,
        urls: list[str],
        tlog_path: str | None = None,
        signing_key: bytes | None = None,
        require_signing: bool = False,
        on_params_changed: Callable[[], None] | None = None,
        system_id: int = 1,
        load_report: Callable[[], dict] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.system_id = system_id
        self.require_signing = require_signing
        self.signing_key = signing_key
        self.on_params_changed = on_params_changed
        self.load_report = load_report or (lambda: {})
        self.tlog = TlogWriter(tlog_path) if tlog_path else None
        self.links = [self.make_link(parse_link_url(u)) for u in urls]
        if self.tlog:
            self.links.insert(0, self.make_link(TlogTransport()))
        self.boot_s = time.monotonic()
        self.next_heartbeat_us = 0
        self.last_status_index = 0
        self.refused_unsigned = 0
        self.statustext_sent = 0
        self.handler_errors = 0

    def make_link(self, transport) -> Link:
        mav = mavlink.MAVLink(None, srcSystem=self.system_id, srcComponent=M.MAV_COMP_ID_AUTOPILOT1)
        mav.robust_parsing = True
        link = Link(transport, mav)
        if self.signing_key is not None:
            self._enable_signing(link, self.signing_key)
        return link

    def _enable_signing(self, link: Link, key: bytes) -> None:
        s = link.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = self.links.index(link) if link in getattr(self, "links", []) else 0
        s.timestamp = int((time.time() - 1420070400) * 100000)

        def allow_unsigned(mav, msg_id: int) -> bool:
            return not self.require_signing or msg_id in UNSIGNED_ALLOWED

        s.allow_unsigned_callback = allow_unsigned

    def close(self) -> None:
        for link in self.links:
            link.transport.close()
        if self.tlog:
            self.tlog.close()

    # --- send ----------------------------------------------------------------------------
    def _send(self, link: Link, msg) -> None:
        data = msg.pack(link.mav)
        link.mav.seq = (link.mav.seq + 1) % 256
        link.transport.write(data)
        if self.tlog and link is self.links[0]:
            self.tlog.write(data)

    def _broadcast(self, msg_factory) -> None:
        for link in self.links:
            self._send(link, msg_factory())

    def statustext(self, severity: int, text: str) -> None:
        self._broadcast(lambda: M.MAVLink_statustext_message(severity, text.encode()[:50]))
        self.statustext_sent += 1

    # --- service -------------------------------------------------------------------------
    def service(self, now_us: int) -> None:
        for link in self.links:
            data = link.transport.read()
            if data:
                if self.tlog:
                    self.tlog.write(data)
                self.receive(link, data, now_us)
        self._drain_vehicle_messages()
        for link in self.links:
            self._service_params(link)
            self._service_upload(link)
        if now_us >= self.next_heartbeat_us:
            self.next_heartbeat_us = now_us + 1_000_000
            self._broadcast(self._heartbeat)
        built: dict[str, object] = {}  # one message per stream per call, packed for each link
        for link in self.links:
            for name, hz in link.rates_hz.items():
                if hz <= 0:
                    continue
                due = link.next_due_us.get(name, 0)
                if now_us >= due:
                    link.next_due_us[name] = max(due + int(1e6 / hz), now_us)
                    if name not in built:
                        built[name] = self._build(name, now_us)
                    if built[name] is not None:
                        self._send(link, built[name])
        if self.tlog:
            self.tlog.maybe_flush()

    def receive(self, link: Link, data: bytes, now_us: int) -> None:
        mav = link.mav
        before = mav.signing.reject_count + mav.signing.badsig_count
        try:
            messages = mav.parse_buffer(data) or []
        except Exception:  # robust_parsing returns bad-data messages; anything else is counted
            messages = []
            link.rejected += 1
        link.rejected += mav.signing.reject_count + mav.signing.badsig_count - before
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                link.rejected += 1
                continue
            link.received += 1
            handler = getattr(self, "_on_" + msg.get_type().lower(), None)
            if handler is None:
                continue
            try:
                handler(link, msg, now_us)
            except Exception as err:  # a message that breaks its handler is refused, never fatal
                self.handler_errors += 1
                self._send(
                    link,
                    M.MAVLink_statustext_message(M.MAV_SEVERITY_WARNING, f"Bad {msg.get_type()}: {err}".encode()[:50]),
                )

    def _drain_vehicle_messages(self) -> None:
        msgs = self.vehicle.messages
        while msgs:
            severity, text = msgs.popleft()
            self.statustext(severity, text)
        reached = self.vehicle.missions.reached
        while reached:
            seq = reached.popleft()
            self._broadcast(lambda s=seq: M.MAVLink_mission_item_reached_message(s))

    # --- telemetry -----------------------------------------------------------------------
    def _heartbeat(self):
        v = self.vehicle
        mode = v.mode
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if mode in (Mode.MANUAL, Mode.FBWA, Mode.STABILIZE):
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if mode != Mode.MANUAL:
            base |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if mode in (Mode.AUTO, Mode.RTL, Mode.LOITER, Mode.GUIDED, Mode.CIRCLE):
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if mode == Mode.AUTO:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if mode == Mode.INITIALISING:
            status = M.MAV_STATE_BOOT
        elif v.in_failsafe:
            status = M.MAV_STATE_CRITICAL
        else:
            status = M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(mode), status, 3
        )

    def _sensor_bits(self) -> tuple[int, int, int]:
        v = self.vehicle
        nav, stale = v.nav, v.stale
        faulted = v.recent_fault_tasks(v.nav_t_us)
        bits = {
            M.MAV_SYS_STATUS_SENSOR_3D_GYRO: ("imu", "imu" not in stale),
            M.MAV_SYS_STATUS_SENSOR_3D_ACCEL: ("imu", "imu" not in stale),
            M.MAV_SYS_STATUS_SENSOR_3D_MAG: ("imu", nav.mag_gauss is not None and "imu" not in stale),
            M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: ("baro", "baro" not in stale),
            M.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE: ("airspeed", nav.airspeed_ok and "airspeed" not in stale),
            M.MAV_SYS_STATUS_SENSOR_GPS: ("gnss", nav.gps_ok),
            M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER: ("rc", not v.failsafes.is_active("rc_short")),
            M.MAV_SYS_STATUS_AHRS: ("imu", nav.attitude_ok and "estimate" not in faulted),
            M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL: ("imu", "control" not in faulted),
            M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION: ("imu", "control" not in faulted),
            M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL: (
                "gnss",
                not v.failsafes.is_active("gps") and "navigate" not in faulted,
            ),
            M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS: ("imu", "output" not in faulted),
        }
        present = enabled = health = 0
        board_present = v.board.sensors_present
        for bit, (needs, healthy) in bits.items():
            if needs in board_present:
                present |= bit
                enabled |= bit
                if healthy:
                    health |= bit
        return present, enabled, health

    def _build(self, name: str, now_us: int):
        v = self.vehicle
        nav = v.nav
        t_ms = int(now_us // 1000) & 0xFFFFFFFF
        if name == "ATTITUDE":
            p, q, r = nav.rates_rads
            return M.MAVLink_attitude_message(t_ms, nav.roll_rad, nav.pitch_rad, nav.yaw_rad, p, q, r)
        if name == "GLOBAL_POSITION_INT":
            vn, ve, vd = nav.vel_ned_mps
            hdg = int(math.degrees(nav.yaw_rad) % 360 * 100)
            return M.MAVLink_global_position_int_message(
                t_ms,
                int(nav.lat_deg * 1e7),
                int(nav.lon_deg * 1e7),
                int(nav.alt_msl_m * 1000),
                int(nav.alt_rel_m * 1000),
                _i16(vn * 100),
                _i16(ve * 100),
                _i16(vd * 100),
                hdg,
            )
        if name == "VFR_HUD":
            heading = int(math.degrees(nav.yaw_rad) % 360)
            throttle = int(round(v.telemetry.surfaces.throttle * 100))
            return M.MAVLink_vfr_hud_message(
                nav.airspeed_mps, nav.ground_speed_mps, heading, throttle, nav.alt_msl_m, -nav.vel_ned_mps[2]
            )
        if name == "GPS_RAW_INT":
            fix = nav.gps_fix_type if nav.gps_ok else 1
            vn, ve, _ = nav.vel_ned_mps
            cog = int(math.degrees(nav.course_rad) % 360 * 100)
            return M.MAVLink_gps_raw_int_message(
                now_us,
                fix,
                int(nav.lat_deg * 1e7),
                int(nav.lon_deg * 1e7),
                int(nav.alt_msl_m * 1000),
                65535,
                65535,
                int(nav.ground_speed_mps * 100) & 0xFFFF,
                cog,
                min(nav.gps_num_sats, 255),
            )
        if name == "SYS_STATUS":
            present, enabled, health = self._sensor_bits()
            load = int(min(self.load_report().get("load", 0.0), 1.0) * 1000)
            drops = sum(link.rejected for link in self.links) & 0xFFFF
            # errors_count1: contained task faults; 2: refused sensor samples; 3: messages whose
            # handler failed; 4: non-finite servo commands replaced by trim
            return M.MAVLink_sys_status_message(
                present,
                enabled,
                health,
                load,
                11100,
                -1,
                -1,
                drops,
                0,
                min(v.faults_total, 0xFFFF),
                min(v.estimator.rejected_samples, 0xFFFF),
                min(self.handler_errors, 0xFFFF),
                min(v.nonfinite_servo_commands, 0xFFFF),
            )
        if name == "NAV_CONTROLLER_OUTPUT":
            g = v.telemetry.guidance
            xtrack = g.track_error_m if g else 0.0
            return M.MAVLink_nav_controller_output_message(
                math.degrees(v.demands.roll_rad),
                math.degrees(v.demands.pitch_rad),
                int(math.degrees(nav.course_rad)),
                int(math.degrees(v.telemetry.target_bearing_rad)),
                int(min(v.telemetry.wp_dist_m, 65535)),
                v.demands.alt_rel_m - nav.alt_rel_m,
                v.demands.airspeed_mps - nav.airspeed_mps,
                xtrack,
            )
        if name == "MISSION_CURRENT":
            return M.MAVLink_mission_current_message(v.mission_current)
        if name == "SERVO_OUTPUT_RAW":
            pulses = [int(round(x)) for x in v.telemetry.pulses_us] + [0] * 8
            return M.MAVLink_servo_output_raw_message(now_us & 0xFFFFFFFF, 0, *pulses[:8])
        if name == "RC_CHANNELS":
            received = list(v.rc.receiver[0]) if v.rc.receiver else []
            ch = (received + [65535] * 18)[:18]
            return M.MAVLink_rc_channels_message(t_ms, len(received), *ch, 255)
        if name == "SCALED_PRESSURE":
            return M.MAVLink_scaled_pressure_message(
                t_ms, nav.pressure_pa / 100.0, 0.5 * RHO0_KGPM3 * nav.airspeed_mps**2 / 100.0, int(nav.temp_c * 100)
            )
        if name in ("RAW_IMU", "SCALED_IMU"):
            ax, ay, az = (_i16(a / GRAVITY_MPS2 * 1000) for a in nav.accel_mps2)
            gx, gy, gz = (_i16(w * 1000) for w in nav.rates_rads)
            mx, my, mz = (_i16(m * 1000) for m in (nav.mag_gauss or (0.0, 0.0, 0.0)))
            if name == "RAW_IMU":
                return M.MAVLink_raw_imu_message(now_us, ax, ay, az, gx, gy, gz, mx, my, mz)
            return M.MAVLink_scaled_imu_message(t_ms, ax, ay, az, gx, gy, gz, mx, my, mz)
        if name == "HOME_POSITION":
            return self._home_position()
        if name == "AUTOPILOT_VERSION":
            return self._autopilot_version()
        if name == "SYSTEM_TIME":
            return M.MAVLink_system_time_message(int(time.time() * 1e6), t_ms)
        return None

    def _home_position(self):
        home = self.vehicle.nav.home
        if home is None:
            return None
        return M.MAVLink_home_position_message(
            int(home.lat0_deg * 1e7), int(home.lon0_deg * 1e7), int(home.alt0_m * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
        )

    def _autopilot_version(self):
        caps = (
            M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        )
        return M.MAVLink_autopilot_version_message(
            caps, 0x00010000, 0, 0, 0, b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, 0, b"\0" * 18
        )

    # --- handlers: link ------------------------------------------------------------------
    def _on_heartbeat(self, link: Link, msg, now_us: int) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.vehicle.gcs_heartbeat(now_us)

    def _on_ping(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system == 0:
            self._send(
                link, M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent())
            )

    def _on_timesync(self, link: Link, msg, now_us: int) -> None:
        if msg.tc1 == 0:
            self._send(link, M.MAVLink_timesync_message(now_us * 1000, msg.ts1))

    def _on_request_data_stream(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        groups = (
            STREAM_GROUPS.values()
            if msg.req_stream_id == M.MAV_DATA_STREAM_ALL
            else [STREAM_GROUPS.get(msg.req_stream_id, ())]
        )
        rate = msg.req_message_rate if msg.start_stop else 0
        for group in groups:
            for name in group:
                link.rates_hz[name] = float(rate)

    def _on_setup_signing(self, link: Link, msg, now_us: int) -> None:
        key = bytes(msg.secret_key)
        if not any(key):
            if self.require_signing:
                self.statustext(M.MAV_SEVERITY_WARNING, "Signing required: disable refused")
                return
            link.mav.signing.secret_key = None
            link.mav.signing.sign_outgoing = False
            self.statustext(M.MAV_SEVERITY_INFO, "Signing disabled")
            return
        self.signing_key = key
        for each in self.links:
            self._enable_signing(each, key)
        self.statustext(M.MAV_SEVERITY_INFO, "Signing key set")

    # --- handlers: sticks ----------------------------------------------------------------
    def _on_manual_control(self, link: Link, msg, now_us: int) -> None:
        if msg.target not in (0, self.system_id):
            return

        def pulse(axis: int, lo: float = -1000.0) -> int:
            return int(1500 + max(-1000, min(1000, axis)) / 2) if lo < 0 else int(1000 + max(0, min(1000, axis)))

        channels = (pulse(msg.y), pulse(-msg.x), pulse(msg.z, 0.0), pulse(msg.r), *UNSET_CHANNELS)
        self._override(channels, now_us)

    def _on_rc_channels_override(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        raw = [
            msg.chan1_raw,
            msg.chan2_raw,
            msg.chan3_raw,
            msg.chan4_raw,
            msg.chan5_raw,
            msg.chan6_raw,
            msg.chan7_raw,
            msg.chan8_raw,
        ]
        override = self.vehicle.rc.override
        prev = override[0] if override else (1500, 1500, 1000, 1500, *UNSET_CHANNELS)
        channels = tuple(r if 800 <= r <= 2200 else p for r, p in zip(raw, prev, strict=True))
        self._override(channels, now_us)

    def _override(self, channels: tuple[int, ...], now_us: int) -> None:
        self.vehicle.rc_override(channels, now_us)  # refused while a receiver with signal flies

    # --- handlers: modes and commands ----------------------------------------------------
    def _on_set_mode(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system == self.system_id:
            ok, text = self.vehicle.set_mode(msg.custom_mode)
            if not ok:
                self.statustext(M.MAV_SEVERITY_WARNING, f"Mode change refused: {text}")

    def _on_command_long(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        # COMMAND_LONG carries no frame: a position in it is taken relative to home, as ArduPilot does
        self._command(link, msg, msg.command, params, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, now_us)

    def _on_command_int(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x * 1e-7, msg.y * 1e-7, msg.z)
        self._command(link, msg, msg.command, params, msg.frame, now_us)

    def _command(self, link: Link, msg, command: int, p: tuple, frame: int, now_us: int) -> None:
        v = self.vehicle
        ok, text = True, ""
        result = None
        after: list = []  # messages the command asked for, sent after its COMMAND_ACK
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            ok, text = v.arm(force) if p[0] > 0.5 else v.disarm(force)
        elif command == M.MAV_CMD_DO_SET_MODE:
            ok, text = v.set_mode(int(p[1])) if math.isfinite(p[1]) else (False, "mode is not a number")
        elif command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ok, text = v.set_mode(Mode.RTL)
        elif command == M.MAV_CMD_MISSION_START:
            ok, text = v.start_mission(int(p[0]) if math.isfinite(p[0]) else 1)
        elif command == M.MAV_CMD_DO_SET_HOME:
            ok, text = v.set_home_here() if p[0] > 0.5 else v.set_home(p[4], p[5], p[6])
        elif command == M.MAV_CMD_DO_REPOSITION:
            ok, text = self._reposition(p, frame)
        elif command == M.MAV_CMD_DO_CHANGE_SPEED:
            ok, text = v.change_speed(p[1])
        elif command == M.MAV_CMD_REQUEST_MESSAGE:
            result, text = self._request_message(int(p[0]) if math.isfinite(p[0]) else -1, now_us, after)
        elif command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            result, text = self._set_interval(link, int(p[0]) if math.isfinite(p[0]) else -1, p[1])
        elif command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            after.append(self._autopilot_version())
        elif command == M.MAV_CMD_GET_HOME_POSITION:
            msg_home = self._home_position()
            if msg_home is None:
                result, text = M.MAV_RESULT_TEMPORARILY_REJECTED, "no home yet"
            else:
                after.append(msg_home)
        else:
            result, text = M.MAV_RESULT_UNSUPPORTED, f"command {command} unsupported"
        if result is None:
            result = M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED
        self._send(
            link, M.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        )
        for reply in after:
            self._send(link, reply)
        if text and result != M.MAV_RESULT_ACCEPTED:
            self.statustext(M.MAV_SEVERITY_WARNING, text)

    def _reposition(self, p: tuple, frame: int) -> tuple[bool, str]:
        """DO_REPOSITION: GLOBAL frames are AMSL, GLOBAL_RELATIVE_ALT relative to home; others refused."""
        if frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            relative = False
        elif frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            relative = True
        else:
            return False, f"reposition: frame {frame} unsupported"
        return self.vehicle.reposition(p[4], p[5], p[6], relative)

    def _message_name(self, msg_id: int) -> str | None:
        cls = mavlink.mavlink_map.get(msg_id)
        return cls.msgname if cls else None

    def _request_message(self, msg_id: int, now_us: int, after: list) -> tuple[int, str]:
        name = self._message_name(msg_id)
        if msg_id == M.MAVLINK_MSG_ID_PARAM_VALUE:
            return M.MAV_RESULT_UNSUPPORTED, "use PARAM_REQUEST_READ"
        msg = self._build(name, now_us) if name else None
        if msg is None:
            return M.MAV_RESULT_UNSUPPORTED, f"message {msg_id} unsupported"
        after.append(msg)
        return M.MAV_RESULT_ACCEPTED, ""

    def _set_interval(self, link: Link, msg_id: int, interval_us: float) -> tuple[int, str]:
        name = self._message_name(msg_id)
        if name is None or self._build(name, 0) is None and name not in ("HOME_POSITION",):
            return M.MAV_RESULT_UNSUPPORTED, f"message {msg_id} cannot be streamed"
        if interval_us == -1:
            link.rates_hz[name] = 0.0
        elif interval_us == 0:
            link.rates_hz[name] = float(DEFAULT_RATES_HZ.get(name, 0))
        elif interval_us < 1000 or interval_us > 60e6:
            return M.MAV_RESULT_DENIED, f"interval {interval_us:g} us outside 1e3..6e7"
        else:
            link.rates_hz[name] = 1e6 / interval_us
        return M.MAV_RESULT_ACCEPTED, ""

    # --- handlers: parameters ------------------------------------------------------------
    def _param_value(self, name: str):
        reg = self.vehicle.params
        spec = reg.spec(name)
        ptype = M.MAV_PARAM_TYPE_INT32 if spec.integer else M.MAV_PARAM_TYPE_REAL32
        return M.MAVLink_param_value_message(name.encode(), reg[name], ptype, len(reg), reg.index(name))

    def _on_param_request_list(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system in (0, self.system_id):
            link.param_queue.clear()
            link.param_queue.extend(range(len(self.vehicle.params)))

    def _service_params(self, link: Link) -> None:
        names = self.vehicle.params.names()
        for _ in range(min(PARAMS_PER_SERVICE, len(link.param_queue))):
            self._send(link, self._param_value(names[link.param_queue.popleft()]))

    def _on_param_request_read(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        reg = self.vehicle.params
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
        if msg.param_index >= 0:
            names = reg.names()
            if msg.param_index >= len(names):
                self.statustext(M.MAV_SEVERITY_WARNING, f"No parameter index {msg.param_index}")
                return
            name = names[msg.param_index]
        if name not in reg:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Unknown parameter {name}"[:50])
            return
        self._send(link, self._param_value(name))

    def _on_param_set(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system not in (0, self.system_id):
            return
        reg = self.vehicle.params
        name = msg.param_id
        if name not in reg:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Unknown parameter {name}"[:50])
            return
        try:
            reg.set(name, float(msg.param_value))
        except ParamError as err:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Refused: {err}"[:50])
        else:
            if self.on_params_changed:
                self.on_params_changed()
        for each in self.links:
            self._send(each, self._param_value(name))

    # --- handlers: missions --------------------------------------------------------------
    def _mission_ack(self, link: Link, msg, result: int, mission_type: int = 0) -> None:
        self._send(
            link, M.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(), result, mission_type)
        )

    def _on_mission_count(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system != self.system_id:
            return
        if getattr(msg, "mission_type", 0) != M.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(link, msg, M.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.count > 500:
            self._mission_ack(link, msg, M.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self.vehicle.load_mission(Mission())
            self._mission_ack(link, msg, M.MAV_MISSION_ACCEPTED)
            return
        link.upload = _Upload(msg.count, [None] * msg.count, gcs=(msg.get_srcSystem(), msg.get_srcComponent()))
        self._request_item(link, 0)

    def _request_item(self, link: Link, seq: int) -> None:
        up = link.upload
        assert up is not None
        up.next_seq = seq
        up.last_request_s = time.monotonic()
        sysid, compid = up.gcs
        self._send(link, M.MAVLink_mission_request_int_message(sysid, compid, seq, 0))

    def _service_upload(self, link: Link) -> None:
        up = link.upload
        if up is None or time.monotonic() - up.last_request_s < MISSION_TIMEOUT_S:
            return
        if up.retries >= MISSION_RETRIES:
            sysid, compid = up.gcs
            self._send(link, M.MAVLink_mission_ack_message(sysid, compid, M.MAV_MISSION_OPERATION_CANCELLED, 0))
            self.statustext(M.MAV_SEVERITY_WARNING, "Mission upload timed out; old mission kept")
            link.upload = None
            return
        up.retries += 1
        self._request_item(link, up.next_seq)

    def _on_mission_item_int(self, link: Link, msg, now_us: int) -> None:
        self._mission_item(link, msg, msg.x, msg.y)

    def _on_mission_item(self, link: Link, msg, now_us: int) -> None:
        self._mission_item(link, msg, int(round(msg.x * 1e7)), int(round(msg.y * 1e7)))

    def _mission_item(self, link: Link, msg, lat_e7: int, lon_e7: int) -> None:
        if msg.target_system != self.system_id:
            return
        up = link.upload
        if up is None:
            self._mission_ack(link, msg, M.MAV_MISSION_DENIED)
            return
        if msg.seq != up.next_seq:
            if msg.seq < up.next_seq:
                return  # a duplicate of one we have; the pending request stands
            self._mission_ack(link, msg, M.MAV_MISSION_INVALID_SEQUENCE)
            return
        frame = {
            M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL_INT,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        }.get(msg.frame, msg.frame)
        item = MissionItem(
            msg.seq,
            msg.command,
            frame,
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            lat_e7,
            lon_e7,
            msg.z,
            msg.current,
            msg.autocontinue,
        )
        if msg.seq > 0:
            try:
                item.validate(up.count)
            except MissionError as err:
                self._mission_ack(link, msg, err.result)
                self.statustext(M.MAV_SEVERITY_WARNING, f"Mission refused: {err}"[:50])
                link.upload = None
                return
        up.items[msg.seq] = item
        up.retries = 0
        if msg.seq + 1 < up.count:
            self._request_item(link, msg.seq + 1)
            return
        try:
            mission = Mission.from_items([item for item in up.items if item is not None])
        except MissionError as err:
            self._mission_ack(link, msg, err.result)
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission refused: {err}"[:50])
            link.upload = None
            return
        link.upload = None
        self.vehicle.load_mission(mission)
        self._mission_ack(link, msg, M.MAV_MISSION_ACCEPTED)
        self.statustext(M.MAV_SEVERITY_INFO, f"Mission: {len(mission) - 1} items accepted")

    def _on_mission_request_list(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system != self.system_id:
            return
        if getattr(msg, "mission_type", 0) != M.MAV_MISSION_TYPE_MISSION:
            self._send(
                link, M.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type)
            )
            return
        count = len(self._mission_for_download())
        self._send(link, M.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), count, 0))

    def _mission_for_download(self) -> Mission:
        v = self.vehicle
        if len(v.mission) or v.nav.home is None:
            return v.mission
        h = v.nav.home
        return Mission(
            (MissionItem(0, 16, 0, lat_e7=int(h.lat0_deg * 1e7), lon_e7=int(h.lon0_deg * 1e7), alt_m=h.alt0_m),)
        )

    def _on_mission_request_int(self, link: Link, msg, now_us: int) -> None:
        self._send_item(link, msg)

    def _on_mission_request(self, link: Link, msg, now_us: int) -> None:
        self._send_item(link, msg)

    def _send_item(self, link: Link, msg) -> None:
        if msg.target_system != self.system_id:
            return
        mission = self._mission_for_download()
        if not 0 <= msg.seq < len(mission):
            self._mission_ack(link, msg, M.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = mission.items[msg.seq]
        current = 1 if msg.seq == self.vehicle.mission_current else 0
        self._send(
            link,
            M.MAVLink_mission_item_int_message(
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                it.seq,
                it.frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.lat_e7,
                it.lon_e7,
                it.alt_m,
                0,
            ),
        )

    def _on_mission_ack(self, link: Link, msg, now_us: int) -> None:
        pass  # end of a download; nothing is pending on our side

    def _on_mission_clear_all(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system != self.system_id:
            return
        self.vehicle.load_mission(Mission())
        self._mission_ack(link, msg, M.MAV_MISSION_ACCEPTED)

    def _on_mission_set_current(self, link: Link, msg, now_us: int) -> None:
        if msg.target_system != self.system_id:
            return
        if self.vehicle.set_mission_current(msg.seq):
            self._send(link, M.MAVLink_mission_current_message(self.vehicle.mission_current))
        else:
            self.statustext(M.MAV_SEVERITY_WARNING, f"Mission item {msg.seq} does not exist")


def _i16(x: float) -> int:
    return max(-32768, min(32767, int(round(x))))


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's convention: the signing key is SHA-256 of the passphrase."""
    import hashlib

    return hashlib.sha256(passphrase.encode()).digest()


def load_key(path_or_passphrase: str) -> bytes:
    if os.path.exists(path_or_passphrase):
        data = open(path_or_passphrase, "rb").read().strip()
        if len(data) == 64:
            return bytes.fromhex(data.decode())
        return key_from_passphrase(data.decode())
    return key_from_passphrase(path_or_passphrase)
