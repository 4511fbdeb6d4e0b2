"""``minave fly``: wire a board, the vehicle, the scheduler and the MAVLink links, then run.

Configuration is TOML (``config/minave1.toml`` for the aircraft; ``minave sitl`` writes its
own). Sections: [board] (type and the target's devices), [link] (MAVLink endpoints, tlog,
signing), [params] (persisted parameter file and overrides), [vehicle] (initial mode,
auto-arm, the SITL truth switch, the in-flight restart state file and its maximum age, the
mission file), [path] and [path_origin] (the path AUTO flies without a mission), [log]
(onboard log folder: the CSV there, the DataFlash ``.bin`` logs in its ``logs/``),
[scheduler] (rates, SCHED_FIFO priority): the typed
``autopilot.config.DaemonConfig``, where an unknown section or key, or a wrong type, is an
error naming it.

The scheduler contains every task's exceptions and hands them to the vehicle; the flight
tasks (estimate, navigate, control, output) are marked critical. The vehicle's restart
state is saved at STATE_SAVE_HZ; a daemon that finds a fresh one resumes the flight. An
accepted mission is saved to the mission file (QGC WPL 110) and loaded at start, as
ArduPlane keeps its mission in storage. Once the loop runs, every file it writes (the
parameters, the restart state, the mission, fence and rally, the onboard log and the tlog)
and MAVLink FTP's disk work go through the one IO worker (``autopilot.io_worker``): the
loop hands over a snapshot and never waits for the disk; a failed write is said in a
STATUSTEXT.

The daemon never imports ``sitl`` or jsbsim: the boards come from ``hal.boards``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import sys
import time
import tomllib
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from minave_data import BOARD_CONFIG, data_path

from autopilot.config import ConfigError, DaemonConfig
from autopilot.io_worker import Appender, IoWorker
from autopilot.link.adapter import MavlinkAdapter
from autopilot.link.signing import load_key
from autopilot.logger.binlog import SLOW_HZ, BinLog
from autopilot.mission import Mission, MissionError, MissionItem, write_wpl
from autopilot.params import ParamError
from autopilot.scheduler import Scheduler, Task
from autopilot.vehicle import Mode, Severity, Vehicle, all_params
from autopilot.vehicle.fence import read_fence_file
from autopilot.vehicle.persist import BootTime, StateFileError, load_fresh_state, save_state
from autopilot.vehicle.rally import read_rally_file
from autopilot.vehicle.stats import STAT_SAVE_S
from hal.boards import build_board
from hal.contracts import Board

__all__ = ["run_daemon", "ConfigError", "load_config", "Daemon", "RUN_ENDED"]

STATE_SAVE_HZ = 2.0
RUN_ENDED = "the board ended the run"  # said when the board (the simulator) finished it, not a stop
STORAGE_REPORT_HZ = 1.0
BIN_LOG_FOLDER = "logs"  # the DataFlash logs, under [log] dir


def load_config(path: Path | None, overrides: Sequence[str] = ()) -> DaemonConfig:
    """A TOML file plus SECTION.KEY=VALUE overrides, checked into a DaemonConfig."""
    cfg: dict[str, Any] = {}
    source = str(path) if path else "<defaults>"
    if path is not None:
        try:
            cfg = tomllib.loads(Path(path).read_text())
        except OSError as err:
            raise ConfigError(f"cannot read config {path}: {err}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"cannot read config {path}: not a text file") from None
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{path}: not valid TOML: {err}") from None
    for section, table in cfg.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{section}] must be a table")
    checked = DaemonConfig.from_dict(cfg, source)  # the file's own faults are the file's
    if not overrides:
        return checked
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"--set {item!r} is not SECTION.KEY=VALUE")
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value
        cfg.setdefault(section, {})[name] = parsed
    return DaemonConfig.from_dict(cfg, f"--set {' '.join(overrides)}")


class Daemon:
    """The running autopilot: owns the board, vehicle, links and scheduler."""

    def __init__(self, config: DaemonConfig | dict[str, Any], board: Board) -> None:
        cfg = config if isinstance(config, DaemonConfig) else DaemonConfig.from_dict(config)
        self.cfg = cfg
        self.board = board
        self.io = IoWorker()
        params = all_params()
        self.param_file = Path(cfg.params.file) if cfg.params.file else None
        if self.param_file and self.param_file.exists():
            unknown = params.load_file(self.param_file, strict=False)
            if unknown:
                print(
                    f"minave: ignoring unknown parameters in {self.param_file}: {', '.join(unknown)}", file=sys.stderr
                )
        try:
            params.update(cfg.params.set)
        except ParamError as err:
            raise ConfigError(f"[params] set: {err}") from None
        vcfg = cfg.vehicle
        mode_name = vcfg.initial_mode.upper()
        if mode_name not in Mode.__members__:
            raise ConfigError(
                f"[vehicle] initial_mode {mode_name!r} unknown; expected one of {', '.join(Mode.__members__)}"
            )
        origin = cfg.path_origin
        self.vehicle = Vehicle(
            board,
            params,
            path_spec=cfg.path,
            path_origin=(origin.lat_deg, origin.lon_deg) if origin else None,
            use_truth=vcfg.truth,
            auto_arm=vcfg.auto_arm,
            initial_mode=Mode[mode_name],
        )
        if cfg.path:
            from autopilot.guidance.paths import PathSpecError, path_from_spec

            try:
                path_from_spec(cfg.path)
            except PathSpecError as err:
                raise ConfigError(str(err)) from None
        self.mission_file = Path(vcfg.mission_file) if vcfg.mission_file else None
        if self.mission_file and self.mission_file.exists():
            try:
                self.vehicle.load_mission(Mission.load_wpl(self.mission_file))
            except (MissionError, OSError) as err:
                print(f"minave: mission file not loaded: {err}", file=sys.stderr)
        self.vehicle.on_mission_loaded = self._save_mission
        self.fence_file = Path(vcfg.fence_file) if vcfg.fence_file else None
        self.rally_file = Path(vcfg.rally_file) if vcfg.rally_file else None
        for path, read, install in (
            (self.fence_file, read_fence_file, self.vehicle.load_fence),
            (self.rally_file, read_rally_file, self.vehicle.load_rally),
        ):
            if path and path.exists():
                try:
                    install(read(path))
                except (MissionError, OSError) as err:
                    print(f"minave: {path} not loaded: {err}", file=sys.stderr)
        self._stats_saved_us = 0
        params.subscribe(self._on_param_changed)
        self.vehicle.on_fence_loaded = lambda items: self._save_items(self.fence_file, items)
        self.vehicle.on_rally_loaded = lambda items: self._save_items(self.rally_file, items)
        self.state_file = Path(vcfg.state_file) if vcfg.state_file else None
        max_age = vcfg.resume_max_age_s
        if not 0 <= max_age <= 3600:
            raise ConfigError(f"[vehicle] resume_max_age_s {max_age!r} must be a number of seconds, 0 to 3600")
        if self.state_file:
            try:
                state = load_fresh_state(self.state_file, float(max_age))
            except StateFileError as err:
                print(f"minave: {err}; starting afresh", file=sys.stderr)
                state = None
            if state is not None:
                age_s = BootTime.now().seconds - state.saved_boot_s
                print(
                    f"minave: restart state from {self.state_file} ({age_s:.1f} s old): resuming if flying",
                    flush=True,
                )
                self.vehicle.resume(state)
        lcfg = cfg.link
        key = load_key(lcfg.signing_key) if lcfg.signing_key else None
        self.scheduler = Scheduler(on_fault=self._on_task_fault)
        self.adapter = MavlinkAdapter(
            self.vehicle,
            list(lcfg.urls),
            tlog_path=lcfg.tlog,
            signing_key=key,
            require_signing=lcfg.require_signing,
            on_params_changed=self._save_params,
            system_id=lcfg.system_id,
            load_report=lambda: {"load": self.scheduler.load, "log_dropped": self._log_dropped()},
            ftp_root=Path(lcfg.ftp_root) if lcfg.ftp_root else None,
            io=self.io,
            ftp_quota_bytes=lcfg.ftp_quota_bytes,
            log_dir=Path(cfg.log.dir) if cfg.log.dir else None,  # the DataFlash logs LOG_REQUEST_* serves
        )
        loop_hz, nav_hz = cfg.scheduler.loop_hz, cfg.scheduler.nav_hz
        v = self.vehicle
        self.scheduler.add("estimate", v.estimate, loop_hz, 400, critical=True)
        self.scheduler.add("navigate", v.navigate, nav_hz, 400, critical=True)
        self.scheduler.add("control", v.control, loop_hz, 300, critical=True)
        # Servo commands leave as soon as control has written them; telemetry and the log come
        # after, so on the lockstep bus they overlap the simulator's next physics step.
        self.scheduler.add("output", self._flush_outputs, loop_hz, 200, critical=True)
        self.scheduler.add("telemetry", self.adapter.service, loop_hz, 1000)
        if self.state_file:
            self.scheduler.add("persist", self._save_state, STATE_SAVE_HZ, 2000)
        self.scheduler.add("storage", self._report_storage, STORAGE_REPORT_HZ, 500)
        self.log = OnboardLog(Path(cfg.log.dir), v, self.io) if cfg.log.dir else None
        if self.log:
            self.scheduler.add("log", self.log.write, cfg.log.rate_hz, 300)
        self.binlog = BinLog(Path(cfg.log.dir) / BIN_LOG_FOLDER, v, self.io, loop_hz) if cfg.log.dir else None
        if self.binlog:
            self.scheduler.add("binlog", self.binlog.write, loop_hz, 300)
            self.scheduler.add("binlog_slow", self.binlog.write_slow, SLOW_HZ, 500)
        v.on_event = _print_event
        self.stop = False
        self.watchdog = SystemdNotifier()
        self.periods_us: deque[int] = deque(maxlen=60_000)

    def _log_dropped(self) -> int:
        return self.binlog.records_dropped if self.binlog else 0

    def _flush_outputs(self, now_us: int) -> None:
        self.board.end_cycle()

    def _on_task_fault(self, task: Task, err: Exception, now_us: int) -> None:
        self.vehicle.on_task_fault(task.name, err, now_us, task.critical)

    def _save_state(self, now_us: int) -> None:
        state, path = self.vehicle.flight_state(BootTime.now()), self.state_file
        if state is not None and path is not None:
            self.io.put_latest(path, lambda: save_state(path, state))

    def _save_mission(self, mission: Mission) -> None:
        path = self.mission_file
        if path:
            self.io.put_latest(path, lambda: mission.save_wpl(path))

    def _save_items(self, path: Path | None, items: tuple[MissionItem, ...]) -> None:
        if path:
            self.io.put_latest(path, lambda: write_wpl(path, items))

    def _report_storage(self, now_us: int) -> None:
        for failure in self.io.take_failures():
            self.vehicle.say(Severity.WARNING, f"Storage: {failure}")

    def _on_param_changed(self, name: str, value: float) -> None:
        """Flight statistics change by themselves: saved at most every STAT_SAVE_S."""
        now = self.vehicle.nav_t_us
        if name == "STAT_FLTTIME" and now - self._stats_saved_us >= STAT_SAVE_S * 1e6:
            self._stats_saved_us = now
            self._save_params()

    def _save_params(self) -> None:
        """The set as it is now, written by the IO worker: a storm of PARAM_SETs is one write."""
        path, params = self.param_file, self.vehicle.params
        if path:
            values = params.values()
            self.io.put_latest(path, lambda: params.save_file(path, values))

    def run(self) -> int:
        board = self.board
        self.watchdog.notify("READY=1")
        links = ", ".join(self.adapter.names())
        print(f"minave: ready ({board.name}, MAVLink on {links})", flush=True)
        last_watchdog = time.monotonic()
        try:
            if board.lockstep:
                self.io.start()  # before the loop: a start waits for the thread to run
                idle_since = time.monotonic()
                while not self.stop:
                    if not board.poll(1.0):
                        if time.monotonic() - idle_since > 30.0:
                            print("minave: no simulator frame for 30 s, stopping", file=sys.stderr)
                            break
                        continue
                    idle_since = time.monotonic()
                    self.scheduler.run_due(board.clock.now_us())
                    board.end_cycle()  # answers the frame if no output task was due in it
                    if board.finished():
                        break
                    if time.monotonic() - last_watchdog > 1.0:
                        self.watchdog.notify("WATCHDOG=1")
                        last_watchdog = time.monotonic()
            else:
                self._run_realtime()
        finally:
            if board.finished():
                print(f"minave: {RUN_ENDED}", flush=True)
            self.finish()
        return 0

    def _realtime_priority(self) -> None:
        """SCHED_FIFO and locked memory, as ArduPilot's Linux HAL runs; reported when refused."""
        prio = self.cfg.scheduler.fifo_priority
        if not prio:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(prio)))
            print(f"minave: SCHED_FIFO priority {prio}", flush=True)
        except (PermissionError, OSError) as err:
            print(f"minave: SCHED_FIFO refused ({err}); running with the default scheduler", file=sys.stderr)
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                print(f"minave: mlockall refused (errno {ctypes.get_errno()})", file=sys.stderr)
        except OSError as err:
            print(f"minave: mlockall unavailable ({err})", file=sys.stderr)

    def _run_realtime(self) -> None:
        self._realtime_priority()
        self.io.start()  # from the loop's thread, once on its priority: the worker goes below it
        board = self.board
        period_us = min(t.period_us for t in self.scheduler.tasks)
        next_us = board.clock.now_us()
        last_watchdog = time.monotonic()
        last_tick = None
        while not self.stop and not board.finished():
            now = board.clock.now_us()
            wait_s = (next_us - now) * 1e-6
            board.poll(max(wait_s, 0.0))
            now = board.clock.now_us()
            if now < next_us:
                time.sleep((next_us - now) * 1e-6)
                now = board.clock.now_us()
            if last_tick is not None:
                self.periods_us.append(now - last_tick)
            last_tick = now
            self.scheduler.run_due(now)
            next_us += period_us
            if next_us < now:
                next_us = now + period_us
            if time.monotonic() - last_watchdog > 1.0:
                self.watchdog.notify("WATCHDOG=1")
                last_watchdog = time.monotonic()

    def _period_report(self) -> dict:
        if len(self.periods_us) < 10:
            return {}
        period = min(t.period_us for t in self.scheduler.tasks)
        devs = sorted(abs(p - period) / 1000.0 for p in self.periods_us)
        return {
            "loop_rate_hz": round(1e6 * len(self.periods_us) / sum(self.periods_us), 2),
            "period_dev_ms_p99": round(devs[int(0.99 * len(devs))], 3),
            "period_dev_ms_max": round(devs[-1], 3),
        }

    def finish(self) -> None:
        report = (
            self.scheduler.report()
            | self.board.stats()
            | self._period_report()
            | {
                "mode": self.vehicle.mode.name,
                "armed": self.vehicle.armed,
                "faults": dict(self.vehicle.fault_counts),
                "link_rejected": self.adapter.rejected,
                "link_received": self.adapter.received,
                "io": {
                    "written": self.io.written,
                    "coalesced": self.io.coalesced,
                    "failed": self.io.failed,
                    "refused": self.io.refused,
                    "log_bytes_dropped": self.log.file.dropped if self.log else 0,
                    "bin_records_dropped": self._log_dropped(),
                    "bin_bytes_logged": self.binlog.bytes_logged if self.binlog else 0,
                },
            }
        )
        if self.binlog:
            self.binlog.close()
        if self.log:
            self.log.close(report)
        self._save_params()  # the flight statistics since the last save
        self.adapter.close()
        self.io.close()  # what is pending is written first
        self.board.close()


