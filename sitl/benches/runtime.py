"""Benchmarks behind ``minave bench sitl|loop|link|airframe|logging``; each returns a flat dict.

* sitl: bare JSBSim steps (sim s per wall s), then the sensor models + MNAV codec in
  process, then the UDP bus in lockstep against a minimal echo peer in its own process.
* loop: the daemon's full cycle in process (parse a sensor frame, estimate, guide,
  control, encode the servo packet, due MAVLink streams), then a real-time 100 Hz run of
  that cycle on absolute deadlines with the other core kept busy; then the same run on the
  board's scheduling (SCHED_FIFO, as the daemon runs there; the other core still busy),
  quiet (``io_quiet_``) and while a ground station (its own process, over UDP) keeps an FTP
  CRC32 of a 100 MB file going and sends 50 PARAM_SETs a second (``io_load_``: the disk is
  the IO worker's).
* link: a pymavlink client against the daemon in SITL: the whole parameter list, and a
  100-item mission upload, over loopback UDP.
* logging: the DataFlash log's cost per loop cycle (two daemons in turn, with and without
  it), then the records dropped and bytes a second of a lockstep SITL flight's log.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import shutil
import socket
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hal.codecs import mnav
from hal.codecs.simbus import FLAG_END, Envelope, pack_envelope, unpack_envelope
from hal.udp import LOCKSTEP_SPIN_S, DatagramReceiver
from sitl.runners.launch import (
    daemon_command,
    daemon_env,
    flood_command,
    simulator_command,
    start_process,
    stop_process,
)
from sitl.sim.scenario import load_scenario

if TYPE_CHECKING:
    from sitl.sim.simulator import BusStats

__all__ = ["bench_sitl", "bench_loop", "bench_link", "bench_logdownload", "bench_airframe", "bench_logging"]


def _echo_peer(port_queue: mp.Queue, spin_s: float) -> None:
    """The minimal autopilot: answers each frame with a fixed servo packet, waiting the way the
    daemon's lockstep board does."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port_queue.put(sock.getsockname()[1])
    receiver = DatagramReceiver(sock, spin_s)
    servo = mnav.encode(mnav.MnavServo((32768, 36000, 45000, 32768, 32768, 32768, 32768, 32768, 32768)))
    while True:
        got = receiver.receive(30.0)
        if got is None:
            return
        env = unpack_envelope(got[0])
        sock.sendto(pack_envelope(Envelope(env.frame, env.sim_time_us, servo)), got[1])
        if env.flags & FLAG_END:
            return


def _udp_x_realtime(sc, sim_seconds: float, spin_s: float) -> tuple[float, BusStats]:
    from sitl.sim.simulator import Simulation, run_bus

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    peer = ctx.Process(target=_echo_peer, args=(q, spin_s), daemon=True)
    peer.start()
    port = q.get(timeout=30)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    stats = run_bus(Simulation(sc), sock, ("127.0.0.1", port), sim_seconds, lockstep=True, spin_s=spin_s)
    peer.join(timeout=10)
    sock.close()
    return stats.sim_time_s / stats.wall_time_s, stats


def bench_sitl(sim_seconds: float = 60.0) -> dict:
    """Start-up stage by stage (JSBSim load, trim, the whole Simulation built, the daemon from
    spawn to its ready line), then sim seconds per wall second: bare JSBSim, + sensors and
    codec, + the UDP bus in lockstep against the echo peer (both ends waiting as ``minave
    sitl`` does, and both always blocking)."""
    from sitl.sim.jsbsim_model import JsbsimAircraft
    from sitl.sim.simulator import Simulation

    sc = load_scenario("paper_sinusoid")
    t0 = time.perf_counter()
    ac = JsbsimAircraft(1.0 / 100.0)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    ac.reset(sc.lat_deg, sc.lon_deg, 100.0, 0.0, 17.0)
    trim_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim = Simulation(sc)
    simulation_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory(prefix="minave-bench-sitl-") as folder:
        from sitl.runners.orchestrate import free_udp_port

        t0 = time.perf_counter()
        proc = bare_daemon(Path(folder), free_udp_port())
        daemon_start_s = time.perf_counter() - t0
        stop_process(proc, timeout_s=10)
    steps = int(sim_seconds / ac.dt_s)
    t0 = time.perf_counter()
    ac.step(steps)
    bare = sim_seconds / (time.perf_counter() - t0)

    frames = int(sim_seconds * sim.frame_hz)
    t0 = time.perf_counter()
    for _ in range(frames):
        sim.sensor_payload()
        sim.advance()
    inproc = sim_seconds / (time.perf_counter() - t0)

    udp, stats = _udp_x_realtime(sc, sim_seconds, LOCKSTEP_SPIN_S)
    blocking, _ = _udp_x_realtime(sc, sim_seconds, 0.0)
    return {
        "jsbsim_load_s": round(load_s, 3),
        "trim_s": round(trim_s, 3),
        "simulation_start_s": round(simulation_s, 3),
        "daemon_start_s": round(daemon_start_s, 3),
        "sim_seconds": sim_seconds,
        "physics_hz": round(1.0 / ac.dt_s, 1),
        "frame_hz": sim.frame_hz,
        "bare_x_realtime": round(bare, 1),
        "inproc_x_realtime": round(inproc, 1),
        "udp_x_realtime": round(udp, 1),
        "udp_spin_us": round(LOCKSTEP_SPIN_S * 1e6),
        "udp_blocking_x_realtime": round(blocking, 1),
        "udp_lost_frames": stats.lost_frames,
        "udp_timeouts": stats.timeouts,
    }


