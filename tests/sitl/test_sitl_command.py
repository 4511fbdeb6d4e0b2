"""``minave sitl`` as a user runs it: every ground station it is given gets the stream, the live
view on a port of its own beside them; a folder used again holds only the new flight's files;
``--no-report`` names no report; a mission file is written as any file the user makes."""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import time
import urllib.request

import pytest

from minave.cli import main, sitl_command
from sitl.runners.launch import stop_process
from sitl.runners.orchestrate import free_tcp_port, free_udp_port, run_sitl_command
from tests.conftest import wait_for


def _listener() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as QGroundControl, MAVProxy and pymavlink bind
    s.bind(("127.0.0.1", free_udp_port()))
    s.setblocking(False)
    return s


def _received(s: socket.socket) -> int:
    n = 0
    while True:
        try:
            s.recv(65536)
        except BlockingIOError:
            return n
        n += 1


def _view_link_ok(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/state.json", timeout=2) as r:
            return json.loads(r.read())["link_ok"]
    except OSError:
        return False


@pytest.mark.realtime  # a real-time flight and a view process
def test_two_ground_stations_and_the_view_each_get_the_stream(tmp_path):
    qgc, mavproxy = _listener(), _listener()
    web = free_tcp_port()
    counts = {"qgc": 0, "mavproxy": 0}
    flight = subprocess.Popen(
        sitl_command("--scenario", "quick_line", "--speedup", "1", "--duration", "60", "--no-report")
        + ["--out", str(tmp_path / "flight"), "--view", "--view-port", str(web)]
        + [
            "--gcs",
            f"udpout:127.0.0.1:{qgc.getsockname()[1]}",
            "--gcs",
            f"udpout:127.0.0.1:{mavproxy.getsockname()[1]}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:

        def all_hear() -> bool:
            counts["qgc"] += _received(qgc)
            counts["mavproxy"] += _received(mavproxy)
            return counts["qgc"] > 0 and counts["mavproxy"] > 0 and _view_link_ok(web)

        wait_for(all_hear, 60, 0.2, f"both ground stations and the view to hear the daemon ({counts})")
        time.sleep(2.0)  # and they go on hearing it: no listener took another's stream
        before = dict(counts)
        wait_for(all_hear, 1, 0.2, "the streams")
        assert counts["qgc"] > before["qgc"] and counts["mavproxy"] > before["mavproxy"] and _view_link_ok(web)
    finally:
        stop_process(flight, timeout_s=15)
        qgc.close()
        mavproxy.close()
    out = flight.stdout.read()
    assert f"live view: http://127.0.0.1:{web}/?token=" in out


def test_a_reused_folder_keeps_only_the_new_flights_files_and_no_report_names_none(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "report").mkdir(parents=True)
    (out / "report" / "fig07_path.png").write_bytes(b"the last flight's figure")
    (out / "metrics.json").write_text('{"completed": true, "stale": true}')
    status = run_sitl_command("quick_line", out, report=False, lockstep=True, gcs=None, duration_s=4.0)
    printed = capsys.readouterr().out
    assert status in (0, 1)  # 4 s is no complete flight; the folder is what is checked
    assert not (out / "report" / "fig07_path.png").exists()
    assert "stale" not in json.loads((out / "metrics.json").read_text())
    assert "flight finished" in printed and "report" not in printed


def test_mission_convert_writes_a_file_as_the_umask_says(tmp_path):
    src, dst = tmp_path / "in.waypoints", tmp_path / "out.waypoints"
    src.write_text(
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t52.0\t4.0\t10\t1\n1\t0\t3\t16\t0\t0\t0\t0\t52.001\t4.0\t100\t1\n"
    )
    mask = os.umask(0o022)
    os.umask(mask)
    assert main(["mission", "convert", str(src), "--out", str(dst)]) == 0
    assert stat.S_IMODE(dst.stat().st_mode) == 0o666 & ~mask  # 0644 under the usual umask 022, not 0600
    dst.chmod(0o640)  # a file the user restricted keeps its mode when written again
    assert main(["mission", "convert", str(src), "--out", str(dst)]) == 0
    assert stat.S_IMODE(dst.stat().st_mode) == 0o640
