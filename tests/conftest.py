"""Shared fixtures: a live SITL session (simulator + real daemon processes) for client tests."""

from __future__ import annotations

import os

# pymavlink's mavutil starts on MAVLink 1 and swaps its codec when it first sees a v2 frame,
# which drops a signing setup; our clients speak MAVLink 2 from the start, like MAVProxy does.
os.environ.setdefault("MAVLINK20", "1")
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Cmd, Frame, MissionItem
from sitl.runners.launch import daemon_command, daemon_env, simulator_command, start_process, stop_process
from sitl.runners.orchestrate import daemon_config, free_udp_port, state_file_for
from sitl.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="also run the full-length flights marked slow")


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.skip(reason="a full-length flight: run with --runslow (its short version runs by default)")
    hardware = pytest.mark.skip(reason="needs the MINAVE I hardware (set MINAVE_HARDWARE=1)")
    for item in items:
        if "slow" in item.keywords and not config.getoption("--runslow"):
            item.add_marker(slow)
        if "hardware" in item.keywords and os.environ.get("MINAVE_HARDWARE") != "1":
            item.add_marker(hardware)


@dataclass
class SitlSession:
    gcs_port: int
    folder: Path
    daemon: subprocess.Popen
    sim: subprocess.Popen
    state_file: Path


def start_session(
    tmp: Path,
    scenario: str = "quick_line",
    duration_s: float = 600.0,
    speedup: float = 1.0,
    gcs_url: str | None = None,
) -> SitlSession:
    sc = load_scenario(scenario)
    tmp.mkdir(parents=True, exist_ok=True)
    gcs_port = free_udp_port()
    bus_port = free_udp_port()
    config = daemon_config(sc, sc.law, tmp, bus_port, gcs_url or f"udpout:127.0.0.1:{gcs_port}", False, False)
    (tmp / "daemon.toml").write_text(config.to_toml())
    env = daemon_env()
    daemon, _ = start_process(daemon_command(tmp / "daemon.toml"), env=env)
    sim = subprocess.Popen(
        simulator_command(sc.source, bus_port, tmp, duration_s, speedup=speedup),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    return SitlSession(gcs_port, tmp, daemon, sim, state_file_for(tmp, bus_port))


def stop_session(s: SitlSession) -> None:
    stop_process(s.sim)
    stop_process(s.daemon)
    s.state_file.unlink(missing_ok=True)


@pytest.fixture(scope="module")
def sitl_session(tmp_path_factory):
    session = start_session(tmp_path_factory.mktemp("sitl"))
    time.sleep(0.5)
    yield session
    stop_session(session)


def waypoint_from(home: LocalFrame, seq: int, north_m: float, east_m: float, alt_m: float = 100.0) -> MissionItem:
    """A NAV_WAYPOINT ``north_m``, ``east_m`` from ``home``, ``alt_m`` above it."""
    lat, lon, _ = home.to_lla(north_m, east_m, 0.0)
    return MissionItem(
        seq, Cmd.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7), alt_m=alt_m
    )


def wait_for(predicate, timeout_s: float = 10.0, interval_s: float = 0.05, what: str | None = None):
    """The predicate's first truthy value within ``timeout_s``; None after it, or with ``what``
    an AssertionError naming what was awaited."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    if what is not None:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
    return None


def recv(conn, kind, timeout=5.0, condition=lambda m: True):
    """The next message of ``kind`` (a name or a list) that meets ``condition``, or None."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None and condition(msg):
            return msg
    return None


def upload(conn, items, mission_type=0):
    """A MISSION_INT upload of (frame, command, p1, p2, p3, p4, lat_e7, lon_e7, alt) items, as
    a ground station makes it; returns the MISSION_ACK (early when the daemon refuses an item)."""
    conn.mav.mission_count_send(1, 1, len(items), mission_type)
    for _ in range(len(items)):
        req = recv(conn, ["MISSION_REQUEST_INT", "MISSION_ACK"])
        if req is None or req.get_type() == "MISSION_ACK":
            return req
        it = items[req.seq]
        conn.mav.mission_item_int_send(1, 1, req.seq, it[0], it[1], 0, 1, *it[2:], mission_type)
    return recv(conn, "MISSION_ACK")
