"""A lockstep SITL flight's DataFlash log, read by pymavlink's DFReader and mavlogdump.py."""

import subprocess
import sys
from collections import Counter
from pathlib import Path

from pymavlink import DFReader

from autopilot.logger import dataflash as df
from sitl.runners.orchestrate import run_sitl
from sitl.runners.report import newest_log


def test_a_lockstep_flights_log_reads_back_whole_and_makes_the_report(tmp_path):
    m = run_sitl("quick_line", lockstep=True, out=tmp_path, gcs=None, progress=False)
    assert m["completed"]
    log = newest_log(tmp_path / "logs")
    assert log is not None and log.name == "00000001.BIN"
    reader = DFReader.DFReader_binary(str(log), zero_time_base=True)
    counts: Counter = Counter()
    cycles = 0
    texts = []
    while (msg := reader.recv_msg()) is not None:
        counts[msg.get_type()] += 1
        cycles += msg.NLoop if msg.get_type() == "PM" else 0
        if msg.get_type() == "MSG":
            texts.append(msg.Message)
    # every record type a flight writes without a mission, fence, rally, receiver, failsafe or camera
    absent = {"CMD", "FNCE", "RALY", "RCIN", "ERR", "EV", "CAM"}
    assert {f.name for f in df.FORMATS} - absent <= set(counts)
    assert counts["BAD_DATA"] == 0 and reader.flightmode == "AUTO"
    assert texts[0].startswith("ArduPlane") and not [t for t in texts if t.startswith("Fault")]
    # the fast attitude in every loop cycle (PM counts them), the 10 Hz group for the whole flight
    assert cycles <= counts["ATT"] <= cycles + 100
    assert counts["CTUN"] >= 10 * m["sim_time_s"] - 20
    out = subprocess.run(
        [sys.executable, str(Path(sys.executable).parent / "mavlogdump.py"), "--types", "LYAP", str(log)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    assert out.count("LYAP {") == counts["LYAP"]
    assert (tmp_path / "report" / "fig10_errors.png").exists()  # drawn from the .bin's LYAP
