"""The DataFlash .bin log, read back by pymavlink's DFReader and its tools."""

from __future__ import annotations

import errno
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import DFReader

from autopilot.io_worker import Appender
from autopilot.logger import binlog
from autopilot.logger import dataflash as df
from tests.fakes import Harness

BIN_DIR = Path(sys.executable).parent


def _read(path: Path) -> list:
    reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    out = []
    while (m := reader.recv_msg()) is not None:
        out.append(m)
    return out


def _known_values(fmt: df.Format, time_us: int) -> tuple:
    """One value per column that its format character stores exactly."""
    values: list = []
    for i, char in enumerate(fmt.fmt):
        if i == 0:
            values.append(time_us)
        elif char in "nNZ":
            values.append(f"v{i}".encode())
        elif char in "fd":
            values.append(0.5 + i)
        elif char == "a":
            values.append(tuple(range(32)))
        else:
            values.append(i + 1)
    return tuple(values)


def _expected(char: str, value):
    if char in "nNZ":
        return value.decode()
    if char in "cCeE":
        return value * 0.01
    if char == "L":
        return value * 1e-7
    return value


def test_every_record_type_round_trips_through_dfreader(tmp_path):
    data = df.preamble(0)
    kinds = [f for f in df.FORMATS if f.name not in ("FMT", "FMTU", "UNIT", "MULT") and "a" not in f.fmt]
    for n, fmt in enumerate(kinds):
        data += fmt.pack(*_known_values(fmt, 1000 + n))
    path = tmp_path / "known.bin"
    path.write_bytes(data)
    seen = {m.get_type(): m for m in _read(path)}
    for n, fmt in enumerate(kinds):
        m = seen[fmt.name]
        for char, column, value in zip(fmt.fmt, fmt.columns.split(","), _known_values(fmt, 1000 + n), strict=True):
            assert getattr(m, column) == pytest.approx(_expected(char, value)), (fmt.name, column)
    assert "LYAP" in seen and seen["LYAP"].Es == pytest.approx(1.5)


def test_fmt_lengths_match_the_packed_records():
    for fmt in df.FORMATS:
        assert len(fmt.pack(*_known_values(fmt, 0))) == fmt.length


def _flight(tmp_path: Path, seconds: float = 12.0, cfg: dict | None = None) -> Harness:
    h = Harness({"log": {"dir": str(tmp_path)}} | (cfg or {}))
    h.run(seconds)
    return h


def _finish(h: Harness) -> None:
    assert h.daemon.binlog is not None
    h.daemon.binlog.close()
    assert h.daemon.io.drain(5.0)


def test_a_flight_log_reads_back_with_the_values_it_logged(tmp_path):
    h = Harness({"log": {"dir": str(tmp_path)}})
    v = h.vehicle
    state = {}  # board time -> (e_s, roll) as the vehicle had them in that cycle
    for _ in range(1200):
        h.run(0.01)
        g = v.telemetry.guidance
        state[h.now_us] = (g.along_error_m if g else None, round(math.degrees(v.nav.roll_rad) * 100))
    _finish(h)
    logs = tmp_path / "logs"
    assert (logs / "LASTLOG.TXT").read_text().strip() == "1"
    messages = _read(logs / "00000001.BIN")
    types = Counter(m.get_type() for m in messages)
    for name in ("ATT", "IMU", "GPS", "BARO", "ARSP", "CTUN", "NTUN", "TECS", "RCOU", "BAT", "POS", "ORGN"):
        assert types[name] > 0, name
    for name in ("MODE", "MSG", "PARM", "PM", "LYAP"):
        assert types[name] > 0, name
    assert types["ATT"] >= 10 * types["CTUN"] - 20  # the fast attitude at the loop's rate, CTUN at 10 Hz
    last = {m.get_type(): m for m in messages}
    assert last["LYAP"].Es == pytest.approx(state[last["LYAP"].TimeUS][0], rel=1e-5)
    assert last["ATT"].Roll == pytest.approx(state[last["ATT"].TimeUS][1] * 0.01)
    assert last["PM"].LogDrop == 0
    assert last["GPS"].GWk > 2000  # readers derive wall time from week and ms
    texts = [m.Message for m in messages if m.get_type() == "MSG"]
    assert texts[0].startswith("ArduPlane") and "Throttle armed" in texts
    params = {m.Name: m.Value for m in messages if m.get_type() == "PARM"}
    assert params["LYA_K_S"] == pytest.approx(v.params["LYA_K_S"]) and "LOG_MAX_FILES" in params
    assert not any(e.startswith("Fault") for e in h.events)


