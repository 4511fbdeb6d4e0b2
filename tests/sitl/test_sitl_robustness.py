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

import pytest
from pymavlink import mavutil

from autopilot.mission import Cmd
from minave.cli import sitl_command
from sitl.runners.orchestrate import free_udp_port
from tests.conftest import recv, start_session, stop_session, upload, wait_for

pytestmark = pytest.mark.realtime  # against the wall clock: run alone (minave check)

M = mavutil.mavlink
AUTO, RTL = 10, 11


def drain(conn) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


@pytest.fixture
def sitl_cli(tmp_path):
    """``minave sitl`` itself, real time, sending MAVLink to a pymavlink GCS."""
    gcs_port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    proc = subprocess.Popen(
        sitl_command(
            "--scenario",
            "quick_line",
            "--duration",
            "45",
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
    yield conn, proc, tmp_path
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    conn.close()


def test_a_kill_9_of_the_daemon_mid_flight_is_survived_armed_in_the_same_mode(sitl_cli):
    conn, proc, out = sitl_cli
    hb = recv(conn, "HEARTBEAT", 20, lambda m: m.custom_mode == AUTO and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None, "never armed in AUTO"
    time.sleep(3.0)  # in the air
    # the restart state saved since then (not assumed from the sleep: under load the first
    # save can come later, and a kill before it is a cold start, not the restart under test)
    state_file = Path(tomllib.loads((out / "daemon.toml").read_text())["vehicle"]["state_file"])
    armed_wall_s = time.time() - 3.0
    saved = wait_for(
        lambda: state_file.exists() and json.loads(state_file.read_text())["saved_wall_s"] > armed_wall_s + 1.0, 10.0
    )
    assert saved, f"no restart state saved in {state_file}"
    before = recv(conn, "GLOBAL_POSITION_INT", 3)
    old_pid = int((out / "daemon.pid").read_text())
    os.kill(old_pid, signal.SIGKILL)
    killed = time.monotonic()
    drain(conn)
    statustexts = []
    resumed = None
    while resumed is None and time.monotonic() - killed < 3.0:
        msg = conn.recv_match(type=["STATUSTEXT", "HEARTBEAT"], blocking=True, timeout=0.1)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            statustexts.append(msg.text)
        elif msg is not None and msg.custom_mode == AUTO and msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
            resumed = msg
    back_s = time.monotonic() - killed
    assert resumed is not None, "no armed AUTO heartbeat within 3 s of the kill"
    assert int((out / "daemon.pid").read_text()) != old_pid
    deadline = time.monotonic() + 3.0
    after = None
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=["STATUSTEXT", "GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=0.1)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            statustexts.append(msg.text)
        elif msg.get_type() == "GLOBAL_POSITION_INT":
            after = msg
        else:
            assert msg.custom_mode == AUTO and msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert after is not None and after.alt / 1000.0 > 50.0, "not airborne after the restart"  # started at 100 m
    assert abs(after.relative_alt - before.relative_alt) / 1000.0 < 15.0, "home altitude lost in the restart"
    assert any(text.startswith("WDG: resumed armed AUTO") for text in statustexts), statustexts
    print(f"heartbeat back armed in AUTO {back_s:.2f} s after kill -9")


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
