"""``minave sitl`` and ``minave compare``: the simulator and the real daemon as two processes.

Theory of operation
-------------------
The orchestrator writes the daemon's config (the scenario's path and origin, the law, the
MAVLink endpoint, tlog and onboard-log paths), picks a free UDP port for the bus, starts
``minave fly --board sitl-udp`` and waits for its "ready" line, then starts the simulator
process pointed at it. While they fly it prints the simulator's progress (sim time,
altitude, airspeed, cross-track). The daemon is supervised as the shipped systemd unit
runs it on the board (``config/systemd/minave.service``: Restart=always after RestartSec): a
daemon that exits mid-flight for any reason (a crash, kill -9, a clean exit after SIGINT) is
started again with the same configuration, said in one line and counted
(``daemon_restarts``), and resumes the flight from its restart state file; only the exit that
follows the simulator's end of the run (the daemon says so) and the orchestrator's own stop
are not restarted. At the end, or on Ctrl-C
or an error, both processes are terminated (SIGTERM, then SIGKILL after 5 s) so no process
or port is left behind. Then it computes metrics.json from the truth log and draws the report.
A scenario's ``[[mission.item]]`` is written where the daemon reads its mission at boot; the
simulator hears the daemon's MAVLink on a link of its own (``sitl.sim.vehicle_watch``), so a
launcher fires after the arming it reports and a flight ends once it reports itself disarmed
on the ground (a ground start's metrics: ``sitl.runners.landing``).
"""

from __future__ import annotations

import bisect
import csv
import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from minave_data import SYSTEMD_UNIT, data_path

from autopilot.config import DaemonConfig, LinkConfig, LogConfig, ParamsConfig, PathOrigin, VehicleConfig
from autopilot.daemon import RUN_ENDED
from autopilot.estimation.geodesy import LocalFrame
from autopilot.guidance import LAWS
from autopilot.guidance.common import GRAVITY_MPS2
from autopilot.guidance.dubins import join_lower_bound
from autopilot.guidance.paths import Path as GuidancePath
from autopilot.guidance.paths import path_from_spec
from autopilot.vehicle.modes import Mode
from hal.udp import LOCKSTEP_SPIN_S
from sitl.runners.landing import flight_cycle_metrics
from sitl.runners.launch import (
    ProcessStartError,
    daemon_command,
    daemon_env,
    simulator_command,
    start_process,
    stop_process,
)
from sitl.runners.tracking import cross_track, track_figures
from sitl.sim.faults import INJECTORS, FaultKind
from sitl.sim.path_distance import particle_end_s
from sitl.sim.scenario import Scenario, ScenarioError, load_scenario, mission_items

__all__ = ["run_sitl", "run_sitl_command", "run_compare", "compute_metrics", "free_udp_port", "free_tcp_port"]

# The MNAV's (ugear's) two-position CH5 switch, as config/minave1.toml sets it: low selects the
# autopilot (the simulator's receiver sends it low), high gives the pilot MANUAL.
MODE_SWITCH_PARAMS = {"FLTMODE_CH": 5, "FLTMODE1": 10, "FLTMODE6": 0}
MISSION_FILE = "mission.waypoints"
FENCE_FILE = "fence.waypoints"
RALLY_FILE = "rally.waypoints"
REPORT_DIR = "report"  # the report's figures, in the flight's folder (sitl.runners.report)
RUNTIME_DIR = Path("/dev/shm")  # tmpfs, as /run/minave on the board: a state write costs ~10 us, not ~300


def state_file_for(out: Path, bus_port: int) -> Path:
    """Where the daemon of one run keeps its restart state: tmpfs when there is one."""
    folder = RUNTIME_DIR if RUNTIME_DIR.is_dir() and os.access(RUNTIME_DIR, os.W_OK) else out
    return folder / f"minave-sitl-{bus_port}-state.json"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def daemon_config(
    sc: Scenario,
    law: str,
    out: Path,
    bus_port: int,
    gcs: str | None,
    truth: bool,
    lockstep: bool,
    spin_us: int = 0,
    overrides: dict[str, float] | None = None,
    extra_urls: tuple[str, ...] = (),
    compass: bool = True,
) -> DaemonConfig:
    """The daemon's configuration for one SITL flight of ``sc`` (``compass`` False: the MNAV's
    magnetometer is dropped, so the estimator flies the MINAVE I's compass-free sensor set)."""
    params = {
        "NAV_LAW": LAWS[law].code,
        "ALT_HOLD_RTL": -1.0,
        "TRIM_ARSPD": float(sc.airspeed_mps),
        "BATT_MONITOR": 4,  # the simulator's battery, through its power module
        "BATT_CAPACITY": round(sc.battery_capacity_mah),
        **MODE_SWITCH_PARAMS,
        **sc.params,
        **(overrides or {}),
    }
    return DaemonConfig(
        board={
            "type": "sitl-udp",
            "listen": f"127.0.0.1:{bus_port}",
            "lockstep": lockstep,
            "spin_us": spin_us,
            "magnetometer": compass,
        },
        link=LinkConfig(urls=((gcs,) if gcs else ()) + extra_urls, tlog=str(out / "flight.tlog"), ftp_root=str(out)),
        params=ParamsConfig(set=params),
        vehicle=VehicleConfig(
            initial_mode="AUTO",
            auto_arm=True,
            truth=truth,
            state_file=str(state_file_for(out, bus_port)),
            mission_file=str(out / MISSION_FILE),
            fence_file=str(out / FENCE_FILE),
            rally_file=str(out / RALLY_FILE),
        ),
        path=dict(sc.path),
        path_origin=PathOrigin(sc.lat_deg, sc.lon_deg),
        log=LogConfig(dir=str(out)),
    )


