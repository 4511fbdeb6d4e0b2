"""The tlog stamps each packet with the board clock: a flight flown faster than real time (the
manual clock here, the simulator's in lockstep) reads as its own duration in the tools."""

import re
import struct
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

from tests.fakes import Harness

MAVFLIGHTTIME = Path(sys.executable).parent / "mavflighttime.py"


def _fly(tmp_path, seconds: float) -> tuple[Path, float]:
    tlog = tmp_path / "flight.tlog"
    h = Harness({"link": {"urls": [], "tlog": str(tlog)}})
    start = time.monotonic()
    h.run(seconds)
    wall_s = time.monotonic() - start
    h.close()
    return tlog, wall_s


def test_the_tlog_time_field_spans_the_flights_board_clock_not_the_wall_clock(tmp_path):
    tlog, wall_s = _fly(tmp_path, 20.0)
    data = tlog.read_bytes()
    log = mavutil.mavlink_connection(str(tlog))
    stamps = []
    while (m := log.recv_match()) is not None:
        stamps.append(m._timestamp)
    assert len(stamps) > 100 and wall_s < 15.0
    assert abs((stamps[-1] - stamps[0]) - 20.0) < 0.1
    first_us = struct.unpack(">Q", data[:8])[0]
    assert abs(first_us / 1e6 - time.time()) < 60.0  # anchored to the wall time of the flight


def test_mavflighttime_reads_the_flights_simulated_duration_within_one_second(tmp_path):
    tlog, _ = _fly(tmp_path, 30.0)
    out = subprocess.run([sys.executable, str(MAVFLIGHTTIME), str(tlog)], capture_output=True, text=True, timeout=60)
    minutes, seconds = re.search(r"Total time in air: (\d+):(\d+)", out.stdout).groups()
    assert abs(int(minutes) * 60 + int(seconds) - 30) <= 1, out.stdout
