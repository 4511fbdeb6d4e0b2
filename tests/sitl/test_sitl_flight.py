"""Whole-aircraft flights: the real daemon process flies the JSBSim model over the UDP bus."""

import csv
import json
import os
import signal
import socket
import subprocess
import time
import tomllib
from pathlib import Path

import pytest

from minave.cli import sitl_command
from sitl.runners.orchestrate import run_sitl


def test_flies_a_short_line_in_lockstep_and_writes_metrics_tlog_and_report(tmp_path):
    m = run_sitl("quick_line", lockstep=True, out=tmp_path, gcs=None, progress=False)
    assert m["completed"] and m["bus_lost_frames"] == 0
    assert m["join_time_s"] is not None and m["xtrack_rms_m"] < 1.5
    assert m["alt_err_rms_m"] < 1.5 and m["airspeed_err_rms_mps"] < 1.0
    # true bank: the limit applies to the estimated attitude, whose error in a saturated turn is ~2 deg
    assert m["bank_max_deg"] < 20.0
    saved = json.loads((tmp_path / "metrics.json").read_text())
    for key in (
        "law",
        "scenario",
        "seed",
        "sim_time_s",
        "wall_time_s",
        "join_time_s",
        "dubins_time_s",
        "xtrack_rms_m",
        "xtrack_max_after_join_m",
        "held",
        "overshoot_m",
        "path_end_s",
        "loop_x_realtime",
        "bank_max_deg",
        "airspeed_err_rms_mps",
        "alt_err_rms_m",
        "loop_overruns",
        "bus_lost_frames",
        "completed",
        "trajectory_sha256",
    ):
        assert key in saved
    assert (tmp_path / "flight.tlog").stat().st_size > 10_000
    assert len(list((tmp_path / "report").glob("*.png"))) >= 7
    # on the path the ailerons work quietly: no bang-bang on each 4 Hz GPS correction
    with open(tmp_path / "onboard.csv") as f:
        aileron = sorted(abs(float(r["aileron"])) for r in csv.DictReader(f) if float(r["t_s"]) > m["join_time_s"])
    assert aileron[int(0.99 * len(aileron))] < 0.4


def test_lockstep_is_deterministic_for_one_seed(tmp_path):
    runs = [
        run_sitl(
            "quick_line",
            lockstep=True,
            out=tmp_path / f"r{i}",
            gcs=None,
            progress=False,
            report=False,
            duration_s=20.0,
            seed=seed,
        )["trajectory_sha256"]
        for i, seed in enumerate((3, 3, 4))
    ]
    assert runs[0] == runs[1] != runs[2]


@pytest.mark.parametrize("law", ["l1", "npfg", "vf"])
def test_every_law_flies_the_airframe(tmp_path, law):
    m = run_sitl("quick_line", law=law, lockstep=True, out=tmp_path, gcs=None, progress=False, report=False, truth=True)
    assert m["completed"] and m["join_time_s"] is not None and m["law"] == law


def test_same_trajectory_in_lockstep_at_any_speed_and_any_bus_wait(tmp_path):
    fast = run_sitl(
        "quick_line",
        lockstep=True,
        out=tmp_path / "fast",
        gcs=None,
        progress=False,
        report=False,
        duration_s=15.0,
        seed=9,
    )
    blocking = run_sitl(
        "quick_line",
        lockstep=True,
        out=tmp_path / "blocking",
        gcs=None,
        progress=False,
        report=False,
        duration_s=15.0,
        seed=9,
        spin_us=0,
    )
    paced = run_sitl(
        "quick_line",
        lockstep=False,
        speedup=20.0,
        out=tmp_path / "paced",
        gcs=None,
        progress=False,
        report=False,
        duration_s=15.0,
        seed=9,
    )
    assert fast["trajectory_sha256"] == blocking["trajectory_sha256"] == paced["trajectory_sha256"]
    assert paced["x_realtime"] < 25.0