UNIT_FILE = data_path(SYSTEMD_UNIT)


def unit_restart_delay_s(unit: Path = UNIT_FILE) -> float:
    """RestartSec of the shipped unit (systemd's default 100 ms when it says nothing)."""
    delay = 0.1
    if unit.exists():
        for line in unit.read_text().splitlines():
            key, _, value = line.partition("=")
            if key.strip() == "RestartSec":
                value = value.strip()
                delay = float(value[:-2]) / 1000.0 if value.endswith("ms") else float(value.rstrip("s"))
    return delay


class DaemonSupervisor:
    """Starts the daemon, waits for its "ready" line, and restarts it after RestartSec whenever
    it exits (as Restart=always) until ``stop``, or until the daemon says the board ended the
    run. Each start writes the daemon's pid to ``out/daemon.pid``; ``restarts`` counts the
    restarts begun."""

    def __init__(self, cmd: list[str], env: dict, out: Path, echo: bool) -> None:
        self.cmd, self.env, self.out, self.echo = cmd, env, out, echo
        self.restart_delay_s = unit_restart_delay_s()
        self.restarts = 0
        self.proc: subprocess.Popen | None = None
        self.console: DaemonConsole | None = None
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def mode(self) -> str:
        return self.console.mode if self.console else "-"

    @property
    def state(self) -> str:
        """What the progress line shows of the daemon: up, restarting (after an exit), stopped."""
        if self.proc is not None and self.proc.poll() is None:
            return "up" if not self.restarts else f"up (restarted {self.restarts}x)"
        return "stopped" if self._stopping.is_set() else "restarting"

    def start(self) -> str:
        """The daemon's ready line, once it has printed it."""
        line = self._launch()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return line

    def _launch(self) -> str:
        # the console reads its output
        proc, line = start_process(self.cmd, env=self.env, drain=False, pid_file=self.out / "daemon.pid")
        self.proc = proc
        mode = self.console.mode if self.console else "-"
        self.console = DaemonConsole(proc.stdout, echo=self.echo)
        self.console.mode = mode
        return line

    def _watch(self) -> None:
        while not self._stopping.is_set():
            proc, console = self.proc, self.console
            assert proc is not None and console is not None
            rc = proc.wait()
            console.join(timeout=CONSOLE_DRAIN_S)  # its last lines: did the board end the run?
            if self._stopping.is_set() or console.run_ended:
                return
            sys.stderr.write(
                f"\rminave sitl: daemon exited ({rc}) mid-flight; restarting in {self.restart_delay_s:g} s"
                " as systemd would\n"
            )
            if not self._restart():
                return

    def _restart(self) -> bool:
        """Start the daemon again after RestartSec, as often as it takes (the unit's
        StartLimitIntervalSec=0), until ``stop``: whether it runs again."""
        while not self._stopping.wait(self.restart_delay_s):
            self.restarts += 1
            try:
                said = self._launch()
            except (ProcessStartError, OSError) as err:
                sys.stderr.write(f"\rminave sitl: restart failed: {err}\n")
                continue
            if self._stopping.is_set():  # stopped while it started: not left behind
                stop_process(self.proc)
                return False
            if self.echo:
                sys.stderr.writelines(f"\r{line:<90}\n" for line in said.splitlines())
            return True
        return False

    def stop_restarting(self) -> None:
        """From now on an exit is the end (Ctrl-C reached the daemon too)."""
        self._stopping.set()

    def stop(self) -> None:
        self._stopping.set()
        stop_process(self.proc)
        if self._thread is not None:
            self._thread.join(timeout=10)
        stop_process(self.proc)

    def wait(self, timeout: float) -> None:
        """Let a daemon that is finishing its flight exit by itself, then stop supervising."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.proc is not None and self.proc.poll() is None:
            time.sleep(0.05)
        self.stop()


CONSOLE_DRAIN_S = 2.0  # an exited daemon's last console lines are read within this


class DaemonConsole:
    """Reads the daemon's console in a thread (so its pipe never fills): keeps the flight mode
    from its "Mode X" events for the progress line and whether the daemon said the board ended
    the run and, with ``echo``, shows the events on their own lines."""

    def __init__(self, stream, echo: bool) -> None:
        self.mode = "-"
        self.run_ended = False
        self._echo = echo
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def join(self, timeout: float) -> None:
        self._thread.join(timeout)

    def _read(self, stream) -> None:
        for line in stream:
            line = line.rstrip()
            _, _, text = line.partition(": Mode ")
            if text:
                self.mode = text.split()[0]
            if line.endswith(RUN_ENDED):
                self.run_ended = True
            if self._echo:
                sys.stderr.write(f"\r{line:<90}\n")


def progress_line(p: dict, mode: str, daemon_state: str) -> str:
    """The flight's progress as the simulator reports it each sim second, with the daemon's
    state and whether it answered the bus in that second (``bus``: up or lost; absent where the
    devices are emulated)."""
    bus = p.get("bus") or "-"
    return (
        f"t={p['t']:7.1f} s  daemon={daemon_state} bus={bus}  mode={mode:<8} alt={p['alt']:6.1f} m  "
        f"airspeed={p['v']:5.2f} m/s  xtrack={p['xtrack']:8.2f} m"
    )


def run_sitl(
    scenario: str | Scenario,
    law: str | None = None,
    lockstep: bool = True,
    speedup: float | None = None,
    seed: int | None = None,
    out: str | Path = "runs/latest",
    gcs: str | tuple[str, ...] | None = "udpout:127.0.0.1:14550",
    truth: bool = False,
    duration_s: float | None = None,
    report: bool = True,
    progress: bool = True,
    overrides: dict[str, Any] | None = None,
    spin_us: int | None = None,
    daemon_prefix: list[str] | None = None,
    daemon_extra_env: dict[str, str] | None = None,
    compass: bool = True,
    board: str = "mnav",
    startup_s: float = 0.0,
    calibrate: bool = False,
    view_url: str | None = None,
    mission: Path | None = None,
    fence: Path | None = None,
    rally: Path | None = None,
) -> dict:
    """Fly one scenario under the real daemon; returns the metrics (also written to out).

    ``startup_s``: how long the command ran before this call (``x_realtime`` in the metrics is
    end to end: sim time over that plus the flight's wall time, the report drawn after not
    included; ``loop_x_realtime`` is the simulator's frame loop alone).
    ``daemon_prefix`` replaces ``[sys.executable]`` in the daemon's command (the ARM check runs
    an armhf Python under qemu-arm-static); ``daemon_extra_env`` adds to its environment.

    ``spin_us``: how long each side of the lockstep bus polls for the other's datagram before
    it blocks (``hal.udp``); by default ``LOCKSTEP_SPIN_S`` in lockstep and 0 otherwise. Runs
    that share the cores with other flights (a campaign) pass 0.

    ``board``: "mnav" flies the MNAV100CA bus (lockstep possible); "linux" the MINAVE I's own
    drivers against emulated devices (``sitl.sim.devices``), in real time: the simulator starts
    first, so the devices answer while the daemon configures them.

    ``gcs``: where the daemon sends MAVLink, one URL or several (a ground station each);
    ``view_url``: where it sends it to the live view as well (a port of the view's own).

    ``calibrate``: before the flight, the board's gyros and level are calibrated on a stand
    (``sitl.runners.stand``) and the flight's daemon loads the parameter file that wrote.

    ``mission`` (with ``fence``, ``rally``): a ground station's plan the daemon flies from its
    home (``sitl.runners.mission_flight``); the metrics report it per item."""
    if board not in ("mnav", "linux"):
        raise ValueError(f"board {board!r} unknown; expected mnav or linux")
    if board == "linux" and (lockstep or speedup not in (None, 1.0)):
        raise ValueError("--board linux flies in real time: its devices cannot be held in lockstep")
    if calibrate and board != "mnav":
        raise ValueError("the stand calibrates the MNAV board; the linux board's devices are not emulated on it")
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    law = law or sc.law
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    outputs = ("stop", "truth.json", "bus.json", "onboard.csv", "daemon.json", "flight.tlog", "metrics.json")
    for stale in (*outputs, MISSION_FILE, FENCE_FILE, RALLY_FILE):  # a folder used again holds this flight's only
        (out / stale).unlink(missing_ok=True)
    for figure in (out / REPORT_DIR).glob("*.png"):
        figure.unlink()
    plan_items = None
    if mission is None and sc.mission_file:  # the scenario's [mission], relative to its file
        here = Path(sc.source).parent
        mission = here / sc.mission_file
        fence = fence or (here / sc.mission_fence if sc.mission_fence else None)
        rally = rally or (here / sc.mission_rally if sc.mission_rally else None)
    if mission is not None:
        from sitl.runners.mission_flight import install_plan, plan_duration_s

        sc, plan_items = install_plan(
            sc, mission, fence, rally, (out / MISSION_FILE, out / FENCE_FILE, out / RALLY_FILE)
        )
        start = "on the ground" if sc.on_ground else f"airborne at {sc.alt_m:g} m (the plan has no takeoff)"
        if duration_s is None:  # time to fly the plan: the run ends at its disarm on the ground anyway
            duration_s = max(sc.duration_s, plan_duration_s(plan_items, {**sc.params, **(overrides or {})}))
        print(f"mission {mission}: {len(plan_items) - 1} items from home {sc.lat_deg:.6f}, {sc.lon_deg:.6f}, {start}")
    elif sc.mission:  # the scenario's [[mission.item]]: the mission the daemon finds on its disk at boot
        from autopilot.mission import write_wpl

        write_wpl(out / MISSION_FILE, mission_items(sc))
    bus_port = free_udp_port()
    # the simulator hears the daemon's MAVLink on a link of its own: the launcher fires after the
    # arming it reports, and the run ends once it reports itself disarmed on the ground
    watch_port = free_udp_port()
    # Faster than real time, the daemon must keep the simulator's clock: paced lockstep.
    paced = not lockstep and speedup not in (None, 1.0)
    if spin_us is None:
        spin_us = round(LOCKSTEP_SPIN_S * 1e6) if lockstep else 0
    # a fault that silences the GCS (gcs_link_loss) is a GCS of its own, silent in the fault's
    # windows (sitl.runners.gcs_fault); every other kind the simulator injects
    gcs_windows = [(f.start_s, f.start_s + f.duration_s) for f in sc.faults if INJECTORS[f.kind].SILENCES_GCS]
    fault_gcs = None
    gcs_urls = tuple(url for url in ((gcs,) if isinstance(gcs, str) else gcs or ()) if url)
    extra_urls: tuple[str, ...] = gcs_urls[1:] + ((view_url,) if view_url else ()) + (f"udpout:127.0.0.1:{watch_port}",)
    if gcs_windows:
        from sitl.runners.gcs_fault import HeartbeatGcs

        fault_port = free_udp_port()
        fault_gcs = HeartbeatGcs(fault_port, gcs_windows)
        extra_urls += (f"udpout:127.0.0.1:{fault_port}",)
    config = daemon_config(
        sc,
        law,
        out,
        bus_port,
        gcs_urls[0] if gcs_urls else None,
        truth,
        lockstep or paced,
        spin_us,
        overrides,
        extra_urls,
        compass,
    )
    env = daemon_env()
    wall0 = time.perf_counter()
    calibration = None
    if calibrate:
        from sitl.runners.stand import CALIBRATION_FILE, calibrate_on_stand

        calibration = calibrate_on_stand(sc, law, out, seed)
        stored = dataclasses.replace(config.params, file=str(out / CALIBRATION_FILE))
        config = dataclasses.replace(config, params=stored)
    sim_cmd = simulator_command(
        sc.source,
        bus_port,
        out,
        duration_s or sc.duration_s,
        seed=seed,
        spin_us=spin_us,
        lockstep=lockstep or paced,
        paced=paced,
        speedup=speedup if paced else (None if lockstep else 1.0),
        truth=truth,
        devices=out / "devices" if board == "linux" else None,
        start_on_stdin=board != "linux",
        watch_port=watch_port,
    )
    # Before the daemon: the linux board's devices must exist when it opens them; the MNAV bus
    # simulator loads and trims while the daemon starts, and flies on the line sent once the
    # daemon listens (0.4 s of start-up no longer waits on the daemon's).
    if board == "linux":
        (out / "devices" / "devices.json").unlink(missing_ok=True)
    sim = subprocess.Popen(
        sim_cmd,
        stdin=None if board == "linux" else subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    daemon: DaemonSupervisor | None = None
    try:  # from here on, whatever fails stops the simulator (and the daemon, once started)
        if board == "linux":
            manifest = out / "devices" / "devices.json"
            deadline = time.monotonic() + 60.0
            while not manifest.exists():
                if sim.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the device simulator did not start: {sim.stderr.read()[-2000:]}")
                time.sleep(0.05)
            config = dataclasses.replace(config, board=json.loads(manifest.read_text()))
        (out / "daemon.toml").write_text(config.to_toml())
        daemon = DaemonSupervisor(
            daemon_command(
                out / "daemon.toml", board="linux" if board == "linux" else "sitl-udp", python=daemon_prefix
            ),
            daemon_env(daemon_extra_env),
            out,
            echo=progress,
        )
        line = daemon.start()
        if progress:
            print(line.strip())
            for url in gcs_urls:
                where = url.split(":", 1)[1]
                print(f"ground station: the daemon sends MAVLink to {where} (mavproxy.py --master=udpin:{where})")
        if sim.stdin is not None:
            try:
                sim.stdin.write("start\n")
                sim.stdin.close()
            except BrokenPipeError:  # it has already failed (its status and stderr follow)
                pass
        assert sim.stdout is not None
        terminal = sys.stderr.isatty()  # redraw on a terminal; a log gets a line every 10 %
        tenth = max((duration_s or sc.duration_s) / 10.0, 1.0)
        next_line_s = 0.0
        for raw in sim.stdout:
            if progress:
                try:
                    p = json.loads(raw)
                except json.JSONDecodeError:
                    continue
                status = progress_line(p, daemon.mode, daemon.state)
                if terminal:
                    sys.stderr.write(f"\r{status}   ")
                elif p["t"] >= next_line_s:
                    sys.stderr.write(status + "\n")
                    next_line_s += tenth
                sys.stderr.flush()
        sim.wait()
        if progress and terminal:
            sys.stderr.write("\n")
        if sim.returncode != 0:
            raise RuntimeError(f"the simulator failed: {sim.stderr.read()[-2000:]}")
        daemon.wait(timeout=10 if board == "mnav" else 0)  # the linux board has no end-of-run flag
    except KeyboardInterrupt:
        if daemon is not None:
            daemon.stop_restarting()
        (out / "stop").touch()
        if sim is not None:
            try:
                sim.wait(timeout=5)
            except subprocess.TimeoutExpired:
                stop_process(sim)
        raise
    finally:
        stop_process(sim)
        if daemon is not None:
            daemon.stop()
        if fault_gcs is not None:
            fault_gcs.close()
        state_file_for(out, bus_port).unlink(missing_ok=True)
    metrics = compute_metrics(sc, law, out, duration_s or sc.duration_s)
    if plan_items is not None:
        from sitl.runners.mission_flight import mission_metrics

        truth_log = json.loads((out / "truth.json").read_text())
        bus_log = json.loads((out / "bus.json").read_text())
        params = {**sc.params, **(overrides or {})}
        metrics["mission"] = mission_metrics(plan_items, sc, truth_log, bus_log, out / "flight.tlog", params)
    # the command's wall time to here, its start-up and the metrics included (not the report)
    wall = time.perf_counter() - wall0 + startup_s
    metrics["wall_time_s"] = round(wall, 3)
    metrics["x_realtime"] = round(metrics["sim_time_s"] / max(wall, 1e-9), 1)
    metrics["daemon_restarts"] = daemon.restarts
    metrics["board"] = board
    metrics["calibration"] = calibration
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    if report:
        from sitl.runners.report import draw_report

        draw_report(sc, out)
    return metrics


def process_age_s() -> float:
    """Seconds since this process started (interpreter start-up and imports), from
    /proc/self/stat; 0.0 where there is no /proc."""
    try:
        start_ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime_s = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0
    return max(uptime_s - start_ticks / os.sysconf("SC_CLK_TCK"), 0.0)


def path_following(
    path: GuidancePath, truth: dict, particle: tuple[Sequence[float], Sequence[float], Sequence[bool]]
) -> tuple[float | None, list[float], list[float]]:
    """(path_end_s, times, cross-track errors) of a flight's truth record over path-following
    time: up to the end of an open path, after which the mission layer loiters. The end is
    where the law's particle (``particle``: its times, on the truth's clock, parameters and
    whether the daemon flew the path) reached the path's end or the daemon stopped flying
    it: the flight's progress along the path, not the geometry's nearest point (a closing
    box is nearest its end where it starts)."""
    t = truth["t_s"]
    xtrack, _ = cross_track(path, truth["north_m"], truth["east_m"])
    path_end_s = particle_end_s(path, *particle)
    following = sum(1 for ti in t if path_end_s is None or ti < path_end_s)
    return path_end_s, t[:following], xtrack[:following]


def onboard_particle(onboard_csv: Path, lag_s: float = 0.0) -> tuple[list[float], list[float], list[bool]]:
    """The law's particle from the daemon's onboard log: times on the simulator's clock (the
    onboard clock brought to it by ``lag_s``), the particle's path parameter (NaN where no
    law flew) and whether the daemon was flying the path (AUTO). Empty without a log."""
    if not onboard_csv.exists():
        return [], [], []
    with open(onboard_csv) as f:
        rows = list(csv.DictReader(f))
    return (
        [float(r["t_s"]) + lag_s for r in rows],
        [float(r["particle_t"]) for r in rows],
        [int(r["mode"]) == Mode.AUTO for r in rows],
    )


def compute_metrics(sc: Scenario, law: str, out: Path, duration_s: float) -> dict:
    """The flight's figures from its logs; the caller adds ``wall_time_s`` and ``x_realtime``."""
    truth = json.loads((out / "truth.json").read_text())
    bus = json.loads((out / "bus.json").read_text())
    daemon = json.loads((out / "daemon.json").read_text()) if (out / "daemon.json").exists() else {}
    path = path_from_spec(sc.path)
    t = truth["t_s"]
    errors = estimate_errors(truth, out / "onboard.csv")
    particle = onboard_particle(out / "onboard.csv", errors.get("estimate_log_lag_s") or 0.0)
    path_end_s, following_t, following_x = path_following(path, truth, particle)
    following = len(following_t)
    track = track_figures(
        following_t,
        following_x,
        math.hypot(*sc.wind_ned_mps[:2]),
        (path, truth["north_m"][:following], truth["east_m"][:following]),
    )
    start = (sc.north_m, sc.east_m, math.radians(sc.heading_deg))
    radius = sc.airspeed_mps**2 / (GRAVITY_MPS2 * math.tan(math.radians(17.0)))
    dubins = join_lower_bound(start, path, radius, samples=1000) / sc.airspeed_mps

    def rms(values):
        return math.sqrt(sum(v * v for v in values) / len(values)) if values else None

    alt0 = truth["alt_m"][0]
    settle = [i for i, ti in enumerate(t) if ti >= 30.0]
    return {
        "law": law,
        "scenario": sc.name,
        "seed": bus["seed"],
        "sim_time_s": bus["sim_time_s"],
        "bus_wall_time_s": round(bus["wall_time_s"], 3),
        "path_end_s": path_end_s,
        "join_time_s": track["join_time_s"],
        "dubins_time_s": round(dubins, 2),
        "xtrack_rms_m": track["xtrack_rms_m"],
        "xtrack_max_after_join_m": track["xtrack_max_after_join_m"],
        "held": track["held"],
        "overshoot_m": track["overshoot_m"],
        "bank_max_deg": math.degrees(max(abs(r) for r in truth["roll_rad"])),
        "airspeed_err_rms_mps": rms([truth["airspeed_mps"][i] - sc.airspeed_mps for i in settle]),
        "alt_err_rms_m": rms([truth["alt_m"][i] - alt0 for i in settle]),
        "loop_overruns": daemon.get("overruns"),
        "bus_lost_frames": bus["lost_frames"] + bus["timeouts"],
        # an airborne start flies its whole time; a ground start flies to its disarm on the ground
        "completed": bool((bus.get("vehicle") or {}).get("finished_s") is not None)
        if sc.on_ground
        else bool(bus["sim_time_s"] >= duration_s - 1.0 and min(truth["alt_m"]) > 5.0 and daemon.get("armed", False)),
        "trajectory_sha256": bus["trajectory_sha256"],
        "loop_x_realtime": round(bus["sim_time_s"] / max(bus["wall_time_s"], 1e-9), 1),
        "final_mode": daemon.get("mode"),
        "battery_used_mah": bus.get("battery_used_mah"),
        "aircraft": bus.get("aircraft"),
        **(
            flight_cycle_metrics(truth, sc.mission, sc.params, bus.get("launch"), bus.get("vehicle"))
            if sc.on_ground
            else {}
        ),
        **(errors := estimate_errors(truth, out / "onboard.csv")),
        "gps_loss_position_err_m": gps_loss_position_error(
            sc, truth, out / "onboard.csv", errors.get("estimate_log_lag_s") or 0.0
        ),
    }