class _FrameFeeder:
    """A board whose bus is a list of recorded sensor frames (no sockets), for the loop bench."""

    def __init__(self, frames: list[bytes], frame_us: int) -> None:
        from hal.mnav import MnavBackend

        class Clock:
            t_us = 0

            def now_us(self) -> int:
                return self.t_us

        self.clock = Clock()
        self.backend = MnavBackend(self.clock)
        self.frames, self.frame_us, self.index = frames, frame_us, 0

    def board(self):
        from hal.contracts import Board

        b = self.backend
        return Board("bench", self.clock, b.imu, b.gnss, b.baro, b.airspeed, b, b.rc)

    def next_frame(self) -> None:
        self.clock.t_us += self.frame_us
        self.backend.ingest(self.frames[self.index % len(self.frames)], self.clock.t_us)
        self.index += 1


def _busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    x = 0
    while time.perf_counter() < end:
        x += 1


def _recorded_frames(n: int) -> list[bytes]:
    from sitl.sim.simulator import Simulation

    sim = Simulation(load_scenario("paper_sinusoid"))
    frames = []
    for _ in range(n):
        frames.append(sim.sensor_payload())
        sim.advance()
    return frames


def bench_loop(realtime_s: float = 30.0, load_other_core: bool = True, cycles: int = 20_000) -> dict:
    from autopilot.daemon import Daemon

    frames = _recorded_frames(3000)
    feeder = _FrameFeeder(frames, 10_000)
    cfg = {
        "vehicle": {"initial_mode": "AUTO", "auto_arm": True},
        "path": {"type": "sinusoid", "amplitude_m": 100.0, "wavelength_m": 1200.0, "length_m": 48000.0},
        "link": {"urls": ["udpout:127.0.0.1:9"]},
    }
    daemon = Daemon(cfg, feeder.board())
    v, adapter = daemon.vehicle, daemon.adapter
    v.on_event = None  # the recording repeats; its wrap-around jumps would fill the console
    for _ in range(200):  # initialise: home, attitude, mode
        feeder.next_frame()
        daemon.scheduler.run_due(feeder.clock.now_us())
    costs = []
    for _ in range(cycles):
        t0 = time.perf_counter()
        feeder.next_frame()
        now = feeder.clock.now_us()
        v.estimate(now)
        v.navigate(now)
        v.control(now)
        feeder.backend.servo_packet()
        adapter.service(now)
        costs.append((time.perf_counter() - t0) * 1e6)
    costs.sort()
    result = {
        "cycle_us_median": round(statistics.median(costs), 1),
        "cycle_us_p99": round(costs[int(0.99 * len(costs))], 1),
        "cycles": cycles,
    }

    loader = None
    if load_other_core:
        loader = mp.get_context("spawn").Process(target=_busy, args=(3 * realtime_s + 15,), daemon=True)
        loader.start()
    try:
        periods, cycle_s = _realtime_run(daemon, feeder, realtime_s)
        adapter.close()
        daemon.io.close()
        io_load = _io_load_run(frames, realtime_s)
    finally:
        if loader is not None:
            loader.terminate()
    period = 0.01
    devs = sorted(abs(p - period) * 1e3 for p in periods[1:])
    result.update(
        {
            "realtime_s": realtime_s,
            "other_core_loaded": load_other_core,
            "rate_hz": round(len(periods) / realtime_s, 2),
            "period_dev_ms_p99": round(devs[int(0.99 * len(devs))], 3),
            "period_dev_ms_max": round(devs[-1], 3),
            "overruns": daemon.scheduler.overruns,  # task-budget misses, as metrics.json counts them
            "cycles_over_period": sum(c > period for c in cycle_s),  # cycles whose work took longer than 10 ms
        }
        | io_load
    )
    return result


