"""Only the view's own page flies the aircraft: a real ``minave view`` process, a stand-in
vehicle that records the commands reaching it, and clients that are not the page: a raw
aiohttp client (a foreign ``Origin``, a foreign ``Host``, a command without the run's token or
with a wrong one) and a page from another origin in headless Chromium (skipped without it)."""

from __future__ import annotations

import asyncio
import json
import shutil
import threading
import time
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import aiohttp
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from minave.cli import view_address, view_command, view_ready
from sitl.runners.launch import start_process, stop_process
from sitl.runners.orchestrate import free_tcp_port, free_udp_port
from tests.conftest import wait_for

EVIL = "http://evil.example"


class Vehicle:
    """A MAVLink vehicle that heartbeats at the view and keeps every COMMAND_LONG it receives."""

    def __init__(self, udp_port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{udp_port}", source_system=1, source_component=1)
        self.commands: list[tuple[int, float]] = []
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        next_beat = 0.0
        while not self.stopping.is_set():
            if time.monotonic() >= next_beat:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 10, 4)
                next_beat = time.monotonic() + 0.5
            msg = self.conn.recv_match(type="COMMAND_LONG", blocking=True, timeout=0.05)
            if msg is not None:
                self.commands.append((msg.command, msg.param2))

    def mode_commands(self) -> list[float]:
        return [custom for command, custom in self.commands if command == mavlink.MAV_CMD_DO_SET_MODE]

    def close(self) -> None:
        self.stopping.set()
        self.thread.join(timeout=2)
        self.conn.close()


@pytest.fixture(scope="module")
def view():
    udp, web = free_udp_port(), free_tcp_port()
    proc, line = start_process(view_command(f"udpin:127.0.0.1:{udp}", web), view_ready(web), drain=False)
    log: list[str] = []  # what the view prints (its refusals), read as it prints it
    threading.Thread(target=lambda: log.extend(proc.stdout), daemon=True).start()
    vehicle = Vehicle(udp)
    try:
        yield {"port": web, "address": view_address(line), "vehicle": vehicle, "log": log}
    finally:
        vehicle.close()
        stop_process(proc)


def _token(view) -> str:
    return view["address"].partition("?token=")[2]


def _console(view) -> list[dict]:
    """The page's console lines ({"id", "severity", "text"})."""
    with urllib.request.urlopen(f"http://127.0.0.1:{view['port']}/state.json", timeout=5) as r:
        return json.loads(r.read())["console"]


def _logged(view, text: str) -> bool:
    """Whether the view has printed a refusal containing ``text`` (within a second)."""
    deadline = time.monotonic() + 1.0
    while not any("refused" in line and text in line for line in view["log"]):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


async def _command(port: int, query: str, origin: str | None = None) -> dict:
    """The view's reply to one RTL command on a socket opened with ``query``."""
    headers = {"Origin": origin} if origin else {}
    async with aiohttp.ClientSession() as session:
        async with session.ws_connect(f"ws://127.0.0.1:{port}/ws{query}", headers=headers) as ws:
            await ws.send_str(json.dumps({"op": "mode", "mode": "RTL"}))
            while True:
                msg = json.loads((await ws.receive(timeout=5)).data)
                if msg["type"] == "reply":
                    return msg


async def _get_status(port: int, path: str, headers: dict[str, str]) -> int:
    async with aiohttp.ClientSession() as session:
        async with session.get(f"http://127.0.0.1:{port}{path}", headers=headers) as r:
            return r.status


def test_the_view_prints_its_address_with_a_token_of_the_run(view):
    assert view["address"].startswith(f"http://127.0.0.1:{view['port']}/?token=")
    assert len(_token(view)) >= 32


def test_a_socket_from_another_origin_is_refused_with_403_and_logged(view):
    with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
        asyncio.run(_command(view["port"], f"?token={_token(view)}", origin=EVIL))
    assert refused.value.status == 403
    assert _logged(view, "GET /ws: Origin 'http://evil.example'")
    assert view["vehicle"].mode_commands() == []


@pytest.mark.parametrize("path", ["/state.json", "/", "/static/app.js", "/ws"])
def test_a_foreign_host_header_is_refused_on_every_route(view, path):
    port = view["port"]
    assert asyncio.run(_get_status(port, path, {"Host": f"evil.example:{port}"})) == 403
    assert asyncio.run(_get_status(port, path, {"Origin": EVIL})) == 403
    if path != "/ws":  # a plain GET of the socket is no handshake
        assert asyncio.run(_get_status(port, path, {"Host": f"localhost:{port}"})) == 200


def test_a_page_that_keeps_knocking_gets_one_note_on_the_console_in_five_seconds(view):
    port = view["port"]
    seen = max((line["id"] for line in _console(view)), default=0)
    time.sleep(5.1)  # past the last note's period
    for _ in range(40):
        assert asyncio.run(_get_status(port, "/state.json", {"Origin": EVIL})) == 403
    notes = [line["text"] for line in _console(view) if line["id"] > seen and "refused" in line["text"]]
    assert len(notes) == 1, notes
    assert sum("GET /state.json: Origin 'http://evil.example'" in line for line in view["log"]) >= 40