def gps_loss_position_error(sc: Scenario, truth: dict, onboard_csv: Path, lag_s: float = 0.0) -> float | None:
    """The worst estimated-position error at the end of a ``gps_loss`` window (the moment the
    fix returns), from the estimate's latitude and longitude; None without such a fault. The
    onboard log's clock is brought to the simulator's by ``lag_s`` (zero in lockstep; in real
    time the lag ``estimate_errors`` finds)."""
    windows = [f.start_s + f.duration_s for f in sc.faults if f.kind == FaultKind.GPS_LOSS]
    if not windows or not onboard_csv.exists():
        return None
    frame = LocalFrame(sc.lat_deg, sc.lon_deg, 0.0)  # the simulator's: truth's north/east
    with open(onboard_csv) as f:
        rows = list(csv.DictReader(f))
    worst = None
    for end in windows:
        before = [r for r in rows if float(r["t_s"]) + lag_s < end]
        if not before:
            continue
        r = before[-1]
        i = min(bisect.bisect_left(truth["t_s"], float(r["t_s"]) + lag_s), len(truth["t_s"]) - 1)
        n, e, _ = frame.to_ned(float(r["lat_deg"]), float(r["lon_deg"]), 0.0)
        err = math.hypot(n - truth["north_m"][i], e - truth["east_m"][i])
        worst = err if worst is None else max(worst, err)
    return round(worst, 2) if worst is not None else None


