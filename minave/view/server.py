"""The view's process: a MAVLink ground-station client and the web server of its page.

Theory of operation
-------------------
Two threads of control share one ``Telemetry`` under a lock:
  * ``VehicleLink`` (a thread) owns the pymavlink connection. It folds every message into
    the telemetry, sends the ground station's heartbeat (1 Hz, which the vehicle's GCS
    failsafe watches), asks for the streams the page draws (SET_MESSAGE_INTERVAL) and the
    parameters once the vehicle is heard, reads the followed path (``@MINAVE/path.json``
    over MAVLink FTP), the mission and the fence every ``LAYERS_REFRESH_S``, and sends what
    the page asks for (PARAM_SET, DO_SET_MODE, arm/disarm, DO_REPOSITION) from a queue.
    Waiting for an FTP or mission reply, it keeps folding the other messages in.
  * the aiohttp application (asyncio) serves the page and its files, and a WebSocket at
    ``/ws``: a tab that connects is first sent the plots' last minute and the gains' specs
    (``Telemetry.history``), then every 1/rate seconds one snapshot, encoded once for every open tab;
    commands come back as JSON and go on the link's queue. ``/state.json`` serves the same
    snapshot (for tests and the bench).
Nothing the page sends reaches the vehicle unchecked: a command is one of ``COMMANDS``, its
arguments are numbers in range, and anything else is answered with an error and dropped.

Only the view's own page may talk to it: every request (the page, its files, ``/state.json``,
the WebSocket) must name the view's own address in its ``Host`` header (a page that rebinds
its DNS name to 127.0.0.1 sends its own name there) and, when a browser sends an ``Origin``
(it always does for a WebSocket), that origin must be the view's; anything else is refused
with 403 and logged. Commands further need the run's token, drawn at start and printed in
the address the view prints (``http://127.0.0.1:8080/?token=...``, as Jupyter does): the page
hands it to the WebSocket, and a socket opened without it sees the telemetry but its commands
are refused, logged, and never reach the link.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import math
import queue
import secrets
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.ftp_client import ftp_read
from autopilot.link.mission_client import MissionDownloadError, mission_download
from autopilot.vehicle.modes import Mode
from minave.view.telemetry import Telemetry

__all__ = ["ViewServer", "VehicleLink", "COMMANDS", "serve", "STREAM_RATES_HZ", "ViewStartError"]

M = mavlink
STATIC = Path(__file__).with_name("static")
GCS_SYSTEM, GCS_COMPONENT = 255, 191
HEARTBEAT_PERIOD_S = 1.0
LAYERS_REFRESH_S = 5.0
# what the page draws, and how often it asks for it (MAVLink message id: Hz)
STREAM_RATES_HZ = {
    M.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 10.0,
    M.MAVLINK_MSG_ID_DEBUG_VECT: 10.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
}
MODE_BUTTONS = ("MANUAL", "FBWA", "AUTO", "LOITER", "RTL", "GUIDED")
LOOPBACK_NAMES = ("127.0.0.1", "localhost")  # the names a page on this machine reaches the view by
REFUSAL_NOTE_S = 5.0  # the page's console gets one refusal note in this long


class ViewStartError(RuntimeError):
    """The view cannot listen where it was asked to; the message names the option to change."""


class VehicleLink(threading.Thread):
    """The MAVLink side of the view (see the module docstring)."""

    def __init__(self, url: str, telemetry: Telemetry, lock: threading.Lock) -> None:
        super().__init__(name="minave-view-link", daemon=True)
        self.conn = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM, source_component=GCS_COMPONENT)
        self.telemetry, self.lock = telemetry, lock
        self.outbox: queue.Queue[Callable[[], None]] = queue.Queue(maxsize=100)
        self.stopping = threading.Event()
        self.target: tuple[int, int] | None = None
        self.next_heartbeat_s = 0.0
        self.next_layers_s = 0.0
        self.ftp_seq = 0
        self.errors = 0

    # --- the loop ---------------------------------------------------------------------------
    def run(self) -> None:
        while not self.stopping.is_set():
            try:
                self._cycle()
            except Exception as err:  # contained, counted, shown: the next cycle retries
                self.errors += 1
                self._note(f"view link: {err}")
                time.sleep(0.2)

    def _cycle(self) -> None:
        msg = self.conn.recv_match(blocking=True, timeout=0.02)
        if msg is not None:
            self.fold_in(msg)
        now = time.monotonic()
        if now >= self.next_heartbeat_s:
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            self.next_heartbeat_s = now + HEARTBEAT_PERIOD_S
        while True:
            try:
                self.outbox.get_nowait()()
            except queue.Empty:
                break
        if self.target is not None and now >= self.next_layers_s:
            self.next_layers_s = now + LAYERS_REFRESH_S
            self.read_layers()

    def fold_in(self, msg: Any) -> None:
        if msg.get_type() == "BAD_DATA":
            return
        with self.lock:
            self.telemetry.ingest(msg, time.monotonic())
        if self.target is None and msg.get_type() == "HEARTBEAT" and msg.type != M.MAV_TYPE_GCS:
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
            self._ask_streams_and_params()

    def _note(self, text: str) -> None:
        with self.lock:
            self.telemetry.console_count += 1
            self.telemetry.console.append({"id": self.telemetry.console_count, "severity": 4, "text": text})

    # --- what the view asks for on its own --------------------------------------------------
    def _ask_streams_and_params(self) -> None:
        sysid, compid = self.target or (1, 1)
        for msg_id, hz in STREAM_RATES_HZ.items():
            self.conn.mav.command_long_send(
                sysid, compid, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz, 0, 0, 0, 0, 0
            )
        self.conn.mav.param_request_list_send(sysid, compid)

    # an FtpPeer over the connection that folds in whatever else arrives while it waits
    def send(self, msg: Any) -> None:
        sysid, compid = self.target or (1, 1)
        if msg.get_type() == "FILE_TRANSFER_PROTOCOL":
            msg.target_system, msg.target_component = sysid, compid
        self.conn.mav.send(msg)

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.05))
            if msg is None:
                continue
            if accept(msg):
                return msg
            self.fold_in(msg)
        return None

    def read_layers(self) -> None:
        """The followed path, the mission and the fence, read from the vehicle now."""
        with self.lock:
            in_auto = self.telemetry.mode == Mode.AUTO.name
        data, _, self.ftp_seq = ftp_read(self, "@MINAVE/path.json", self.ftp_seq)
        points = json.loads(data).get("points") if data else []
        path = (
            [
                (float(p[0]), float(p[1]))
                for p in points
                if isinstance(p, list) and len(p) == 2 and all(math.isfinite(x) for x in p)
            ]
            if isinstance(points, list)
            else []
        )
        mission = self._download(M.MAV_MISSION_TYPE_MISSION)
        fence = self._download(M.MAV_MISSION_TYPE_FENCE)
        with self.lock:
            in_auto = in_auto and self.telemetry.mode == Mode.AUTO.name
            self.telemetry.layers_read(path, mission[1:], fence, in_auto)  # mission item 0 is home

    def _download(self, mission_type: int) -> list[tuple[float, float]]:
        """The items' positions of one mission type; [] when the vehicle does not give them
        (the next poll asks again)."""
        try:
            got = mission_download(self, mission_type, self.target or (1, 1), retries=0)
        except MissionDownloadError:
            return []
        return [(item.x * 1e-7, item.y * 1e-7) for item in got.items if item.x or item.y]

    # --- what the page asks for -------------------------------------------------------------
    def submit(self, send: Callable[[], None]) -> None:
        try:
            self.outbox.put_nowait(send)
        except queue.Full:
            self._note("view: command queue full, command dropped")

    def close(self) -> None:
        self.stopping.set()
        self.join(timeout=2.0)
        self.conn.close()


def _number(cmd: dict, key: str, lo: float, hi: float) -> float:
    value = cmd.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{key} {value} outside {lo}..{hi}")
    return float(value)


def _param(link: VehicleLink, telemetry: Telemetry, cmd: dict) -> str:
    name = cmd.get("name")
    if not isinstance(name, str) or not name.isascii() or not 0 < len(name) <= 16:
        raise ValueError(f"parameter name must be 1..16 ASCII characters, got {name!r}")
    value = _number(cmd, "value", -1e9, 1e9)
    sysid, compid = link.target or (1, 1)
    telemetry.param_asked(name, value, time.monotonic())
    link.submit(lambda: link.conn.mav.param_set_send(sysid, compid, name.encode(), value, M.MAV_PARAM_TYPE_REAL32))
    return f"PARAM_SET {name} {value:g}"


def _mode(link: VehicleLink, telemetry: Telemetry, cmd: dict) -> str:
    name = cmd.get("mode")
    if name not in MODE_BUTTONS:
        raise ValueError(f"mode must be one of {', '.join(MODE_BUTTONS)}, got {name!r}")
    sysid, compid = link.target or (1, 1)
    custom = float(Mode[name])
    link.submit(
        lambda: link.conn.mav.command_long_send(
            sysid, compid, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom, 0, 0, 0, 0, 0
        )
    )
    return f"DO_SET_MODE {name}"


def _arm(link: VehicleLink, telemetry: Telemetry, cmd: dict) -> str:
    arm = cmd.get("arm")
    if not isinstance(arm, bool):
        raise ValueError(f"arm must be true or false, got {arm!r}")
    sysid, compid = link.target or (1, 1)
    link.submit(
        lambda: link.conn.mav.command_long_send(
            sysid, compid, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0
        )
    )
    return "ARM" if arm else "DISARM"


def _goto(link: VehicleLink, telemetry: Telemetry, cmd: dict) -> str:
    north, east = _number(cmd, "north_m", -1e5, 1e5), _number(cmd, "east_m", -1e5, 1e5)
    if telemetry.home is None:
        raise ValueError("no home position yet: the map has no origin to go from")
    lat, lon, _ = telemetry.home.to_lla(north, east, 0.0)
    telemetry.guided_ne = (north, east)
    sysid, compid = link.target or (1, 1)
    link.submit(
        lambda: link.conn.mav.command_int_send(
            sysid,
            compid,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1.0,
            M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
            0,
            math.nan,
            int(lat * 1e7),
            int(lon * 1e7),
            math.nan,
        )
    )
    return f"DO_REPOSITION {north:.0f} m N, {east:.0f} m E"


COMMANDS: dict[str, Callable[[VehicleLink, Telemetry, dict], str]] = {
    "param": _param,
    "mode": _mode,
    "arm": _arm,
    "goto": _goto,
}


class ViewServer:
    """The page, its files, the WebSocket and the broadcast of snapshots at ``rate_hz``, to the
    view's own page only (see the module docstring): ``host``:``port`` is where it listens,
    ``token`` the run's (drawn when not given)."""

    def __init__(
        self, gcs_url: str, rate_hz: float = 10.0, host: str = "127.0.0.1", port: int = 8080, token: str | None = None
    ) -> None:
        self.telemetry = Telemetry()
        self.lock = threading.Lock()
        self.link = VehicleLink(gcs_url, self.telemetry, self.lock)
        self.rate_hz = rate_hz
        self.host, self.port = host, port
        self.token = token or secrets.token_urlsafe(24)
        self.refused = self.refused_noted = 0
        self.next_refusal_note_s = 0.0
        self.sockets: set[web.WebSocketResponse] = set()
        self.app = web.Application(middlewares=[self._own_page_only])
        self.app.add_routes(
            [
                web.get("/", self._index),
                web.get("/ws", self._ws),
                web.get("/state.json", self._state),
                web.static("/static", STATIC),
            ]
        )
        self.app.on_startup.append(self._start)
        self.app.on_cleanup.append(self._stop)
        self.broadcasts = 0

    @property
    def address(self) -> str:
        """The page's address with the run's token: the one to open."""
        return f"http://{self.host}:{self.port}/?token={self.token}"

    def allowed_hosts(self) -> set[str]:
        names = {self.host, *LOOPBACK_NAMES} if self.host in LOOPBACK_NAMES else {self.host}
        return {f"{name}:{self.port}" for name in names}

    def refusal(self, host: str | None, origin: str | None) -> str | None:
        """Why a request with these ``Host`` and ``Origin`` headers is not the view's own page's
        (None: it is)."""
        hosts = self.allowed_hosts()
        if host not in hosts:
            return f"Host {host!r} is not the view's address"
        if origin is not None and origin.removeprefix("http://") not in hosts:
            return f"Origin {origin!r} is not the view's page"
        return None

    @web.middleware
    async def _own_page_only(self, request: web.Request, handler: Callable) -> web.StreamResponse:
        reason = self.refusal(request.headers.get("Host"), request.headers.get("Origin"))
        if reason is not None:
            self.log_refusal(f"{request.method} {request.path}: {reason}")
            raise web.HTTPForbidden(text=f"minave view: {reason}\n")
        return await handler(request)

    def log_refusal(self, text: str) -> None:
        """A refused request or command: counted and on the view's console; on the page's at
        most once every REFUSAL_NOTE_S (with the count since), so a page that keeps knocking
        cannot push the vehicle's messages off it."""
        self.refused += 1
        print(f"minave view: refused {text}", file=sys.stderr, flush=True)
        now = time.monotonic()
        if now >= self.next_refusal_note_s:
            since = self.refused - self.refused_noted
            self.link._note(f"view refused {text}" + (f" ({since} refusals since the last note)" if since > 1 else ""))
            self.refused_noted, self.next_refusal_note_s = self.refused, now + REFUSAL_NOTE_S

    async def _index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def _state(self, request: web.Request) -> web.Response:
        with self.lock:
            return web.json_response(self.telemetry.snapshot(time.monotonic()))

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        may_command = hmac.compare_digest(request.query.get("token", "").encode(), self.token.encode())
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self.sockets.add(ws)
        try:
            with self.lock:
                history, layers = self.telemetry.history(), self.telemetry.map_layers()
            await ws.send_str(json.dumps({"type": "history", **history}))  # the plots' last minute
            await ws.send_str(json.dumps({"type": "layers", **layers}))
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                if may_command:
                    reply = self.handle_command(msg.data)
                else:
                    self.log_refusal("a command from a socket without the run's token")
                    reply = {
                        "ok": False,
                        "error": "commands need the run's token: open the address minave view printed",
                    }
                await ws.send_str(json.dumps({"type": "reply", **reply}))
        finally:
            self.sockets.discard(ws)
        return ws

    def handle_command(self, text: str) -> dict[str, Any]:
        try:
            cmd = json.loads(text)
            if not isinstance(cmd, dict) or cmd.get("op") not in COMMANDS:
                raise ValueError(f"op must be one of {', '.join(COMMANDS)}")
            with self.lock:
                sent = COMMANDS[cmd["op"]](self.link, self.telemetry, cmd)
            return {"ok": True, "sent": sent}
        except (ValueError, TypeError) as err:  # json.JSONDecodeError is a ValueError
            return {"ok": False, "error": str(err)}

    async def _broadcast(self) -> None:
        period = 1.0 / self.rate_hz
        next_layers = 0.0
        while True:
            await asyncio.sleep(period - (time.monotonic() % period))
            now = time.monotonic()
            try:
                with self.lock:
                    self.telemetry.record()
                    state = json.dumps({"type": "state", **self.telemetry.snapshot(now)})
                    layers = (
                        json.dumps({"type": "layers", **self.telemetry.map_layers()}) if now >= next_layers else None
                    )
            except Exception as err:  # contained and counted: the next tick tries again
                self.link.errors += 1
                self.link._note(f"view broadcast: {err}")
                continue
            if layers is not None:
                next_layers = now + 1.0
            self.broadcasts += 1
            for ws in list(self.sockets):
                try:
                    await ws.send_str(state)
                    if layers is not None:
                        await ws.send_str(layers)
                except (ConnectionResetError, RuntimeError):
                    self.sockets.discard(ws)

    async def _start(self, app: web.Application) -> None:
        self.link.start()
        app["broadcast"] = asyncio.create_task(self._broadcast())

    async def _stop(self, app: web.Application) -> None:
        app["broadcast"].cancel()
        for ws in list(self.sockets):
            await ws.close()
        await asyncio.to_thread(self.link.close)


