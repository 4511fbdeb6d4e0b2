"""The tlog of a lockstep flight (faster than real time) carries the simulated time: the tools
that read tlogs see the flight's own duration."""

import re
import subprocess
import sys
from pathlib import Path

from sitl.runners.orchestrate import run_sitl

MAVFLIGHTTIME = Path(sys.executable).parent / "mavflighttime.py"


def test_mavflighttime_reads_a_lockstep_flights_tlog_as_its_simulated_duration(tmp_path):
    m = run_sitl("quick_line", lockstep=True, out=tmp_path, gcs=None, progress=False, report=False, duration_s=40.0)
    out = subprocess.run(
        [sys.executable, str(MAVFLIGHTTIME), str(tmp_path / "flight.tlog")], capture_output=True, text=True, timeout=120
    )
    minutes, seconds = re.search(r"Total time in air: (\d+):(\d+)", out.stdout).groups()
    assert abs(int(minutes) * 60 + int(seconds) - m["sim_time_s"]) <= 1.0, (out.stdout, m["sim_time_s"])
    assert m["wall_time_s"] < m["sim_time_s"] / 2  # it flew faster than real time