def test_a_command_without_the_token_or_with_a_wrong_one_is_refused_and_never_reaches_the_vehicle(view):
    vehicle = view["vehicle"]
    wait_for(lambda: vehicle.commands, 10, 0.1, "the view's stream requests (it heard the vehicle)")
    for query in ("", "?token=", "?token=not-the-token", f"?token={_token(view)}x"):
        reply = asyncio.run(_command(view["port"], query, origin=f"http://127.0.0.1:{view['port']}"))
        assert not reply["ok"] and "token" in reply["error"]
    time.sleep(0.5)
    assert vehicle.mode_commands() == []
    assert _logged(view, "without the run's token")
    reply = asyncio.run(_command(view["port"], f"?token={_token(view)}", origin=f"http://127.0.0.1:{view['port']}"))
    assert reply == {"type": "reply", "ok": True, "sent": "DO_SET_MODE RTL"}
    wait_for(lambda: vehicle.mode_commands(), 5, 0.1, "the accepted command at the vehicle")
    vehicle.commands.clear()


# --- a real browser ----------------------------------------------------------------------------
EVIL_PAGE = """<!doctype html><html><body><script>
window.result = {opened: false, replies: [], fetched: null};
const ws = new WebSocket("ws://127.0.0.1:%(port)d/ws?token=%(token)s");
ws.onopen = () => { window.result.opened = true; ws.send(JSON.stringify({op: "mode", mode: "RTL"})); };
ws.onmessage = (ev) => { const m = JSON.parse(ev.data); if (m.type === "reply") window.result.replies.push(m); };
ws.onclose = () => { window.result.closed = true; };
fetch("http://127.0.0.1:%(port)d/state.json").then(
  (r) => r.text().then((t) => { window.result.fetched = t; }),
  (e) => { window.result.fetched = "failed: " + e; });
</script></body></html>"""


@pytest.fixture
def evil_site(view):
    """A page on another port of this machine (another origin) that knows even the token."""
    page = (EVIL_PAGE % {"port": view["port"], "token": _token(view)}).encode()

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *args) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", free_tcp_port()), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.skipif(
    shutil.which("chromium") is None or shutil.which("chromedriver") is None,
    reason="headless Chromium not installed (apt-get install chromium chromium-driver; .ci/run does)",
)
def test_a_page_from_another_origin_in_a_real_browser_can_neither_command_nor_read(view, evil_site, tmp_path):
    from minave.bench_view import headless_chromium

    vehicle = view["vehicle"]
    browser = headless_chromium(800, 600, console_log=True)
    try:
        browser.get(evil_site)
        wait_for(
            lambda: browser.execute_script(
                "const r = window.result; return (r.closed || r.replies.length > 0) && r.fetched !== null"
            ),
            20,
            0.2,
            "the foreign page's socket to close (or answer) and its fetch to end",
        )
        result = browser.execute_script("return window.result")
        assert not result["opened"] and result["replies"] == []
        assert result["fetched"].startswith("failed")
        time.sleep(0.5)
        assert vehicle.mode_commands() == []
        foreign = evil_site.rstrip("/")
        for route in ("/ws", "/state.json"):  # the server refused both, not only the browser's CORS
            assert _logged(view, f"GET {route}: Origin '{foreign}'"), (route, view["log"])
        # the view's own page, from its printed address, in the same browser: its button flies
        browser.get(view["address"])
        wait_for(lambda: browser.execute_script("return window.minave.state() !== null"), 20, 0.2, "a snapshot")
        browser.find_element("id", "mode-RTL").click()
        wait_for(lambda: vehicle.mode_commands(), 10, 0.1, "the page's RTL at the vehicle")
        browser.save_screenshot(str(tmp_path / "own-page.png"))
    finally:
        browser.quit()
        vehicle.commands.clear()


@pytest.mark.skipif(
    shutil.which("chromium") is None or shutil.which("chromedriver") is None,
    reason="headless Chromium not installed (apt-get install chromium chromium-driver; .ci/run does)",
)
def test_a_name_rebound_to_the_view_in_a_real_browser_reads_nothing(view):
    """DNS rebinding: a site's own name resolved to 127.0.0.1 makes the view same-origin with
    it; its Host header still names the site."""
    from minave.bench_view import headless_chromium

    browser = headless_chromium(800, 600, flags=("--host-resolver-rules=MAP evil.example 127.0.0.1",))
    try:
        for path in ("/state.json", f"/?token={_token(view)}"):
            browser.get(f"http://evil.example:{view['port']}{path}")
            text = browser.find_element("tag name", "body").text
            assert f"Host 'evil.example:{view['port']}' is not the view's address" in text
        assert _logged(view, f"GET /state.json: Host 'evil.example:{view['port']}'")
    finally:
        browser.quit()