def _realtime_run(daemon: Any, feeder: _FrameFeeder, realtime_s: float) -> tuple[list[float], list[float]]:
    """The daemon's cycle at 100 Hz on absolute deadlines: the periods and each cycle's work (s)."""
    period = 0.01
    deadline = time.monotonic() + period
    periods, cycle_s = [], []
    last = time.monotonic()
    end = last + realtime_s
    while last < end:
        remaining = deadline - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)
        now = time.monotonic()
        periods.append(now - last)
        last = now
        t0 = time.perf_counter()
        feeder.next_frame()
        daemon.scheduler.run_due(feeder.clock.now_us())
        cycle_s.append(time.perf_counter() - t0)
        deadline += period
        if deadline < now:
            deadline = now + period
    return periods, cycle_s


IO_LOAD_FILE_BYTES = 100_000_000
IO_LOAD_PARAM_SETS_PER_S = 50


def _io_ground_station(port: int, seconds: float, out: Any) -> None:
    """Over UDP: one FTP CRC32 of /big.bin after another, and a burst of
    IO_LOAD_PARAM_SETS_PER_S PARAM_SETs every second, for ``seconds``. At the default
    priority, not GCS_NICENESS: the loop it loads runs on SCHED_FIFO, and a ground station
    starved on this machine's two cores would ask for a CRC every few seconds only."""
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as m

    from autopilot.link.ftp import Frame, Op, decode, encode

    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    crc_s: list[float] = []
    naks: list[int] = []  # the error byte of each NAK
    lost = sets = seq = asks = 0
    start = time.monotonic()
    next_sets = start
    asked = None
    while time.monotonic() - start < seconds:
        now = time.monotonic()
        if asked is None:
            seq += 2
            name = b"/big.bin"
            payload = encode(Frame(seq, 0, Op.CALC_FILE_CRC32, len(name), 0, 0, 0, name))
            conn.mav.file_transfer_protocol_send(0, 1, 1, payload)
            asked = now
            asks += 1
        if now >= next_sets:
            conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            for i in range(IO_LOAD_PARAM_SETS_PER_S):
                conn.mav.param_set_send(1, 1, b"LYA_K_S", 1.0 + (sets + i) % 64 / 64, m.MAV_PARAM_TYPE_REAL32)
            sets += IO_LOAD_PARAM_SETS_PER_S
            next_sets += 1.0
        msg = conn.recv_match(type="FILE_TRANSFER_PROTOCOL", blocking=True, timeout=0.05)
        if msg is not None and asked is not None:
            reply = decode(bytes(msg.payload))
            if reply.seq == seq + 1 and reply.req_opcode == Op.CALC_FILE_CRC32:
                if reply.opcode == Op.ACK and len(reply.data) == 4:
                    crc_s.append(time.monotonic() - asked)
                else:
                    naks.append(reply.data[0] if reply.data else -1)
                asked = None
        elif asked is not None and now - asked > 10.0:
            lost += 1  # ask again
            asked = None
    conn.close()
    out.put(
        {
            "crcs": len(crc_s),
            "crc_s_median": statistics.median(crc_s) if crc_s else None,
            "naks": naks,
            "lost": lost,
            "asks": asks,
            "sets": sets,
        }
    )


def _board_fifo_priority() -> int:
    from minave_data import BOARD_CONFIG, data_path

    from autopilot.daemon import load_config

    return load_config(data_path(BOARD_CONFIG)).scheduler.fifo_priority or 1


