"""The whole daemon in real-time SITL against a real pymavlink ground station: a kill -9
mid-flight is survived as systemd would restart it, and hostile input never stops the
heartbeat."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Cmd
from minave.cli import sitl_command
from sitl.runners.orchestrate import free_udp_port
from tests.conftest import recv, start_session, stop_session, upload, wait_for

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

M = mavutil.mavlink
AUTO, RTL = 10, 11


def drain(conn) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


KILL_AT_M = 650.0  # from home, as the restart target says
FLY_ON_S = 120.0  # after the kill, to the flight's normal end
KILL_FLIGHT_S = 175.0  # the kill comes about 45 s in (650 m at 17 m/s, after the start-up turn)


@pytest.fixture
def sitl_cli(tmp_path):
    """``minave sitl`` itself, real time, with the estimator (not --truth), sending MAVLink to a
    pymavlink GCS."""
    gcs_port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    started = time.monotonic()
    proc = subprocess.Popen(
        sitl_command(
            "--scenario",
            "quick_line",
            "--duration",
            str(KILL_FLIGHT_S),
            "--out",
            str(tmp_path),
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            "--no-report",
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    yield conn, proc, tmp_path, started
    interrupt_group(proc)
    conn.close()


def interrupt_group(proc: subprocess.Popen) -> None:
    """Ctrl-C to a ``minave sitl`` still running (its own process group), SIGKILL after 15 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def received(conn, seconds: float, kinds: list[str]):
    """(monotonic time, message) of ``kinds`` from the autopilot for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = conn.recv_match(type=kinds, blocking=True, timeout=0.1)
        if msg is not None and msg.get_srcSystem() == 1:
            yield time.monotonic(), msg


def truth_clock_offset_s(truth: dict, estimates: list[tuple[float, float, float]], started: float) -> float:
    """The offset from this process's monotonic clock to the simulator's: the one that best
    lays the daemon's estimates of a healthy stretch of flight (wall time, lat, lon) on the
    truth (the simulator flies in real time from some seconds after ``started``)."""
    frame = LocalFrame(truth["lat_deg"][0], truth["lon_deg"][0], 0.0)
    t = np.asarray(truth["t_s"])
    points = zip(truth["lat_deg"], truth["lon_deg"], strict=True)
    tn, te = np.array([frame.to_ned(la, lo, 0.0)[:2] for la, lo in points]).T
    wall = np.array([w for w, _, _ in estimates])
    en, ee = np.array([frame.to_ned(la, lo, 0.0)[:2] for _, la, lo in estimates]).T
    offsets = np.arange(-started - 60.0, -started, 0.01)
    misfit = [np.sum(np.hypot(np.interp(wall + c, t, tn) - en, np.interp(wall + c, t, te) - ee)) for c in offsets]
    return float(offsets[int(np.argmin(misfit))])


def truth_error_m(truth: dict, wall: float, offset_s: float, lat: float, lon: float) -> float:
    frame = LocalFrame(truth["lat_deg"][0], truth["lon_deg"][0], 0.0)
    t = wall + offset_s
    tlat = float(np.interp(t, truth["t_s"], truth["lat_deg"]))
    tlon = float(np.interp(t, truth["t_s"], truth["lon_deg"]))
    n, e, _ = frame.to_ned(lat, lon, 0.0)
    tn, te, _ = frame.to_ned(tlat, tlon, 0.0)
    return math.hypot(n - tn, e - te)


def test_a_kill_9_650_m_from_home_is_survived_armed_in_its_mode_on_its_track_to_the_flight_end(sitl_cli):
    """kill -9 of the daemon 650 m from home (estimator on): heartbeat back within 3 s, armed
    in AUTO, the estimate within 10 m of the truth from 1 s after the restarted daemon's first
    fix, and the flight goes on for 120 s to its normal end on its line and altitude."""
    conn, proc, out, started = sitl_cli
    hb = recv(conn, "HEARTBEAT", 30, lambda m: m.custom_mode == AUTO and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None, "never armed in AUTO"
    home = recv(conn, "HOME_POSITION", 10)
    assert home is not None
    frame = LocalFrame(home.latitude * 1e-7, home.longitude * 1e-7, 0.0)
    estimates: list[tuple[float, float, float]] = []  # the healthy daemon's: the clock alignment
    before = None
    for wall, msg in received(conn, 120.0, ["GLOBAL_POSITION_INT"]):
        estimates.append((wall, msg.lat * 1e-7, msg.lon * 1e-7))
        n, e, _ = frame.to_ned(msg.lat * 1e-7, msg.lon * 1e-7, 0.0)
        if math.hypot(n, e) >= KILL_AT_M:
            before = msg
            break
    assert before is not None, f"never {KILL_AT_M:g} m from home"
    # the restart state saved since then (a kill before it would test an older state)
    state_file = Path(tomllib.loads((out / "daemon.toml").read_text())["vehicle"]["state_file"])
    boot_s = time.clock_gettime(time.CLOCK_BOOTTIME)
    saved = wait_for(lambda: json.loads(state_file.read_text())["saved_boot_s"] > boot_s, 5.0)
    assert saved, f"no restart state saved in {state_file}"
    old_pid = int((out / "daemon.pid").read_text())
    os.kill(old_pid, signal.SIGKILL)
    killed = time.monotonic()
    drain(conn)
    statustexts: list[str] = []
    back_s = fix_wall = None
    after: list[tuple[float, float, float]] = []
    alts, modes, heartbeats = [], set(), []
    kinds = ["STATUSTEXT", "HEARTBEAT", "GPS_RAW_INT", "GLOBAL_POSITION_INT"]
    for wall, msg in received(conn, FLY_ON_S + 60.0, kinds):
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            statustexts.append(msg.text)
        elif kind == "HEARTBEAT" and msg.type == M.MAV_TYPE_FIXED_WING:
            armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            if back_s is None and armed and msg.custom_mode == AUTO:
                back_s = wall - killed
            if back_s is not None:
                modes.add((msg.custom_mode, armed))
                heartbeats.append(wall)
        elif kind == "GPS_RAW_INT" and fix_wall is None and msg.fix_type >= 3:
            fix_wall = wall  # the restarted daemon's first fix is in its estimate
        elif kind == "GLOBAL_POSITION_INT" and fix_wall is not None:
            after.append((wall, msg.lat * 1e-7, msg.lon * 1e-7))
            alts.append(msg.relative_alt / 1000.0)
        if proc.poll() is not None:
            break
    assert back_s is not None and back_s <= 3.0, f"no armed AUTO heartbeat within 3 s of the kill ({back_s})"
    assert int((out / "daemon.pid").read_text()) != old_pid
    assert any(text.startswith("WDG: resumed armed AUTO") for text in statustexts), statustexts
    assert modes == {(AUTO, True)}, f"left armed AUTO after the restart: {modes}"
    gap_s = max(b - a for a, b in zip(heartbeats, heartbeats[1:], strict=False))
    assert gap_s < 2.5 and heartbeats[-1] - killed > FLY_ON_S, (
        f"heartbeat gap {gap_s:.1f} s, last {heartbeats[-1] - killed:.0f} s after the kill"
    )
    assert min(alts) > before.relative_alt / 1000.0 - 15.0 and max(alts) < before.relative_alt / 1000.0 + 15.0
    assert proc.wait(timeout=60) == 0, proc.stderr.read()[-2000:]
    truth = json.loads((out / "truth.json").read_text())
    offset = truth_clock_offset_s(truth, estimates[-60:], started)
    errors = [(wall - fix_wall, truth_error_m(truth, wall, offset, lat, lon)) for wall, lat, lon in after]
    settled = [err for dt, err in errors if 1.0 <= dt <= 10.0]
    assert settled and max(settled) <= 10.0, errors[:20]
    t = np.asarray(truth["t_s"])
    flown_on = t >= killed + offset
    xtrack = np.abs(np.asarray(truth["east_m"])[flown_on])  # the line runs north through the origin
    assert xtrack.max() < 30.0, f"{xtrack.max():.1f} m off the line after the restart"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["sim_time_s"] - (killed + offset) >= FLY_ON_S, "the flight did not go on after the kill"
    assert metrics["completed"] and metrics["daemon_restarts"] == 1 and metrics["final_mode"] == "AUTO", metrics
    print(
        f"kill -9 {KILL_AT_M:g} m from home: heartbeat back armed in AUTO {back_s:.2f} s after; position error "
        f"{errors[0][1]:.1f} m at the first fix report, at most {max(settled):.1f} m 1-10 s after it; "
        f"cross-track at most {xtrack.max():.1f} m over the {metrics['sim_time_s'] - (killed + offset):.0f} s flown on"
    )


def heartbeat_gaps(conn, seconds: float, during) -> float:
    """Run ``during`` actions while receiving; the largest gap between daemon heartbeats."""
    last = None
    worst = 0.0
    end = time.monotonic() + seconds
    actions = list(during)
    while time.monotonic() < end:
        if actions:
            actions.pop(0)()
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
        now = time.monotonic()
        if msg is not None and msg.get_srcSystem() == 1:
            if last is not None:
                worst = max(worst, now - last)
            last = now
    assert last is not None, "no heartbeat at all"
    return max(worst, time.monotonic() - last)


@pytest.mark.xdist_group("cpu")  # the heartbeat-gap deadline
def test_hostile_input_leaves_the_heartbeat_without_a_gap_over_1_5_s(tmp_path):
    session = start_session(tmp_path, "quick_line", gcs_url=None)
    conn = None
    try:
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{session.gcs_port}", source_system=255, source_component=190
        )
        hb = recv(conn, "HEARTBEAT", 15, lambda m: m.custom_mode == AUTO)
        assert hb is not None
        pos = recv(conn, "GLOBAL_POSITION_INT", 5)
        lat0, lon0 = pos.lat, pos.lon
        G, R = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_MISSION

        def item(command, frame=R, p1=0.0, p2=0.0, lat=0, lon=0, alt=0.0):
            return (frame, command, p1, p2, 0.0, 0.0, lat, lon, alt)

        def point(dn_m, de_m):
            lat, lon = lat0 + round(dn_m / 111_320 * 1e7), lon0 + round(de_m / 104_950 * 1e7)
            return item(Cmd.NAV_WAYPOINT, G, lat=lat, lon=lon, alt=100.0)

        home = item(Cmd.NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_INT, lat=lat0, lon=lon0)
        acks = {}

        def send(name, items):
            def action():
                acks[name] = upload(conn, items)

            return action

        def command(name, cmd, *p, frame=None):
            def action():
                params = list(p) + [0.0] * (7 - len(p))
                if frame is None:
                    conn.mav.command_long_send(1, 1, cmd, 0, *params)
                else:
                    conn.mav.command_int_send(
                        1, 1, frame, cmd, 0, 0, *params[:4], int(params[4]), int(params[5]), params[6]
                    )
                acks[name] = recv(conn, "COMMAND_ACK", 3, lambda m: m.command == cmd)

            return action

        def param(name, pname, value):
            def action():
                conn.mav.param_set_send(1, 1, pname.encode(), value, M.MAV_PARAM_TYPE_REAL32)
                acks[name] = recv(conn, "PARAM_VALUE", 3, lambda m: m.param_id == pname)

            return action

        actions = [
            send(
                "jump_cycle",
                [home, point(300, 0), item(Cmd.DO_JUMP, p1=3, p2=-1), item(Cmd.DO_JUMP, p1=2, p2=-1)],
            ),
            send("jump_self", [home, item(Cmd.DO_JUMP, p1=1, p2=-1)]),
            send("nan_item", [home, item(Cmd.NAV_WAYPOINT, G, p1=math.nan, lat=lat0, lon=lon0, alt=100.0)]),
            send("out_of_range", [home, item(Cmd.NAV_WAYPOINT, G, lat=95 * 10**7, lon=lon0, alt=100.0)]),
            send("zigzag", [home] + [point(40 * i, 40 * (i % 2)) for i in range(1, 8)]),
            send("reversal", [home, point(200, 0), point(0, 0), point(200, 0)]),
            command("start", M.MAV_CMD_MISSION_START, 1),
            command(
                "reposition_100km",
                M.MAV_CMD_DO_REPOSITION,
                -1,
                0,
                0,
                0,
                lat0,
                lon0,
                100_000.0,
                frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ),
            command(
                "reposition_frame", M.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, lat0, lon0, 100.0, frame=M.MAV_FRAME_LOCAL_NED
            ),
            command("home_nan", M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat0 * 1e-7, lon0 * 1e-7, math.nan),
            command("mode_nan", M.MAV_CMD_DO_SET_MODE, 1, math.nan),
            param("thr_min_above_max", "THR_MIN", 0.95),
            param("servo_min_above_max", "SERVO1_MIN", 2100.0),
            param("nan_param", "LYA_K_S", math.nan),
        ]
        worst = heartbeat_gaps(conn, 25.0, actions)
        assert worst <= 1.5, f"heartbeat gap {worst:.2f} s"
        for name in ("jump_cycle", "jump_self", "nan_item", "out_of_range"):
            assert acks[name] is not None and acks[name].type != M.MAV_MISSION_ACCEPTED, name
        for name in ("zigzag", "reversal"):
            assert acks[name] is not None and acks[name].type == M.MAV_MISSION_ACCEPTED, name
        assert acks["start"].result == M.MAV_RESULT_ACCEPTED
        for name in ("reposition_100km", "reposition_frame", "home_nan", "mode_nan"):
            assert acks[name] is not None and acks[name].result == M.MAV_RESULT_DENIED, name
        assert acks["thr_min_above_max"].param_value == 0.0
        assert acks["servo_min_above_max"].param_value == 1000.0
        assert math.isfinite(acks["nan_param"].param_value)
        reached = recv(conn, "MISSION_ITEM_REACHED", 60, lambda m: m.seq == 2)
        assert reached is not None, "the reversal mission's turn-back waypoint was never reached"
        hb = recv(conn, "HEARTBEAT", 3)
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        if conn is not None:
            conn.close()
        stop_session(session)


def test_a_30_s_gps_outage_on_a_circle_in_wind_gives_the_mission_back(tmp_path):
    """20 s of dead reckoning, then LOITER; when the fix returns the aircraft goes back to AUTO
    and rejoins the circle instead of orbiting where it lost the GPS."""
    import json

    from autopilot.guidance.common import path_errors
    from autopilot.guidance.paths import path_from_spec
    from sitl.runners.orchestrate import run_sitl
    from sitl.sim.scenario import load_scenario

    scenario = tmp_path / "circle_gps_loss.toml"
    scenario.write_text("""