def serve(gcs_url: str, port: int, rate_hz: float = 10.0, host: str = "127.0.0.1") -> None:
    """``minave view``: run until interrupted, printing the page's address (with the run's
    token) once it listens. ViewStartError when the vehicle link or the page cannot listen:
    a ``udpin`` port another program holds is refused too (pymavlink would share it, and the
    stream would go to one of the two)."""
    try:
        if gcs_url.startswith("udpin:"):
            listen_host, _, listen_port = gcs_url.removeprefix("udpin:").rpartition(":")
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # no SO_REUSEADDR
                probe.bind((listen_host, int(listen_port)))
        server = ViewServer(gcs_url, rate_hz, host, port)
    except (OSError, ValueError) as err:
        why = getattr(err, "strerror", None) or err
        raise ViewStartError(f"cannot listen for the vehicle on {gcs_url} ({why}); choose another --gcs") from None
    try:
        sock = socket.create_server((host, port))
        server.port = sock.getsockname()[1]
    except OSError as err:
        server.link.conn.close()
        raise ViewStartError(
            f"cannot serve the page on {host}:{port} ({err.strerror or err}); choose another --port"
        ) from None

    def ready(_runner: Any = None) -> None:
        print(f"minave view: open {server.address} (vehicle link {gcs_url})", flush=True)

    web.run_app(server.app, sock=sock, print=ready, handle_signals=True)