def _board_scheduling(priority: int) -> bool:
    """This thread on SCHED_FIFO at the board's priority, as the daemon runs there (what it
    starts, on the default scheduler); False when refused."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
    except (PermissionError, OSError):
        return False
    return True


def _io_load_run(frames: list[bytes], realtime_s: float) -> dict:
    """The real-time run on the board's scheduling, first with no ground station, then with one
    doing disk work through the daemon: an FTP CRC32 of a 100 MB file (sparse: what one
    WriteFile at an offset makes) kept going, and 50 PARAM_SETs a second, each a save of the
    parameter file."""
    from autopilot.daemon import Daemon
    from sitl.runners.orchestrate import free_udp_port

    folder = Path(tempfile.mkdtemp(prefix="minave-ioload-"))
    priority, fifo = _board_fifo_priority(), False
    try:
        with open(folder / "big.bin", "wb") as f:
            f.truncate(IO_LOAD_FILE_BYTES)
        port = free_udp_port()
        feeder = _FrameFeeder(frames, 10_000)
        cfg = {
            "vehicle": {"initial_mode": "AUTO", "auto_arm": True},
            "path": {"type": "sinusoid", "amplitude_m": 100.0, "wavelength_m": 1200.0, "length_m": 48000.0},
            "link": {"urls": [f"udpin:127.0.0.1:{port}"], "ftp_root": str(folder)},
            "params": {"file": str(folder / "minave.param")},
        }
        daemon = Daemon(cfg, feeder.board())
        daemon.vehicle.on_event = None
        for _ in range(200):
            feeder.next_frame()
            daemon.scheduler.run_due(feeder.clock.now_us())
        fifo = _board_scheduling(priority)
        daemon.io.start()  # as the daemon's loop does once on its priority: the worker goes below
        quiet_periods, quiet_cycles = _realtime_run(daemon, feeder, realtime_s)
        ctx = mp.get_context("spawn")
        out = ctx.Queue()
        gcs = ctx.Process(target=_io_ground_station, args=(port, realtime_s, out), daemon=True)
        gcs.start()
        periods, cycle_s = _realtime_run(daemon, feeder, realtime_s + 2.0)  # the ground station starts
        gcs_report = out.get(timeout=30)
        gcs.join(timeout=10)
        ftp = daemon.adapter.core.ftp
        daemon.adapter.close()
        daemon.io.close()
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        shutil.rmtree(folder, ignore_errors=True)

    def p99_ms(values: list[float]) -> float:
        devs = sorted(abs(p - 0.01) * 1e3 for p in values[1:])
        return round(devs[int(0.99 * len(devs))], 3)

    def max_ms(values: list[float]) -> float:
        return round(max(abs(p - 0.01) for p in values[1:]) * 1e3, 3)

    return {
        "io_sched_fifo": fifo,
        "io_quiet_period_dev_ms_p99": p99_ms(quiet_periods),
        "io_quiet_period_dev_ms_max": max_ms(quiet_periods),
        "io_quiet_cycle_ms_max": round(max(quiet_cycles) * 1e3, 3),
        "io_load_period_dev_ms_p99": p99_ms(periods),
        "io_load_period_dev_ms_max": max_ms(periods),
        "io_load_cycle_ms_max": round(max(cycle_s) * 1e3, 3),
        "io_load_crc100mb_done": gcs_report["crcs"],
        "io_load_crc100mb_s_median": round(gcs_report["crc_s_median"], 3) if gcs_report["crc_s_median"] else None,
        "io_load_ftp_naks": gcs_report["naks"],  # their error bytes
        "io_load_ftp_lost": gcs_report["lost"],  # no reply within 10 s
        "io_load_ftp_asked": gcs_report["asks"],
        "io_load_ftp_received": ftp.requests,  # by the daemon
        "io_load_ftp_dropped": ftp.dropped,
        "io_load_param_sets": gcs_report["sets"],
        "io_load_param_files_written": daemon.io.written,
        "io_load_param_saves_coalesced": daemon.io.coalesced,
    }


LINK_TARGETS = {
    "connect_s": 2.0,
    "param_ftp_s": 0.5,
    "param_list_s": 1.0,
    "mission100_upload_s": 2.0,
    "log_ftp_mbps": 1.0,
    "period_dev_ms_p99": 1.0,
}
LOG_BYTES = 5_000_000


def _ground_station(work: Callable[[Any, Path], dict], url: str, folder: Path, niceness: int, out: Any) -> None:
    """The bench's ground station, in its own process at ``niceness``."""
    from sitl.runners.gcs_replay import UdpPeer

    os.nice(niceness)
    peer = UdpPeer(url)
    peer.conn.wait_heartbeat(timeout=20)
    time.sleep(1.0)  # the aircraft has a home
    out.put(work(peer, folder))
    peer.close()


