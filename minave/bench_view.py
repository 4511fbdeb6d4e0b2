"""``minave bench view``: the live view's latency, CPU and page weight, and the daemon's loop
with and without a view attached.

* latency: a MAVLink sender in this process plays a vehicle (HEARTBEAT, ATTITUDE at 20 Hz
  whose time_boot_ms counts the messages) to a real ``minave view`` process; one headless
  Chromium tab logs the wall time each snapshot arrives (``window.minave.received``). The
  latency of message k is the first arrival of a snapshot carrying k or a later one, minus
  the time k was sent (one clock: the machine's).
* server CPU: the view process's user + system time over the measured window, per wall
  second, in % of one core, at the view's 10 Hz with that one tab.
* page weight: the bytes of the HTML, JS and CSS the page loads.
* loop: the same real-time SITL flight twice, without and with a view and a tab attached;
  the daemon's scheduler period p99 and load from its ``daemon.json``. On the aircraft the
  view runs on the ground-station computer; here it shares this machine's cores with the
  simulator and the daemon, so the view and its browser run at nice 19 (as ``bench link``'s
  ground station does), standing for that other computer.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from minave.cli import sitl_command, view_address, view_command, view_ready
from sitl.runners.launch import start_process, stop_process

__all__ = ["bench_view", "headless_chromium"]

ATTITUDE_HZ = 20.0
GCS_NICENESS = 19  # the view and its tab stand for a ground station on another computer
PAGE_FILES_RE = re.compile(r'(?:src|href)="(/static/[^"]+)"')


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",  # software WebGL for the 3-D view
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",  # this machine's closed network refuses them
    "--disable-component-update",
    "--disable-sync",
)


def headless_chromium(width: int = 1400, height: int = 1000, console_log: bool = False, flags: tuple[str, ...] = ()):
    """Debian's chromium under its chromedriver (Selenium), headless, for the view's bench and
    tests (``flags`` added to CHROMIUM_FLAGS); RuntimeError naming the packages when they are
    not installed."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        raise RuntimeError("the live view's browser checks need Debian's chromium and chromium-driver")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (*CHROMIUM_FLAGS, *flags, f"--window-size={width},{height}"):
        options.add_argument(flag)
    if console_log:
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=options)


def _view(gcs_url: str, port: int) -> tuple[subprocess.Popen, str]:
    """The view's process and the address it printed (with the run's token)."""
    proc, line = start_process(view_command(gcs_url, port), view_ready(port))
    return proc, view_address(line)


def _page_bytes(port: int) -> int:
    base = f"http://127.0.0.1:{port}"
    html = urllib.request.urlopen(base + "/", timeout=5).read()
    total = len(html)
    for path in PAGE_FILES_RE.findall(html.decode()):
        total += len(urllib.request.urlopen(base + path, timeout=5).read())
    return total


def _latency_and_cpu(seconds: float) -> dict:
    from pymavlink import mavutil

    from sitl.runners.orchestrate import free_tcp_port, free_udp_port

    udp, web = free_udp_port(), free_tcp_port()
    view, address = _view(f"udpin:127.0.0.1:{udp}", web)
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{udp}", source_system=1, source_component=1)
    browser = headless_chromium(1280, 900)
    sent: dict[int, float] = {}
    try:
        browser.get(address)
        k, next_beat = 0, 0.0
        period = 1.0 / ATTITUDE_HZ
        start = time.time()
        cpu0, wall0 = None, 0.0
        while time.time() - start < seconds + 3.0:
            now = time.time()
            if now >= next_beat:
                vehicle.mav.heartbeat_send(1, 3, 128 | 1, 10, 4)  # fixed wing, ArduPilot, armed, AUTO, ACTIVE
                next_beat = now + 1.0
            k += 1
            sent[k] = time.time()
            vehicle.mav.attitude_send(k, 0.001 * (k % 500), 0.0, 0.0, 0.0, 0.0, 0.0)
            if cpu0 is None and now - start >= 3.0:  # after the page has loaded and settled
                cpu0, wall0 = _cpu_s(view.pid), time.monotonic()
            time.sleep(max(0.0, period - (time.time() - now)))
        cpu = (_cpu_s(view.pid) - (cpu0 or 0.0)) / max(time.monotonic() - wall0, 1e-9)
        received = browser.execute_script("return window.minave.received")
        page_bytes = _page_bytes(web)
    finally:
        browser.quit()
        vehicle.close()
        stop_process(view)
    arrivals = sorted((tbm, t_ms / 1000.0) for t_ms, tbm, _roll in received)
    latencies, j = [], 0
    first_measured = min(sent) + int(3.0 * ATTITUDE_HZ)
    for msg_k in sorted(sent):
        while j < len(arrivals) and arrivals[j][0] < msg_k:
            j += 1
        if j == len(arrivals):
            break
        if msg_k >= first_measured:
            latencies.append((arrivals[j][1] - sent[msg_k]) * 1e3)
    latencies.sort()
    return {
        "messages_sent": len(sent),
        "messages_measured": len(latencies),
        "snapshots_received": len(received),
        "latency_p50_ms": round(latencies[len(latencies) // 2], 1),
        "latency_p95_ms": round(latencies[int(0.95 * len(latencies))], 1),
        "latency_max_ms": round(latencies[-1], 1),
        "server_cpu_pct": round(100.0 * cpu, 2),
        "page_bytes": page_bytes,
    }


def _descendants(pid: int) -> list[int]:
    parents: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(parents.get(p, []))
    return out


def _renice(pids: list[int]) -> None:
    for pid in pids:
        try:
            os.setpriority(os.PRIO_PROCESS, pid, GCS_NICENESS)
        except OSError:
            pass  # gone already


def _flight_loop(with_view: bool, seconds: float) -> dict:
    from sitl.runners.orchestrate import free_tcp_port, free_udp_port

    folder = Path(tempfile.mkdtemp(prefix="minave-bench-view-"))
    udp = free_udp_port()
    flight = subprocess.Popen(
        sitl_command("--scenario", "quick_line", "--speedup", "1", "--no-report", "--duration", str(seconds))
        + ["--gcs", f"udpout:127.0.0.1:{udp}", "--out", str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    view = browser = None
    try:
        if with_view:
            web = free_tcp_port()
            view, address = _view(f"udpin:127.0.0.1:{udp}", web)
            browser = headless_chromium(1280, 900)
            browser.get(address)
            _renice(_descendants(view.pid) + _descendants(browser.service.process.pid))
        flight.wait(timeout=seconds + 120)
    finally:
        if browser is not None:
            browser.quit()
        stop_process(view)
        stop_process(flight)
    report = json.loads((folder / "daemon.json").read_text())
    shutil.rmtree(folder, ignore_errors=True)
    return {key: report[key] for key in ("loop_rate_hz", "period_dev_ms_p99", "cycle_us_median", "load", "overruns")}


def bench_view(seconds: float = 20.0, flight_seconds: float = 40.0) -> dict:
    result = _latency_and_cpu(seconds)
    quiet, watched = _flight_loop(False, flight_seconds), _flight_loop(True, flight_seconds)
    result.update({f"loop_without_view_{k}": v for k, v in quiet.items()})
    result.update({f"loop_with_view_{k}": v for k, v in watched.items()})
    return result
