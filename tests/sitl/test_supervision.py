"""``minave sitl``'s supervision of the daemon, against a stand-in daemon (a few lines of Python
that print what the daemon prints and exit as told): the ready line is found among the lines
before it, and a daemon that exits mid-flight for any reason is restarted, said and counted."""

from __future__ import annotations

import sys
import time

from autopilot.daemon import RUN_ENDED
from sitl.runners.launch import start_process, stop_process
from sitl.runners.orchestrate import DaemonSupervisor, progress_line
from tests.conftest import wait_for

# each start appends a line to the file named by argv[1]; the first start does what argv[2] says
STAND_IN = """
import os, signal, sys, time
starts = open(sys.argv[1], "a+")
starts.write("start\\n"); starts.flush(); starts.seek(0)
first = len(starts.readlines()) == 1
if not first:
    print("minave: restart state from /run/minave/state.json (0.6 s old): resuming if flying", flush=True)
print("minave: ready (stand-in)", flush=True)
if first and sys.argv[2] == "kill":
    time.sleep(0.3); os.kill(os.getpid(), signal.SIGKILL)
if first and sys.argv[2] == "exit":
    time.sleep(0.3); sys.exit(0)
if first and sys.argv[2] == "end":
    print("minave: " + sys.argv[3], flush=True); sys.exit(0)
time.sleep(60)
"""


def supervised(tmp_path, first: str) -> DaemonSupervisor:
    cmd = [sys.executable, "-c", STAND_IN, str(tmp_path / "starts"), first, RUN_ENDED]
    supervisor = DaemonSupervisor(cmd, {"PYTHONUNBUFFERED": "1"}, tmp_path, echo=False)
    supervisor.start()
    return supervisor


def test_the_ready_line_is_found_after_the_lines_before_it(tmp_path):
    (tmp_path / "starts").write_text("start\n")  # a restart: the restart state line comes first
    cmd = [sys.executable, "-c", STAND_IN, str(tmp_path / "starts"), "stay"]
    started = time.monotonic()
    proc, said = start_process(cmd, env={"PYTHONUNBUFFERED": "1"}, timeout_s=20.0)
    try:
        assert time.monotonic() - started < 10.0 and proc.poll() is None
        assert said.splitlines()[0].startswith("minave: restart state") and "ready" in said.splitlines()[-1]
    finally:
        stop_process(proc)


def test_a_daemon_killed_mid_flight_is_restarted_and_counted(tmp_path, capsys):
    supervisor = supervised(tmp_path, "kill")
    try:
        assert wait_for(lambda: supervisor.restarts == 1 and supervisor.proc.poll() is None, 10.0)
        time.sleep(1.0)
        assert supervisor.restarts == 1 and supervisor.proc.poll() is None
    finally:
        supervisor.stop()
    said = [line for line in capsys.readouterr().err.splitlines() if "restarting" in line]
    assert len(said) == 1 and "-9" in said[0], said


def test_a_daemon_that_exits_cleanly_mid_flight_is_restarted_too(tmp_path, capsys):
    supervisor = supervised(tmp_path, "exit")
    try:
        assert wait_for(lambda: supervisor.restarts == 1 and supervisor.proc.poll() is None, 10.0)
    finally:
        supervisor.stop()
    assert "daemon exited (0) mid-flight" in capsys.readouterr().err


def test_a_daemon_that_ends_with_the_run_is_not_restarted(tmp_path):
    supervisor = supervised(tmp_path, "end")
    try:
        assert wait_for(lambda: supervisor.proc.poll() is not None, 10.0)
        time.sleep(2.0)  # longer than RestartSec
        assert supervisor.restarts == 0 and (tmp_path / "starts").read_text().count("start") == 1
    finally:
        supervisor.stop()


def test_the_progress_line_shows_the_daemon_restarting_and_the_bus_lost_then_both_back(tmp_path):
    supervisor = supervised(tmp_path, "kill")
    seen = set()
    try:
        assert supervisor.state == "up"
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (seen >= {"restarting", "up (restarted 1x)"}):
            seen.add(supervisor.state)
            time.sleep(0.02)
    finally:
        supervisor.stop()
    assert {"restarting", "up (restarted 1x)"} <= seen, seen
    assert supervisor.state == "stopped"
    flying = {"t": 12.0, "alt": 99.5, "v": 17.0, "xtrack": 0.4}
    lost = progress_line(flying | {"bus": "lost"}, "AUTO", "restarting")
    assert "daemon=restarting" in lost and "bus=lost" in lost and "mode=AUTO" in lost
    assert "bus=-" in progress_line(flying, "AUTO", "up")  # emulated devices: no bus to report