def _link_session(work: Callable[[Any, Path], dict], gcs_niceness: int) -> tuple[dict, dict]:
    """Fly quick_line in real time with a ground station on UDP; ``work(peer, folder)`` runs
    against it in a process of its own at ``gcs_niceness``; returns what it measured and the
    daemon's own report (loop period...)."""
    import subprocess

    from sitl.runners.orchestrate import daemon_config, free_udp_port, state_file_for

    folder = Path(tempfile.mkdtemp(prefix="minave-link-"))
    sc = load_scenario("quick_line")
    gcs_port, bus_port = free_udp_port(), free_udp_port()
    (folder / "daemon.toml").write_text(
        daemon_config(sc, "lyapunov", folder, bus_port, f"udpout:127.0.0.1:{gcs_port}", False, False).to_toml()
    )
    env = daemon_env()
    daemon, _ = start_process(daemon_command(folder / "daemon.toml"), env=env)
    sim = subprocess.Popen(simulator_command(sc.source, bus_port, folder, 120.0), stdout=subprocess.DEVNULL, env=env)
    try:
        ctx = mp.get_context("spawn")
        out = ctx.Queue()
        gcs = ctx.Process(target=_ground_station, args=(work, f"udpin:127.0.0.1:{gcs_port}", folder, gcs_niceness, out))
        gcs.start()
        measured = out.get(timeout=120)
        gcs.join(timeout=10)
        stop_process(daemon, timeout_s=20)
        report = json.loads((folder / "daemon.json").read_text())
    finally:
        stop_process(sim)
        stop_process(daemon)
        state_file_for(folder, bus_port).unlink(missing_ok=True)
    return measured, report


def _link_work(peer: Any, folder: Path) -> dict:
    from pymavlink.dialects.v20 import ardupilotmega as m

    from sitl.runners.gcs_replay import ftp_read, qgc_connect

    conn = peer.conn
    replay = qgc_connect(peer)
    connect_steps = [step for step in replay.steps if step.name != "streams"]
    time.sleep(0.5)
    t0 = time.perf_counter()
    conn.mav.param_request_list_send(1, 1)
    names, count = set(), None
    while count is None or len(names) < count:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        if msg is None:
            break
        names.add(msg.param_id)
        count = msg.param_count
    param_s = time.perf_counter() - t0
    pos = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
    t0 = time.perf_counter()
    n = 100
    conn.mav.mission_count_send(1, 1, n, 0)
    ack = None
    while True:
        msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=5)
        if msg is None or msg.get_type() == "MISSION_ACK":
            ack = msg
            break
        seq = msg.seq
        lat = pos.lat + int(3000 * math.cos(seq * 0.7))
        lon = pos.lon + int(3000 * math.sin(seq * 0.7)) + seq * 2000
        conn.mav.mission_item_int_send(
            1, 1, seq, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, lat, lon, 100.0
        )
    mission_s = time.perf_counter() - t0
    payload = os.urandom(LOG_BYTES)
    (folder / "bench-5MB.bin").write_bytes(payload)
    t0 = time.perf_counter()
    data, _, _ = ftp_read(peer, "/bench-5MB.bin", seq=100)
    log_s = time.perf_counter() - t0
    return {
        "connect_s": round(sum(step.seconds for step in connect_steps), 3),
        "connect_retries": sum(step.tries - 1 for step in connect_steps),
        "param_ftp_s": round(next(step.seconds for step in replay.steps if step.name == "parameters"), 3),
        "param_count": count,
        "params_received": len(names),
        "param_list_s": round(param_s, 3),
        "mission100_upload_s": round(mission_s, 3),
        "mission100_result": ack.type if ack is not None else "no ACK",
        "log_ftp_bytes": len(data or b""),
        "log_ftp_intact": data == payload,
        "log_ftp_s": round(log_s, 3),
        "log_ftp_mbps": round(LOG_BYTES / 1e6 / log_s, 3),
    }


def _idle_work(peer: Any, folder: Path) -> dict:
    time.sleep(6.0)  # about as long as _link_work
    return {}


# The bench's ground station stands for one on another computer (the laptop at the end of
# the XBee link): at nice 19 it does not take the daemon's cores on this 2-core machine. The
# same session with it at nice 0 is reported too.
GCS_NICENESS = 19


