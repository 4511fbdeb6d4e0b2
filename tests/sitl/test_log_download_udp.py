"""MAVLink log download against the daemon flying SITL, over UDP, with the ground stations'
own clients: MAVProxy's ``log list`` / ``log download`` and ``minave log download`` fetch the
log byte for byte, and the loop keeps its period while they do."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from autopilot.daemon import BIN_LOG_FOLDER
from sitl.runners.launch import stop_process
from tests.conftest import ROOT, start_session, stop_session
from tests.sitl.test_gcs_clients import Console

pytestmark = [pytest.mark.realtime, pytest.mark.xdist_group("cpu")]  # the loop-rate deadline (minave check)

LOG_BYTES = 1_500_017  # not a whole number of LOG_DATA packets


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    folder = run / BIN_LOG_FOLDER  # the run folder is [log] dir: its DataFlash logs are here
    folder.mkdir()
    (folder / "00000001.BIN").write_bytes(b"an older log")
    (folder / "00000002.BIN").write_bytes(os.urandom(LOG_BYTES))
    (folder / "LASTLOG.TXT").write_text("2\r\n")  # the daemon's own log, at its arming, is 00000003.BIN
    s = start_session(run)
    yield s
    stop_session(s)


def _minave(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "minave.cli", "log", *args], capture_output=True, text=True, env=env, timeout=120
    )


def test_mavproxy_log_list_and_log_download_fetch_the_log_byte_identical(session, tmp_path):
    out = tmp_path / "mavproxy.bin"
    console = Console(session.gcs_port, tmp_path, modules="log")
    try:
        console.expect("online system", 30)
        console.send("log list")
        assert "numLogs" in console.expect("Log 2", 30)  # 2 or 3: the daemon's own once it has armed
        console.send(f"log download 2 {out}")
        console.expect("Finished downloading", 60)
    finally:
        console.close()
    assert out.read_bytes() == (session.folder / BIN_LOG_FOLDER / "00000002.BIN").read_bytes()


def test_minave_log_list_and_download_fetch_a_log_byte_identical(session, tmp_path):
    link = f"udpin:127.0.0.1:{session.gcs_port}"
    listing = _minave("list", "--link", link)
    assert listing.returncode == 0, listing.stderr
    assert any(f"{LOG_BYTES} bytes" in line for line in listing.stdout.splitlines()), listing.stdout
    out = tmp_path / "minave.bin"
    got = _minave("download", "2", "--out", str(out), "--link", link)
    assert got.returncode == 0, got.stderr
    assert out.read_bytes() == (session.folder / BIN_LOG_FOLDER / "00000002.BIN").read_bytes()
    missing = _minave("download", "99", "--link", link)
    assert missing.returncode == 2
    said = missing.stderr.strip().splitlines()[-1]
    assert said.startswith("minave log download: error: no log 99: the vehicle has logs 1 to "), said


def test_the_loop_kept_its_rate_while_the_logs_downloaded(session):
    """The rate, not the period's jitter: that is a figure of the machine (``minave bench
    logdownload`` measures it beside the same session without a download)."""
    stop_process(session.daemon, timeout_s=20)  # the last test of the module: the report is written at exit
    report = json.loads((session.folder / "daemon.json").read_text())
    assert report["loop_rate_hz"] == pytest.approx(100.0, rel=0.02), report
