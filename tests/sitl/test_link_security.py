"""MAVLink 2 signing, parameter durability under kill -9, the tlog's flush, and a flood."""

import dataclasses
import json
import os
import signal
import struct
import subprocess
import time

import pytest
from pymavlink import mavutil

from autopilot.daemon import load_config
from autopilot.vehicle import all_params
from sitl.benches.runtime import bare_daemon
from sitl.runners.launch import (
    daemon_command,
    daemon_env,
    flood_command,
    simulator_command,
    start_process,
    stop_process,
)
from sitl.runners.orchestrate import free_udp_port
from tests.conftest import start_session, stop_session

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

M = mavutil.mavlink


@pytest.fixture
def signing(tmp_path):
    port = free_udp_port()
    s = start_session(tmp_path, gcs_url=f"udpout:127.0.0.1:{port}")
    stop_session(s)
    cfg = load_config(tmp_path / "daemon.toml")
    signed = dataclasses.replace(
        cfg, link=dataclasses.replace(cfg.link, signing_key="minave test passphrase", require_signing=True)
    )
    (tmp_path / "signed.toml").write_text(signed.to_toml())
    env = daemon_env()
    daemon, _ = start_process(daemon_command(tmp_path / "signed.toml"), env=env)
    bus_port = int(cfg.board["listen"].rsplit(":", 1)[1])
    sim = subprocess.Popen(
        simulator_command("quick_line", bus_port, tmp_path, 300.0), stdout=subprocess.DEVNULL, env=env
    )
    yield port
    stop_process(sim)
    stop_process(daemon)


def connect(port, key=None):
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    assert conn.wait_heartbeat(timeout=20)
    return conn


def value_of(conn, name):
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3, condition=f"PARAM_VALUE.param_id=='{name}'")
    return msg.param_value if msg else None


def hostile_codec(key):
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    mav = dialect.MAVLink(None, srcSystem=254, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return dialect, mav


def test_with_signing_required_unsigned_and_wrongly_signed_requests_are_refused(signing):
    import hashlib
    import socket

    good = hashlib.sha256(b"minave test passphrase").digest()
    ok = connect(signing, good)
    hb = ok.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb._signed, "telemetry must be signed"
    daemon_addr = next(iter(ok.clients))  # the daemon's own socket (udpin learns its peers)
    before = value_of(ok, "LYA_K_S")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for key in (None, hashlib.sha256(b"wrong key").digest()):
        d, mav = hostile_codec(key)
        for msg in (
            d.MAVLink_param_set_message(1, 1, b"LYA_K_S", 2.5, 9),
            d.MAVLink_command_long_message(1, 1, 176, 0, 1, 12, 0, 0, 0, 0, 0),
            d.MAVLink_mission_count_message(1, 1, 3, 0),
        ):
            sock.sendto(msg.pack(mav), daemon_addr)
    time.sleep(1.0)
    assert value_of(ok, "LYA_K_S") == pytest.approx(before)
    assert ok.recv_match(type="HEARTBEAT", blocking=True, timeout=3).custom_mode == 10
    ok.mav.param_set_send(1, 1, b"LYA_K_S", 2.5, M.MAV_PARAM_TYPE_REAL32)
    time.sleep(0.5)
    assert value_of(ok, "LYA_K_S") == pytest.approx(2.5)
    ok.mav.mission_count_send(1, 1, 2, 0)
    assert ok.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=3) is not None
    ok.close()
    sock.close()


def start_bare_daemon(tmp_path, param_file, gcs_port):
    return bare_daemon(tmp_path, gcs_port, param_file, tlog=True)


@pytest.mark.parametrize("trial", range(3))
def test_params_file_survives_kill_9_during_a_burst_of_param_sets(tmp_path, trial):
    param_file = tmp_path / "minave.param"
    gcs_port = free_udp_port()
    proc = start_bare_daemon(tmp_path, param_file, gcs_port)
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{gcs_port}", source_system=255)
    old = all_params()["LYA_K_S"]
    values = [1.0 + 0.01 * i for i in range(400)]
    for i, v in enumerate(values):
        conn.mav.param_set_send(1, 1, b"LYA_K_S", v, M.MAV_PARAM_TYPE_REAL32)
        conn.mav.param_set_send(1, 1, b"LYA_GAMMA", 1e-5 * (1 + i % 7), M.MAV_PARAM_TYPE_REAL32)
        if i == 150 + 60 * trial:
            os.kill(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.002)
    proc.wait()
    conn.close()
    assert param_file.exists(), "no PARAM_SET of the burst reached the disk before the kill"
    reg = all_params()
    reg.load_file(param_file)  # always parses
    sent = values[: i + 1]
    assert reg["LYA_K_S"] != old and any(abs(reg["LYA_K_S"] - v) < 1e-5 for v in sent)  # MAVLink carries float32


def test_tlog_loses_at_most_a_second_on_kill_9(tmp_path):
    proc = start_bare_daemon(tmp_path, tmp_path / "p.param", free_udp_port())
    time.sleep(3.0)
    killed_at = time.time()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    data = (tmp_path / "bare.tlog").read_bytes()
    last, i = 0, 0
    while i + 8 < len(data):
        (stamp,) = struct.unpack_from(">Q", data, i)
        last = max(last, stamp)
        length = data[i + 9] + 12 if data[i + 8] == 0xFD else data[i + 9] + 8
        i += 8 + length
    assert killed_at - last / 1e6 <= 1.0


@pytest.mark.xdist_group("cpu")  # the loop-rate deadline
def test_keeps_its_loop_rate_under_a_flood_of_garbage_and_hostile_messages(tmp_path):
    gcs_port = free_udp_port()
    proc = start_bare_daemon(tmp_path, tmp_path / "p.param", gcs_port)
    flood = subprocess.Popen(
        flood_command(gcs_port, 6.0, 10_000.0, proc.pid),
        stdout=subprocess.PIPE,
        text=True,
    )
    out, _ = flood.communicate(timeout=60)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=10)
    report = json.loads((tmp_path / "log" / "daemon.json").read_text())
    sent = int(out.split("sent ")[1].split()[0])
    assert sent > 40_000
    assert report["loop_rate_hz"] > 95.0 and report["link_rejected"] > 0
    rss = [int(line.split()[1]) for line in out.splitlines() if line.startswith("rss_kb")]
    assert rss and max(rss) - min(rss) < 30_000, f"daemon memory grew: {rss}"