def bench_link() -> dict:
    """The link as ground stations meet it, against the daemon flying SITL in real time:
    QGroundControl's connect sequence (heartbeat to the last of the mission, fence and rally
    lists), the parameter file over FTP, the PARAM_REQUEST_LIST, a 100-item mission upload, a
    5 MB log over FTP (MB = 10^6 bytes), and the daemon's loop period over that session;
    then the same session with the ground station at the daemon's priority, and one with
    no ground-station work, so the loop period can be read against this machine's jitter."""
    result, report = _link_session(_link_work, GCS_NICENESS)
    _, same_priority = _link_session(_link_work, 0)
    _, idle = _link_session(_idle_work, GCS_NICENESS)
    result.update(
        {
            "period_dev_ms_p99": report.get("period_dev_ms_p99"),
            "period_dev_ms_max": report.get("period_dev_ms_max"),
            "loop_rate_hz": report.get("loop_rate_hz"),
            "period_dev_ms_p99_gcs_same_priority": same_priority.get("period_dev_ms_p99"),
            "period_dev_ms_p99_no_gcs_work": idle.get("period_dev_ms_p99"),
        }
    )
    result["targets_met"] = all(
        (result[k] >= v if k.endswith("_mbps") else result[k] <= v) for k, v in LINK_TARGETS.items()
    )
    return result


LOGDOWNLOAD_TARGETS = {"log_download_kbps": 200.0, "period_dev_ms_p99": 1.0}
LOGDOWNLOAD_BYTES = 3_000_017  # kB = 1000 bytes; not a whole number of LOG_DATA packets


def _logdownload_work(peer: Any, folder: Path) -> dict:
    from autopilot.link.log_client import log_download, log_list

    payload = os.urandom(LOGDOWNLOAD_BYTES)
    (folder / "00009999.BIN").write_bytes(payload)  # the newest log, beside any the daemon writes
    entry = next(e for e in log_list(peer) if e.size == LOGDOWNLOAD_BYTES)
    t0 = time.perf_counter()
    data, retries = log_download(peer, entry)
    seconds = time.perf_counter() - t0
    return {
        "log_download_bytes": len(data),
        "log_download_intact": data == payload,
        "log_download_s": round(seconds, 3),
        "log_download_kbps": round(LOGDOWNLOAD_BYTES / 1e3 / seconds, 1),
        "log_download_ranges_asked_again": retries,
    }


def bench_logdownload() -> dict:
    """A 3 MB log over the MAVLink log protocol (LOG_REQUEST_DATA / LOG_DATA, the ground
    stations' log pages) from the daemon flying SITL in real time, on loopback UDP, and the
    daemon's loop period over that session; then the same session with no download, so the
    loop period can be read against this machine's jitter."""
    result, report = _link_session(_logdownload_work, GCS_NICENESS)
    _, idle = _link_session(_idle_work, GCS_NICENESS)
    result.update(
        {
            "period_dev_ms_p99": report.get("period_dev_ms_p99"),
            "period_dev_ms_max": report.get("period_dev_ms_max"),
            "loop_rate_hz": report.get("loop_rate_hz"),
            "period_dev_ms_p99_no_download": idle.get("period_dev_ms_p99"),
        }
    )
    result["targets_met"] = result["log_download_intact"] and all(
        (result[k] >= v if k.endswith("_kbps") else result[k] <= v) for k, v in LOGDOWNLOAD_TARGETS.items()
    )
    return result


def bench_airframe() -> dict:
    from sitl.sim.airframe_checks import airframe_report

    return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in airframe_report().items()}


def bare_daemon(folder: Path, gcs_port: int, param_file: Path | None = None, tlog: bool = False):
    """The daemon in real time with no simulator: it serves MAVLink while it initialises.
    Its report lands in ``folder/log/daemon.json``, its tlog (when asked) in ``folder/bare.tlog``."""

    from sitl.runners.orchestrate import free_udp_port

    folder.mkdir(parents=True, exist_ok=True)
    from autopilot.config import DaemonConfig, LinkConfig, LogConfig, ParamsConfig

    cfg = folder / "bare.toml"
    config = DaemonConfig(
        board={"type": "sitl-udp", "listen": f"127.0.0.1:{free_udp_port()}", "lockstep": False},
        link=LinkConfig(urls=(f"udpin:127.0.0.1:{gcs_port}",), tlog=str(folder / "bare.tlog") if tlog else None),
        params=ParamsConfig(file=str(param_file) if param_file else None),
        log=LogConfig(dir=str(folder / "log")),
    )
    cfg.write_text(config.to_toml())
    proc, _ = start_process(daemon_command(cfg))
    return proc