LOG_FLUSH_US = 1_000_000


class OnboardLog:
    """Guidance and control internals at a fixed rate (the report's e_s, e_d, particle...)."""

    FIELDS = (
        "t_s",
        "mode",
        "north_m",
        "east_m",
        "alt_m",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
        "airspeed_mps",
        "es_m",
        "ed_m",
        "course_err_rad",
        "particle_t",
        "particle_rate_mps",
        "course_rate_cmd_rps",
        "bank_cmd_rad",
        "roll_u",
        "aileron",
        "elevator",
        "throttle",
        "rudder",
        "curvature_1pm",
        "airspeed_dem_mps",
        "alt_dem_m",
        "wind_n_mps",
        "wind_e_mps",
        "path_north_m",
        "path_east_m",
        "lat_deg",
        "lon_deg",
    )

    def __init__(self, folder: Path, vehicle: Vehicle, io: IoWorker) -> None:
        folder.mkdir(parents=True, exist_ok=True)  # at start, before the loop runs
        self.folder = folder
        self.vehicle = vehicle
        path = folder / "onboard.csv"
        fresh = not path.exists() or path.stat().st_size == 0
        self.file = Appender(io, path)  # a restarted daemon goes on with the same log
        if fresh:
            self.file.write((",".join(self.FIELDS) + "\n").encode())
        self.flushed_us = 0
        self.precise_from = self.FIELDS.index("lat_deg")  # latitude and longitude: 9 digits (0.1 m)

    def write(self, now_us: int) -> None:
        v = self.vehicle
        nav, g, s = v.nav, v.telemetry.guidance, v.telemetry.surfaces
        on, oe = v.path_offset_ne
        nan = math.nan
        row = (
            now_us * 1e-6,
            int(v.mode),
            nav.north_m - on,
            nav.east_m - oe,
            nav.alt_rel_m,
            nav.roll_rad,
            nav.pitch_rad,
            nav.yaw_rad,
            nav.airspeed_mps,
            g.along_error_m if g else nan,
            g.track_error_m if g else nan,
            g.course_error_rad if g else nan,
            g.reference_t if g else nan,
            g.reference_rate if g else nan,
            g.course_rate_rps if g else nan,
            v.demands.roll_rad,
            v.memory.roll_u,
            s.aileron,
            s.elevator,
            s.throttle,
            s.rudder,
            g.curvature_1pm if g else nan,
            v.demands.airspeed_mps,
            v.demands.alt_rel_m,
            *nav.wind_ne_mps,
            *(self._path_point(g) if g and v.follower else (nan, nan)),
            nav.lat_deg,
            nav.lon_deg,
        )
        line = ",".join(
            f"{x:.9g}" if i >= self.precise_from else f"{x:.6g}" if isinstance(x, float) else str(x)
            for i, x in enumerate(row)
        )
        self.file.write(line.encode() + b"\n")
        if now_us - self.flushed_us >= LOG_FLUSH_US:  # a kill or an FTP download sees at most 1 s less
            self.flushed_us = now_us
            self.file.flush()

    def _path_point(self, g) -> tuple[float, float]:
        follower = self.vehicle.follower
        assert follower is not None
        p = follower.path.at(g.reference_t)
        return p.north_m, p.east_m

    def close(self, report: dict) -> None:
        self.file.close()
        events = [{"t_s": t * 1e-6, "severity": sev, "text": text} for t, sev, text in self.vehicle.event_log]
        (self.folder / "events.json").write_text(json.dumps(events, indent=1))
        (self.folder / "daemon.json").write_text(json.dumps(report, indent=1))