ESTIMATE_SETTLE_S = 30.0
ALIGN_SEARCH_S = 3.0


def estimate_errors(truth: dict, onboard_csv: Path) -> dict:
    """``heading_err_rms_deg``, ``roll_err_mean_deg`` and ``roll_err_sd_deg`` (estimate less
    truth: its bias, which an uncalibrated accelerometer sets, and its noise) and
    ``wind_err_rms_mps``: the daemon's estimate (its onboard
    log) against the simulator's truth after the first ESTIMATE_SETTLE_S; the wind against
    the total wind the aircraft flies in, turbulence included (``wind_err_steady_rms_mps``
    against the steady wind and gusts the scenario prescribes). The two logs run on
    different clocks in real time (the simulator's and the daemon's), so the onboard log is
    first aligned to the truth by the lag that best matches the two roll traces."""
    nothing = dict.fromkeys(
        ("heading_err_rms_deg", "roll_err_mean_deg", "roll_err_sd_deg", "wind_err_rms_mps", "wind_err_steady_rms_mps")
    )
    if not onboard_csv.exists():
        return nothing
    with open(onboard_csv) as f:
        rows = list(csv.DictReader(f))
    if len(rows) < 20:
        return nothing
    import numpy as np

    t_est = np.array([float(r["t_s"]) for r in rows])
    t_true = np.asarray(truth["t_s"])

    def truth_at(key: str, t: np.ndarray) -> np.ndarray:
        """Truth linearly interpolated at ``t`` (held at the ends); yaw through its unwrapped series."""
        series = np.asarray(truth[key])
        return np.interp(t, t_true, np.unwrap(series) if key == "yaw_rad" else series)

    roll = np.array([float(r["roll_rad"]) for r in rows])
    sample = np.arange(0, len(rows), max(1, len(rows) // 400))
    roll_true = np.asarray(truth["roll_rad"])
    lags = np.arange(-int(ALIGN_SEARCH_S / 0.02), int(ALIGN_SEARCH_S / 0.02) + 1) * 0.02
    misfit = [float(np.sum((roll[sample] - np.interp(t_est[sample] + lag, t_true, roll_true)) ** 2)) for lag in lags]
    lag = float(lags[int(np.argmin(misfit))])
    ts = t_est + lag
    keep = (ts >= ESTIMATE_SETTLE_S) & (ts <= t_true[-1])
    ts = ts[keep]
    yaw = np.array([float(r["yaw_rad"]) for r in rows])[keep]
    wn = np.array([float(r["wind_n_mps"]) for r in rows])[keep]
    we = np.array([float(r["wind_e_mps"]) for r in rows])[keep]
    heading = np.degrees(np.remainder(yaw - truth_at("yaw_rad", ts) + math.pi, math.tau) - math.pi)
    roll_err = np.degrees(roll[keep] - truth_at("roll_rad", ts))
    wind = np.hypot(wn - truth_at("wind_north_mps", ts), we - truth_at("wind_east_mps", ts))
    wind_steady = np.hypot(wn - truth_at("wind_mean_north_mps", ts), we - truth_at("wind_mean_east_mps", ts))

    def rms(values: np.ndarray) -> float | None:
        return round(float(np.sqrt(np.mean(values**2))), 3) if len(values) else None

    return {
        "heading_err_rms_deg": rms(heading),
        "roll_err_mean_deg": round(float(np.mean(roll_err)), 3) if len(roll_err) else None,
        "roll_err_sd_deg": round(float(np.std(roll_err)), 3) if len(roll_err) else None,
        "wind_err_rms_mps": rms(wind),
        "wind_err_steady_rms_mps": rms(wind_steady),
        "estimate_log_lag_s": round(lag, 2),
    }


def _print_metrics(m: dict) -> None:
    for key, value in m.items():
        shown = f"{value:.4g}" if isinstance(value, float) else value
        print(f"  {key:22} {shown}")


def run_sitl_command(scenario: str, out: str | Path, report: bool = True, **flight: Any) -> int:
    """``minave sitl``: one flight with its console output; the exit status (0 completed)."""
    try:
        sc = load_scenario(scenario)
    except ScenarioError as err:
        print(f"minave sitl: error: {err}", file=sys.stderr)
        return 2
    from sitl.runners.mission_files import read_mission_file

    for flag in ("mission", "fence", "rally"):  # a bad plan file is bad input: refused before anything starts
        if flight.get(flag) is not None:
            try:
                read_mission_file(Path(flight[flag]))
            except (ValueError, OSError) as err:
                print(f"minave sitl: error: --{flag}: {err}", file=sys.stderr)
                return 2

    def stop_on_sigterm(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt  # the same clean stop as Ctrl-C: simulator and daemon end too

    signal.signal(signal.SIGTERM, stop_on_sigterm)
    try:
        metrics = run_sitl(sc, out=out, report=report, startup_s=process_age_s(), **flight)
    except KeyboardInterrupt:
        print("\nminave sitl: interrupted; simulator and daemon stopped", file=sys.stderr)
        return 130
    except (RuntimeError, ValueError, OSError) as err:
        print(f"minave sitl: error: {err}", file=sys.stderr)
        return 1
    report_dir = f", {out}/{REPORT_DIR}/" if report else ""
    print(f"flight finished: {out}/metrics.json, {out}/flight.tlog{report_dir}")
    _print_metrics(metrics)
    return 0 if metrics["completed"] else 1


def _common_window_rms(sc: Scenario, rows: list[dict], out: Path, wind: float) -> None:
    """Each law's cross-track RMS from the latest join among them (``xtrack_rms_common_m``):
    ``xtrack_rms_m`` starts at each law's own join, so a law that joins sooner has more of its
    2 m -> 0 settling counted; over one window for all the laws compare like for like."""
    joins = [r["join_time_s"] for r in rows]
    if any(j is None for j in joins):
        return
    start_s = max(joins)
    path = path_from_spec(sc.path)
    for r in rows:
        flight = out / f"{r['law']}_wind{wind:g}"
        truth = json.loads((flight / "truth.json").read_text())
        lag = estimate_errors(truth, flight / "onboard.csv").get("estimate_log_lag_s") or 0.0
        _, t, x = path_following(path, truth, onboard_particle(flight / "onboard.csv", lag))
        window = [v for ti, v in zip(t, x, strict=True) if ti >= start_s]
        r["xtrack_rms_common_m"] = math.sqrt(sum(v * v for v in window) / len(window)) if window else None
        r["common_from_s"] = start_s
        print(
            f"{r['law']:9} wind {wind:4.1f} m/s  xtrack rms from {start_s:5.1f} s (every law joined) "
            f"{r['xtrack_rms_common_m'] or float('nan'):6.3f} m"
        )


def run_compare(
    scenario: str, laws_csv: str, winds_mps: list[float] | None, out: str | Path, truth: bool, duration_s: float | None
) -> int:
    """``minave compare``: the scenario under each law and wind; a table and compare.png."""
    from sitl.runners.report import draw_compare

    sc = load_scenario(scenario)
    winds = winds_mps or [sc.wind_speed_mps]
    laws = [x.strip() for x in laws_csv.split(",") if x.strip()]
    for law in laws:
        if law not in LAWS:
            print(f"minave compare: error: law {law!r} unknown; expected {', '.join(LAWS)}", file=sys.stderr)
            return 2
    rows = []
    out = Path(out)
    for wind in winds:
        variant = Scenario(
            **{**sc.__dict__, "wind_speed_mps": wind, "wind_from_deg": sc.wind_from_deg if sc.wind_speed_mps else 270.0}
        )
        for law in laws:
            folder = out / f"{law}_wind{wind:g}"
            m = run_sitl(
                variant,
                law=law,
                lockstep=True,
                out=folder,
                gcs=None,
                truth=truth,
                duration_s=duration_s,
                report=False,
                progress=False,
            )
            m["wind_mps"] = wind
            rows.append(m)
            nan = float("nan")
            print(
                f"{law:9} wind {wind:4.1f} m/s  join {m['join_time_s'] or nan:6.1f} s  "
                f"xtrack rms {m['xtrack_rms_m'] or nan:6.3f} m  max {m['xtrack_max_after_join_m'] or nan:6.2f} m  "
                f"bank max {m['bank_max_deg']:5.1f} deg",
                flush=True,
            )
        _common_window_rms(variant, rows[-len(laws) :], out, wind)
    (out / "compare.json").write_text(json.dumps(rows, indent=1))
    draw_compare(sc, rows, out)
    print(f"wrote {out}/compare.json and {out}/compare.png")
    return 0