def bench_flood(seconds: float = 15.0, rate: float = 10_000.0) -> dict:
    """Loop period p99 of the real-time daemon, quiet and under a MAVLink flood."""
    import json
    import subprocess

    from sitl.runners.orchestrate import free_udp_port

    result = {}
    for label in ("quiet", "flood"):
        folder = Path(tempfile.mkdtemp(prefix=f"minave-{label}-"))
        port = free_udp_port()
        proc = bare_daemon(folder, port)
        if label == "flood":
            out = subprocess.run(
                flood_command(port, seconds, rate, proc.pid),
                capture_output=True,
                text=True,
            ).stdout
            rss = [int(line.split()[1]) for line in out.splitlines() if line.startswith("rss_kb")]
            result["flood_sent"] = int(out.split("sent ")[1].split()[0])
            result["rss_growth_kb"] = max(rss) - min(rss) if rss else None
        else:
            time.sleep(seconds)
        stop_process(proc, timeout_s=10)
        report = json.loads((folder / "log" / "daemon.json").read_text())
        result[f"{label}_period_dev_ms_p99"] = report["period_dev_ms_p99"]
        result[f"{label}_loop_rate_hz"] = report["loop_rate_hz"]
        if label == "flood":
            result["flood_rejected"] = report["link_rejected"]
    result["p99_increase_pct"] = round(
        100.0 * (result["flood_period_dev_ms_p99"] / max(result["quiet_period_dev_ms_p99"], 1e-6) - 1.0), 1
    )
    return result


def bench_durability(trials: int = 100, sets_per_trial: int = 2000) -> dict:
    """kill -9 the daemon while it is writing its parameter file; the file must parse and hold
    the old or a new value. Each trial has its own folder: a first PARAM_SET is written and
    seen on disk (the old file), then PARAM_SETs stream until a write is caught in progress
    (the atomic writer's temporary file exists) and the daemon is killed at that moment.
    ``killed_mid_write`` counts the trials that caught one (the others ran out of sets and
    were killed anyway); ``files_missing`` counts trials whose completed first write was gone."""
    import random
    import signal

    from pymavlink import mavutil

    from autopilot.params import ParamError
    from autopilot.vehicle import all_params
    from sitl.runners.orchestrate import free_udp_port

    rng = random.Random(1)
    corrupt = missing = mid_write = 0
    root = Path(tempfile.mkdtemp(prefix="minave-durability-"))
    try:
        for trial in range(trials):
            folder = root / f"trial{trial:03d}"
            folder.mkdir()
            param_file = folder / "minave.param"
            port = free_udp_port()
            proc = bare_daemon(folder, port, param_file)
            conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
            allowed = {"LYA_K_S": {1.25}}
            conn.mav.param_set_send(1, 1, b"LYA_K_S", 1.25, 9)
            for _ in range(500):  # the first write completes: the old file
                if param_file.exists():
                    break
                time.sleep(0.01)
                conn.mav.param_set_send(1, 1, b"LYA_K_S", 1.25, 9)
            caught = False
            for _ in range(sets_per_trial):
                k_s = 1.0 + 0.001 * rng.randrange(4000)
                allowed["LYA_K_S"].add(k_s)
                conn.mav.param_set_send(1, 1, b"LYA_K_S", k_s, 9)
                if any(folder.glob(".minave.param.*")):
                    caught = True
                    break
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            conn.close()
            mid_write += caught
            if not param_file.exists():
                missing += 1
                continue
            reg = all_params()
            try:
                reg.load_file(param_file)
            except (ParamError, ValueError):
                corrupt += 1
                continue
            if not any(abs(reg["LYA_K_S"] - v) <= 1e-6 * max(1.0, v) for v in allowed["LYA_K_S"]):
                corrupt += 1
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return {"trials": trials, "killed_mid_write": mid_write, "corrupt_files": corrupt, "files_missing": missing}


LOG_BENCH_FLIGHT_S = 300.0
LOG_BENCH_CYCLES = 30_000  # 300 s at 100 Hz
LOG_TASKS = ("binlog", "binlog_slow")