def test_dfreader_names_the_plane_modes_from_the_firmware_line(tmp_path):
    h = _flight(tmp_path, 3.0)
    _finish(h)
    reader = DFReader.DFReader_binary(str(tmp_path / "logs" / "00000001.BIN"))
    while reader.recv_match(type="MODE") is not None:
        pass
    assert reader.flightmode == "AUTO"


def test_a_parameter_change_is_logged(tmp_path):
    h = _flight(tmp_path, 2.0)
    h.vehicle.params.set("LYA_K_S", 2.5)
    h.run(0.1)
    _finish(h)
    changes = [m for m in _read(tmp_path / "logs" / "00000001.BIN") if m.get_type() == "PARM" and m.Name == "LYA_K_S"]
    assert [c.Value for c in changes] == [pytest.approx(1.5), pytest.approx(2.5)]


def test_mavlogdump_prints_the_records(tmp_path):
    h = _flight(tmp_path, 3.0)
    _finish(h)
    out = subprocess.run(
        [
            sys.executable,
            str(BIN_DIR / "mavlogdump.py"),
            "--types",
            "LYAP,ATT",
            str(tmp_path / "logs" / "00000001.BIN"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert "LYAP {" in out and "ATT {" in out


def test_a_log_cut_at_any_byte_reads_up_to_the_cut(tmp_path):
    h = _flight(tmp_path, 3.0)
    _finish(h)
    whole = (tmp_path / "logs" / "00000001.BIN").read_bytes()
    total = len(_read(tmp_path / "logs" / "00000001.BIN"))
    cut_path = tmp_path / "cut.bin"
    counts = []
    for cut in (len(whole) // 3 + 7, len(whole) // 2 + 1, len(whole) - 5):
        cut_path.write_bytes(whole[:cut])
        counts.append(len(_read(cut_path)))
    assert counts == sorted(counts) and 0 < counts[0] and counts[-1] >= total - 1


def test_a_new_log_at_each_arming_after_a_disarm_with_rotation(tmp_path):
    h = Harness({"log": {"dir": str(tmp_path)}, "vehicle": {"auto_arm": False}})
    h.vehicle.params.set("LOG_FILE_DSRMROT", 1)
    h.run(1.0)
    assert not (tmp_path / "logs" / "LASTLOG.TXT").exists()  # LOG_DISARMED 0: nothing while disarmed
    for _ in range(3):
        assert h.vehicle.arm(force=True)[0]
        h.run(0.5)
        assert h.vehicle.disarm(force=True)[0]
        h.run(0.1)
    _finish(h)
    logs = tmp_path / "logs"
    assert sorted(p.name for p in logs.glob("*.BIN")) == ["00000001.BIN", "00000002.BIN", "00000003.BIN"]
    assert (logs / "LASTLOG.TXT").read_text().strip() == "3"
    events = [m.Id for m in _read(logs / "00000002.BIN") if m.get_type() == "EV"]
    assert events == [binlog.EV_DISARMED]


def test_the_oldest_logs_are_removed_beyond_log_max_files(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for n in range(1, 6):
        (logs / binlog.log_name(n)).write_bytes(b"x")
    (logs / "LASTLOG.TXT").write_text("5\r\n")
    h = Harness({"log": {"dir": str(tmp_path)}, "params": {"set": {"LOG_MAX_FILES": 3}}})
    h.run(1.0)
    _finish(h)
    assert sorted(p.name for p in logs.glob("*.BIN")) == ["00000004.BIN", "00000005.BIN", "00000006.BIN"]


def test_a_full_disk_stops_logging_with_a_message_and_the_loop_goes_on(tmp_path, monkeypatch):
    h = _flight(tmp_path, 2.0)
    real_append = Appender._append

    def disk_full(self, data, close):
        if self.path.suffix == ".BIN":
            self.error = OSError(errno.ENOSPC, "No space left on device")
            return
        real_append(self, data, close)

    monkeypatch.setattr(Appender, "_append", disk_full)
    runs_before = h.daemon.scheduler.tasks[0].runs
    h.run(3.0)
    assert any(e.startswith("Logging stopped: No space left") for e in h.events)
    assert h.daemon.binlog.stopped and not h.daemon.binlog.logging
    assert h.daemon.scheduler.tasks[0].runs - runs_before == 300  # the loop kept its 100 Hz
    assert not any(e.startswith("Fault") for e in h.events)


def test_a_full_buffer_drops_records_and_counts_them(tmp_path, monkeypatch):
    h = _flight(tmp_path, 1.0)
    monkeypatch.setattr(binlog, "BUFFER_BYTES", 200)
    monkeypatch.setattr(Appender, "flush", lambda self: None)  # a disk that does not keep up
    h.run(1.0)
    dropped = h.daemon.binlog.records_dropped
    assert dropped > 100
    from autopilot.link.streams import sys_status

    status = sys_status(h.daemon.adapter.core, h.now_us)
    assert status.errors_comm == min(dropped, 0xFFFF)


def test_log_dump_filters_types_and_writes_csv(tmp_path, capsys):
    from minave.cli import main

    h = _flight(tmp_path, 3.0)
    _finish(h)
    log = str(tmp_path / "logs" / "00000001.BIN")
    assert main(["log", "dump", log, "--type", "MODE", "--type", "MSG"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines and all(line.startswith(("MODE {", "MSG {")) for line in lines)
    assert main(["log", "dump", log, "--type", "LYAP", "--csv"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "TimeUS,Es,Ed,PsiE,S,SDot,PN,PE,VN,VE,Wd,Kap,U,Kw,Ks,Kd" and len(rows) > 20
    assert main(["log", "dump", log, "--csv"]) == 2


def test_the_bin_log_carries_the_reports_series_as_the_csv_does(tmp_path):
    import csv

    from sitl.runners.report import series_from_bin

    h = _flight(tmp_path, 6.0)
    h.daemon.finish()
    _, onboard = series_from_bin(tmp_path / "logs" / "00000001.BIN")
    with open(tmp_path / "onboard.csv") as f:
        rows = {round(float(r["t_s"]), 3): r for r in csv.DictReader(f)}
    common = [i for i, t in enumerate(onboard["t_s"]) if round(t, 3) in rows and math.isfinite(onboard["es_m"][i])]
    assert len(common) > 30
    for key in ("es_m", "ed_m", "course_err_rad", "particle_rate_mps", "course_rate_cmd_rps", "curvature_1pm"):
        for i in common:
            assert onboard[key][i] == pytest.approx(float(rows[round(onboard["t_s"][i], 3)][key]), rel=1e-4, abs=1e-6)


def test_minave_report_draws_the_papers_figures_from_a_bin(tmp_path):
    from minave.cli import main

    h = _flight(tmp_path, 12.0)
    _finish(h)
    out = tmp_path / "figures"
    assert main(["report", str(tmp_path / "logs" / "00000001.BIN"), "--out", str(out)]) == 0
    names = {p.name for p in out.glob("*.png")}
    assert {"fig07_path.png", "fig10_errors.png", "fig13_curvature.png", "xtrack_after_join.png"} <= names


def test_the_file_on_disk_lags_the_flight_by_at_most_a_second(tmp_path):
    h = _flight(tmp_path, 5.55)  # no close: what a kill -9 leaves
    on_disk = _read(tmp_path / "logs" / "00000001.BIN")
    newest_us = max(getattr(m, "TimeUS", 0) for m in on_disk)
    assert h.now_us - newest_us <= binlog.FLUSH_US + 10_000


def test_a_mission_accepted_in_flight_is_logged_as_cmd(tmp_path):
    from autopilot.mission import Cmd, Frame, Mission, MissionItem

    h = _flight(tmp_path, 2.0)
    items = []
    for seq in range(3):
        lat, lon = h.latlon(400.0 * seq, 0.0)
        frame = Frame.GLOBAL_INT if seq == 0 else Frame.GLOBAL_RELATIVE_ALT_INT
        items.append(MissionItem(seq, Cmd.NAV_WAYPOINT, frame, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7)))
    h.vehicle.load_mission(Mission.from_items(items))
    h.run(0.5)
    _finish(h)
    cmds = [m for m in _read(tmp_path / "logs" / "00000001.BIN") if m.get_type() == "CMD"]
    assert [(c.CTot, c.CNum, c.CId) for c in cmds] == [(3, n, Cmd.NAV_WAYPOINT) for n in range(3)]
    assert cmds[2].Lat == pytest.approx(items[2].lat_e7 * 1e-7)
    assert not any(e.startswith("Fault") for e in h.events)  # every record packs on the new legs


QUOTA_FLIGHT = """
import resource, signal, sys
from pathlib import Path
from tests.fakes import Harness
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the quota fails with EFBIG
h = Harness({"log": {"dir": sys.argv[1]}})
resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))
h.run(20.0)
control = next(t for t in h.daemon.scheduler.tasks if t.name == "control")
print("runs", control.runs)
print("stopped", h.daemon.binlog.stopped)
print("said", [e for e in h.events if e.startswith("Logging")])
"""


def test_a_file_size_quota_stops_logging_with_a_message_and_the_loop_keeps_its_rate(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", QUOTA_FLIGHT, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
        cwd=Path(__file__).resolve().parents[2],
    ).stdout
    lines = dict(line.split(" ", 1) for line in out.splitlines() if " " in line)
    assert int(lines["runs"]) == 2000  # 20 s at 100 Hz, every cycle run
    assert lines["stopped"].startswith("Logging stopped: File too large")
    assert "Logging stopped: File too large" in lines["said"]
    log = tmp_path / "logs" / "00000001.BIN"
    assert 0 < log.stat().st_size <= 150_000 and len(_read(log)) > 1000  # what was written still reads


def test_each_photo_is_a_cam_record_with_where_the_camera_was(tmp_path):
    h = _flight(tmp_path, seconds=3.0)
    v = h.vehicle
    for _ in range(3):
        assert v.camera.shoot(v.nav, h.now_us)  # DIGICAM_CONTROL's shoot, as a mission item or command does
        h.run(1.5)  # longer than CAM_MIN_INTERVAL and the shutter's time
    photos = list(v.camera.events)
    _finish(h)
    cams = [m for m in _read(next(tmp_path.rglob("*.BIN"))) if m.get_type() == "CAM"]
    assert [m.Img for m in cams] == [1, 2, 3]
    for m, photo in zip(cams, photos, strict=True):
        assert (m.Lat, m.Lng) == pytest.approx((photo.lat_deg, photo.lon_deg), abs=1e-6)
        assert m.RelAlt == pytest.approx(photo.alt_rel_m) and m.R == pytest.approx(
            math.degrees(photo.roll_rad), abs=0.01
        )


# pymavlink's mavgraph.py draws with Axes.plot_date, which matplotlib 3.10 deprecated and 3.11
# removed; the shim gives it back as what it was (a plot on a date axis) so the reader is tested
PLOT_DATE_SHIM = """
import runpy, sys
import matplotlib
matplotlib.use("Agg")
from matplotlib.axes import Axes
if not hasattr(Axes, "plot_date"):
    def plot_date(self, x, y, fmt="o", tz=None, xdate=True, ydate=False, **kwargs):
        if xdate:
            self.xaxis_date(tz)
        return self.plot(x, y, fmt, **kwargs)
    Axes.plot_date = plot_date
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def test_mavgraph_draws_the_laws_signals_from_a_flights_log(tmp_path):
    import shutil
    import subprocess
    import sys

    mavgraph = shutil.which("mavgraph.py") or str(Path(sys.executable).parent / "mavgraph.py")
    h = _flight(tmp_path, seconds=8.0)
    _finish(h)
    log = next(tmp_path.rglob("*.BIN"))
    out = tmp_path / "graph.png"
    done = subprocess.run(
        [sys.executable, "-c", PLOT_DATE_SHIM, mavgraph, "--output", str(out), str(log), "LYAP.Ed", "ATT.Roll"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert out.stat().st_size > 10_000 and "No data to graph" not in done.stdout