[start]
lat_deg = 48.8566
lon_deg = 2.3522
alt_m = 120.0
heading_deg = 90.0
[path]
type = "circle"
north_m = 600.0
east_m = 0.0
radius_m = 250.0
clockwise = true
[wind]
speed_mps = 6.0
from_deg = 270.0
[run]
duration_s = 200.0
seed = 3
[sensors]
noise = true
[[faults]]
kind = "gps_loss"
start_s = 70.0
duration_s = 30.0
""")
    sc = load_scenario(str(scenario))
    metrics = run_sitl(sc, lockstep=True, out=tmp_path / "run", gcs=None, report=False, progress=False)
    assert metrics["completed"] and metrics["final_mode"] == "AUTO"
    events = [e["text"] for e in json.loads((tmp_path / "run" / "events.json").read_text())]
    assert "GPS failsafe: LOITER" in events and "GPS failsafe cleared" in events
    assert any(e.startswith("Mode AUTO (gps dead reckoning cleared)") for e in events), events
    truth = json.loads((tmp_path / "run" / "truth.json").read_text())
    path = path_from_spec(sc.path)
    late = [
        abs(path_errors(n, e, *path.position(path.nearest(n, e)), path.at(path.nearest(n, e)).tangent_rad)[1])
        for t, n, e in zip(truth["t_s"], truth["north_m"], truth["east_m"], strict=True)
        if t > 170.0
    ]
    assert max(late) < 10.0, f"still {max(late):.0f} m off the circle after the outage"


LAND_SEQ = 6  # the circuit's NAV_LAND (home 0, takeoff 1, four waypoints)
KILL_BELOW_M = 25.0  # on final: below this height over the approach, in the landing stage
WATCH_AFTER_DISARM_S = 25.0  # the run goes on this long past the disarm: no kill, no restart


def test_a_kill_9_on_final_resumes_the_landing_touches_down_in_the_box_and_disarms_for_good(tmp_path):
    """kill -9 of the daemon on the circuit's final (below 25 m, landing): the restarted daemon
    resumes armed in AUTO on the NAV_LAND, flares, touches down in the bench's box and disarms;
    25 s on the supervisor has neither killed nor restarted it again."""
    from dataclasses import replace

    from sitl.runners.landing import landing_ok
    from sitl.sim.scenario import load_scenario

    scenario = tmp_path / "circuit_kill.toml"
    scenario.write_text(replace(load_scenario("circuit"), after_disarm_s=WATCH_AFTER_DISARM_S).to_toml())
    out = tmp_path / "run"
    gcs_port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    command = ("--scenario", str(scenario), "--out", str(out), "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--no-report")
    proc = subprocess.Popen(
        sitl_command(*command),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        hb = recv(conn, "HEARTBEAT", 60, lambda m: m.custom_mode == AUTO and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None, "never armed in AUTO"
        seq = None
        before = None
        for _, msg in received(conn, 300.0, ["MISSION_CURRENT", "GLOBAL_POSITION_INT"]):
            if msg.get_type() == "MISSION_CURRENT":
                seq = msg.seq
            elif seq == LAND_SEQ and 5.0 < msg.relative_alt / 1000.0 < KILL_BELOW_M:
                before = msg
                break
        assert before is not None, f"never below {KILL_BELOW_M:g} m on the landing"
        state_file = Path(tomllib.loads((out / "daemon.toml").read_text())["vehicle"]["state_file"])
        boot_s = time.clock_gettime(time.CLOCK_BOOTTIME)
        assert wait_for(lambda: json.loads(state_file.read_text())["saved_boot_s"] > boot_s, 5.0), "no state saved"
        old_pid = int((out / "daemon.pid").read_text())
        os.kill(old_pid, signal.SIGKILL)
        killed = time.monotonic()
        drain(conn)
        statustexts: list[str] = []
        back_s = disarmed = pid_at_disarm = None
        heartbeats: list[float] = []
        resumed_on: set[int] = set()
        armed_modes: set[int] = set()
        kinds = ["STATUSTEXT", "HEARTBEAT", "MISSION_CURRENT"]
        for wall, msg in received(conn, 180.0, kinds):
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                statustexts.append(msg.text)
            elif kind == "HEARTBEAT" and msg.type == M.MAV_TYPE_FIXED_WING:
                armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                if back_s is None and armed:
                    back_s = wall - killed
                if back_s is not None and armed:
                    armed_modes.add(msg.custom_mode)
                if back_s is not None and not armed and disarmed is None:
                    disarmed, pid_at_disarm = wall, int((out / "daemon.pid").read_text())
                heartbeats.append(wall)
            elif kind == "MISSION_CURRENT" and back_s is not None and disarmed is None:
                resumed_on.add(msg.seq)
            if proc.poll() is not None:
                break
        assert back_s is not None and back_s <= 3.0, f"no armed heartbeat within 3 s of the kill ({back_s})"
        assert any(t.startswith(f"WDG: resumed armed AUTO WP {LAND_SEQ}") for t in statustexts), statustexts
        assert armed_modes == {AUTO} and resumed_on == {LAND_SEQ}, (armed_modes, resumed_on)
        assert any(t.startswith("Flare") for t in statustexts) and "Auto disarmed" in statustexts, statustexts
        assert disarmed is not None, "never disarmed after the restart"
        after = [w for w in heartbeats if w >= disarmed]
        gap_s = max(b - a for a, b in zip(after, after[1:], strict=False))
        assert after[-1] - disarmed >= 20.0 and gap_s < 2.5, f"heard {after[-1] - disarmed:.0f} s past the disarm"
        assert proc.wait(timeout=60) == 0, proc.stderr.read()[-2000:]
    finally:
        interrupt_group(proc)
        conn.close()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] and metrics["daemon_restarts"] == 1, metrics
    assert int((out / "daemon.pid").read_text()) == pid_at_disarm != old_pid  # no restart after the disarm
    assert landing_ok(metrics) and metrics["disarm_after_touchdown_s"] is not None, metrics
    print(
        f"kill -9 at {before.relative_alt / 1000.0:.0f} m on final: back armed {back_s:.2f} s after; touchdown "
        f"{metrics['touchdown_along_m']:+.1f} m along, {metrics['touchdown_across_m']:+.1f} m across, sink "
        f"{metrics['touchdown_sink_mps']:.2f} m/s; heard {after[-1] - disarmed:.0f} s past the disarm, no restart"
    )