def _print_event(t_us: int, severity, text: str) -> None:
    """The console (the journal on the board): every STATUSTEXT the vehicle says, as ArduPilot
    prints them, with the autopilot's clock."""
    print(f"minave: {t_us * 1e-6:9.2f} s {severity.name}: {text}", flush=True)


class SystemdNotifier:
    """sd_notify over $NOTIFY_SOCKET (READY=1 at start, WATCHDOG=1 every second)."""

    def __init__(self) -> None:
        addr = os.environ.get("NOTIFY_SOCKET")
        self.sock = None
        if addr:
            self.addr = "\0" + addr[1:] if addr.startswith("@") else addr
            self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)

    def notify(self, state: str) -> None:
        if self.sock is not None:
            try:
                self.sock.sendto(state.encode(), self.addr)
            except OSError:
                pass


def run_daemon(board: str, config_path: Path | None, overrides: list[str]) -> int:
    if config_path is None and board == "linux":
        config_path = data_path(BOARD_CONFIG)
        print(
            f"minave: using the shipped board configuration {config_path} (minave config init writes one to edit)",
            flush=True,
        )
    try:
        cfg = load_config(config_path, overrides)
        board_type = cfg.board.get("type", board) if board == "linux" and config_path else board
        daemon = Daemon(cfg, build_board(board_type, cfg.board))
    except (ConfigError, ParamError, OSError, ValueError, RuntimeError) as err:  # device errors are RuntimeErrors
        print(f"minave fly: error: {err}", file=sys.stderr)
        return 2

    def stop(signum, frame) -> None:
        daemon.stop = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    return daemon.run()