def test_the_simulator_started_ahead_of_the_daemon_flies_only_on_its_start_line(tmp_path):
    # minave sitl starts the MNAV bus simulator while the daemon starts; the simulator loads
    # and trims, then waits: a parent gone before the start line (stdin closed) sends nothing
    from sitl.runners.launch import simulator_command

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(0.5)
    cmd = simulator_command("quick_line", listener.getsockname()[1], tmp_path, 5.0, lockstep=True, start_on_stdin=True)
    done = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
    with pytest.raises(TimeoutError):
        listener.recvfrom(4096)
    listener.close()
    assert done.returncode == 2 and "standard input closed before the start line" in done.stderr
    assert not (tmp_path / "bus.json").exists()


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[1]) == pid:
                kids.append(int(entry))
    return kids


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("ctrl_c_reaches", ["the whole terminal group", "minave sitl alone"])
def test_ctrl_c_stops_simulator_and_daemon_and_frees_the_bus_port(tmp_path, ctrl_c_reaches):
    proc = subprocess.Popen(
        sitl_command(
            "--scenario",
            "quick_line",
            "--speedup",
            "5",
            "--out",
            str(tmp_path),
            "--no-report",
            "--gcs",
            "",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        # as from a terminal: a suite started in the background by a shell without job control
        # inherits SIGINT ignored, and a Python started so never turns it into KeyboardInterrupt
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    seen = b""
    deadline = time.monotonic() + 60
    while b"mode=AUTO" not in seen and time.monotonic() < deadline:  # flying, mode shown
        seen += os.read(proc.stderr.fileno(), 4096)
    assert b"mode=AUTO" in seen
    kids = _children(proc.pid)
    assert len(kids) == 2  # daemon and simulator
    if ctrl_c_reaches == "the whole terminal group":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and b"interrupted; simulator and daemon stopped" in err
    assert not [k for k in kids if _running(k)]
    bus_port = int(tomllib.loads((tmp_path / "daemon.toml").read_text())["board"]["listen"].rsplit(":", 1)[1])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", bus_port))


def test_a_pack_too_small_for_the_flight_ends_in_the_low_battery_rtl(tmp_path):
    """battery_low: 120 mAh drained by the JSBSim motor's current; BATT_LOW_MAH = 40 -> RTL."""
    m = run_sitl("battery_low", lockstep=True, out=tmp_path, gcs=None, progress=False, report=False)
    events = json.loads((tmp_path / "events.json").read_text())
    low = next(e for e in events if e["text"].startswith("Battery low"))
    rtl = next(e for e in events if e["text"] == "Mode RTL (battery low failsafe)")
    assert 20.0 < low["t_s"] < 60.0 and rtl["t_s"] == low["t_s"]
    assert m["completed"] and m["final_mode"] == "RTL" and m["battery_used_mah"] > 80.0
    with open(tmp_path / "onboard.csv") as f:
        rows = [r for r in csv.DictReader(f) if float(r["t_s"]) > low["t_s"] + 40.0]
    assert max(abs(float(r["north_m"])) for r in rows) < 400.0  # turned back: circling home


@pytest.mark.parametrize("seed", [1, 3])
def test_the_6dof_aircraft_holds_the_figure_eight_through_its_tight_ends_in_wind(tmp_path, seed):
    """lemniscate: 104 m curves in a 3 m/s wind and light turbulence, on the law's own state
    (truth), so that what is measured is the guidance and the airspeed it asks for: after
    joining never more than the held bound (5 m) from the path. With the curvature read 2 s
    apart and 95 % of the bank planned for, the first tight end ran out of bank while TECS
    was still slowing (5.3 and 5.5 m out on these seeds)."""
    m = run_sitl(
        "lemniscate", lockstep=True, out=tmp_path, gcs=None, progress=False, report=False, truth=True, seed=seed
    )
    assert m["completed"] and m["held"], m["xtrack_max_after_join_m"]


def test_from_a_high_field_the_figure_eight_is_slowed_for_within_the_airframes_reach(tmp_path):
    """lemniscate_high_field, seed 1: 2800 m (0.76 of the sea-level density), 9 m/s, moderate
    turbulence, on truth. The plan stepped to ARSPD_MIN 8 s before each lobe and TECS traded
    the speed for height and back: 28.0 m out after joining, 4.46 m RMS. Slowed at the rate the
    idle drag allows, from where the curve's distance says, speed first: 15.3 m, 3.07 m (the
    lobes' tight ends need more bank than 17 degrees at any airspeed above ARSPD_MIN there)."""
    m = run_sitl(
        "lemniscate_high_field", lockstep=True, out=tmp_path, gcs=None, progress=False, report=False, truth=True, seed=1
    )
    assert m["completed"] and m["xtrack_max_after_join_m"] < 20.0 and m["xtrack_rms_m"] < 3.5


@pytest.mark.parametrize(
    ("scenario", "xtrack_m", "heading_deg", "gps_loss_m"),
    [
        # the heading bound is the compass-free filter's in smooth flight, its known limit (the
        # attitude module's docstring): in long smooth turns part of the heading error hides in
        # the tilt; 8.1 deg RMS with the speed plan's slowing into the curves (6.6 without it)
        ("paper_sinusoid", 1.5, 9.0, None),
        ("sinusoid_crosswind", 1.2, 3.0, None),  # 5 m/s crosswind, moderate turbulence
        ("gps_loss_wind", None, None, 40.0),  # 30 s without GPS in a 6 m/s crosswind
    ],
    ids=["calm", "crosswind-turbulence", "gps-loss-in-wind"],
)
def test_without_a_compass_heading_crab_and_dead_reckoning_hold(tmp_path, scenario, xtrack_m, heading_deg, gps_loss_m):
    """The MNAV bus without its magnetometer: the CHR-6d's sensor set, the compass-free yaw filter."""
    m = run_sitl(scenario, lockstep=True, out=tmp_path, gcs=None, progress=False, report=False, compass=False)
    assert m["completed"]
    if xtrack_m is not None:
        assert m["xtrack_rms_m"] < xtrack_m and m["heading_err_rms_deg"] < heading_deg
    if gps_loss_m is not None:
        assert m["gps_loss_position_err_m"] < gps_loss_m


def test_an_airframe_changed_for_one_run_flies_and_the_metrics_say_what_changed(tmp_path):
    scenario = tmp_path / "heavier.toml"
    scenario.write_text(
        '[start]\nlat_deg = 19.51\nlon_deg = -99.13\n[path]\ntype = "line"\nbearing_deg = 0.0\nlength_m = 4000.0\n'
        "[run]\nduration_s = 40.0\n[aircraft.coefficients]\nCmq = -30.0\nClp = -0.45\n[aircraft.mass]\nemptywt = 1.05\n"
    )
    m = run_sitl(str(scenario), lockstep=True, out=tmp_path / "run", gcs=None, progress=False, report=False)
    assert m["completed"] and m["aircraft"] == "minave, Cmq = -30, Clp = -0.45, emptywt = 1.05"
    scenario.write_text(scenario.read_text().replace("Cmq =", "Cmqq ="))
    with pytest.raises(RuntimeError, match="'Cmqq' is not a coefficient of minave"):
        run_sitl(str(scenario), lockstep=True, out=tmp_path / "bad", gcs=None, progress=False, report=False)


GPS_LOSS_SHORT = """
[start]
lat_deg = 19.51
lon_deg = -99.13
east_m = -200.0
[path]
type = "sinusoid"
amplitude_m = 100.0
wavelength_m = 1200.0
length_m = 4800.0
[wind]
speed_mps = 6.0
from_deg = 270.0
[run]
duration_s = 125.0
[[faults]]
kind = "gps_loss"
start_s = 90.0
duration_s = 30.0
"""


@pytest.mark.realtime
@pytest.mark.xdist_group("cpu")  # the board's drivers in real time: one CPU-bound test at a time
@pytest.mark.parametrize(
    ("scenario", "duration_s", "xtrack_m", "heading_deg", "gps_loss_m"),
    [
        # the join and 45 s of the path, in turbulence: real time, so the compass-free heading's
        # convergence varies run to run (RMS over 30-90 s measured 1.7, 3.0, 5.3, 7.4 deg; it
        # is still settling, 3 deg by the end of the full flight); a heading that has failed
        # reads the crab angle, about 20 deg in this wind
        ("sinusoid_crosswind", 90.0, 2.0, 10.0, None),
        # 30 s without GPS in a 6 m/s crosswind, at 90 s, the compass-free heading still
        # settling: since the simulator carries its wind (eleventh session) 48.5, 42.0 and
        # 33.4 m in three real-time runs (heading error RMS 9.8 deg in the last), against the
        # issue's 40 m, which the full flight (below, slow) is held to; lockstep on the MNAV
        # bus without a compass it is 9.6 m. 60 m still fails a heading or wind gone wrong
        ("gps_loss_short", None, None, None, 60.0),
        pytest.param("sinusoid_crosswind", None, 1.2, 3.0, None, marks=pytest.mark.slow),  # the target flight
        pytest.param("gps_loss_wind", None, None, None, 40.0, marks=pytest.mark.slow),
    ],
    ids=["crosswind-short", "gps-loss-short", "crosswind-full", "gps-loss-full"],
)
def test_the_minave_i_board_in_wind_and_without_gps(tmp_path, scenario, duration_s, xtrack_m, heading_deg, gps_loss_m):
    """--board linux (real time): the hal/linux drivers, unmodified, on the pseudo-terminals,
    the I2C socket, IIO and sysfs PWM files the simulator drives, and the compass-free
    estimator on them."""
    if scenario == "gps_loss_short":
        (tmp_path / "gps_loss_short.toml").write_text(GPS_LOSS_SHORT)
        scenario = str(tmp_path / "gps_loss_short.toml")
    m = run_sitl(
        scenario,
        lockstep=False,
        out=tmp_path / "run",
        gcs=None,
        progress=False,
        report=False,
        board="linux",
        duration_s=duration_s,
    )
    assert m["completed"] and m["board"] == "linux"
    assert json.loads((tmp_path / "run" / "daemon.json").read_text())["faults"] == {}
    assert (tmp_path / "run" / "devices" / "devices.json").exists()
    if xtrack_m is not None:
        assert m["xtrack_rms_m"] < xtrack_m and m["heading_err_rms_deg"] < heading_deg
        # the altitude error holds the recovery from the start transient (the board starts
        # airborne with no airspeed sample yet) and varies run to run in real time: 1.88 m
        # alone on the 2-core machine, 5.93 m beside the rest of the suite on two workers;
        # the bank 20.5 deg at most in the turbulence
        assert m["alt_err_rms_m"] < 10.0 and m["bank_max_deg"] < 25.0
    if gps_loss_m is not None:
        assert m["gps_loss_position_err_m"] < gps_loss_m


def test_compare_scores_every_law_over_one_window_from_the_last_join(tmp_path):
    # GIVEN two laws that join the same line at different times; THEN beside each law's own
    # RMS (from its own join) compare reports each over the window from the later join, and
    # for the later-joining law the two windows, and so the two figures, are the same.
    from sitl.runners.orchestrate import run_compare

    assert run_compare("quick_line", "lyapunov,l1", None, tmp_path, truth=True, duration_s=40.0) == 0
    rows = json.loads((tmp_path / "compare.json").read_text())
    last_join = max(r["join_time_s"] for r in rows)
    assert all(r["common_from_s"] == last_join for r in rows)
    later = max(rows, key=lambda r: r["join_time_s"])
    assert later["xtrack_rms_common_m"] == pytest.approx(later["xtrack_rms_m"], rel=1e-9)
    earlier = min(rows, key=lambda r: r["join_time_s"])
    assert earlier["xtrack_rms_common_m"] < earlier["xtrack_rms_m"]  # its settling is no longer counted