def _logging_daemon(folder: Path, frames: list[bytes], logging: bool):
    from autopilot.daemon import Daemon

    feeder = _FrameFeeder(frames, 10_000)
    cfg = {
        "vehicle": {"initial_mode": "AUTO", "auto_arm": True},
        "path": {"type": "sinusoid", "amplitude_m": 100.0, "wavelength_m": 1200.0, "length_m": 48000.0},
        "link": {"urls": []},
        "log": {"dir": str(folder)},
    }
    daemon = Daemon(cfg, feeder.board())
    daemon.vehicle.on_event = None  # the recording repeats; its wrap-around jumps would fill the console
    if not logging:
        daemon.scheduler.tasks = [t for t in daemon.scheduler.tasks if t.name not in LOG_TASKS]
    daemon.io.start()
    return daemon, feeder


def _percentiles(values: list[float]) -> tuple[float, float]:
    ordered = sorted(values)
    return statistics.median(ordered), ordered[int(0.99 * len(ordered))]


def bench_logging(cycles: int = LOG_BENCH_CYCLES, flight_s: float = LOG_BENCH_FLIGHT_S) -> dict:
    """``minave bench logging``: what the DataFlash log costs the loop, and what it writes.

    Two daemons in one process on the same recorded sensor frames (``_FrameFeeder``), one
    logging and one without its log tasks, run cycle by cycle in turn, so both see the same
    machine at the same moments: ``log_cost_us_median`` and ``log_cost_us_p99`` are the
    differences of their cycle costs (a whole ``run_due``, the IO worker's writing on the other
    thread included); ``log_task_us_*`` the log tasks' own time in each cycle. Then a lockstep
    SITL flight of ``flight_s`` gives ``records_dropped`` and ``bytes_per_s`` of the default log.
    """
    from sitl.runners.orchestrate import run_sitl
    from sitl.runners.report import newest_log

    frames = _recorded_frames(3000)
    root = Path(tempfile.mkdtemp(prefix="minave-bench-logging-"))
    pair = {label: _logging_daemon(root / label, frames, label == "with") for label in ("with", "without")}
    costs: dict[str, list[float]] = {"with": [], "without": []}
    for _ in range(200):  # initialise: home, attitude, mode, arming
        for daemon, feeder in pair.values():
            feeder.next_frame()
            daemon.scheduler.run_due(feeder.clock.now_us())
    spent = [0.0]  # the log tasks' own time in the current cycle

    def timed(run):
        def wrapped(now_us: int) -> None:
            t0 = time.perf_counter()
            run(now_us)
            spent[0] += (time.perf_counter() - t0) * 1e6

        return wrapped

    for task in pair["with"][0].scheduler.tasks:
        if task.name in LOG_TASKS:
            task.run = timed(task.run)
    task_costs = []
    for _ in range(cycles):
        spent[0] = 0.0
        for label, (daemon, feeder) in pair.items():
            feeder.next_frame()
            now = feeder.clock.now_us()
            t0 = time.perf_counter()
            daemon.scheduler.run_due(now)
            costs[label].append((time.perf_counter() - t0) * 1e6)
        task_costs.append(spent[0])
    with_med, with_p99 = _percentiles(costs["with"])
    without_med, without_p99 = _percentiles(costs["without"])
    task_med, task_p99 = _percentiles(task_costs)
    logged = pair["with"][0].binlog
    assert logged is not None
    result = {
        "log_cost_us_median": round(with_med - without_med, 1),
        "log_cost_us_p99": round(with_p99 - without_p99, 1),
        "cycle_us_median_with_log": round(with_med, 1),
        "cycle_us_median_without_log": round(without_med, 1),
        "cycle_us_p99_with_log": round(with_p99, 1),
        "cycle_us_p99_without_log": round(without_p99, 1),
        "log_task_us_median": round(task_med, 1),
        "log_task_us_p99": round(task_p99, 1),
        "log_task_us_max": round(max(task_costs), 1),
        "cycles": cycles,
        "in_process_records_dropped": logged.records_dropped,
    }
    for daemon, _ in pair.values():
        daemon.finish()

    out = root / "flight"
    metrics = run_sitl("paper_sinusoid", lockstep=True, out=out, gcs=None, progress=False, report=False,
                       duration_s=flight_s)  # fmt: skip
    report = json.loads((out / "daemon.json").read_text())
    log = newest_log(out / "logs")
    size = log.stat().st_size if log else 0
    result |= {
        "flight_s": metrics["sim_time_s"],
        "records_dropped": report["io"]["bin_records_dropped"],
        "bytes_per_s": round(size / metrics["sim_time_s"]),
        "log_bytes": size,
    }
    return result
