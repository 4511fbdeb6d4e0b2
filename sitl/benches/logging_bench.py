"""``minave bench logging``: what the DataFlash log costs the loop, and what it writes.

Two daemons in one process on the same recorded sensor frames (``runtime``'s frame feeder),
one logging and one without its log tasks, run cycle by cycle in turn, so both see the same
machine at the same moments: ``log_cost_us_median`` and ``log_cost_us_p99`` are the
differences of their cycle costs (a whole ``run_due``, the IO worker's writing on the other
thread included); ``log_task_us_*`` the log tasks' own time in each cycle (the first
cycles, before the log starts, excluded). Then a lockstep SITL flight of
FLIGHT_S gives ``records_dropped`` and ``bytes_per_s`` of the default log.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

__all__ = ["bench_logging", "FLIGHT_S"]

FLIGHT_S = 300.0
CYCLES = 30_000  # 300 s at 100 Hz
LOG_TASKS = ("binlog", "binlog_slow")


def _daemon(folder: Path, frames: list[bytes], logging: bool):
    from autopilot.daemon import Daemon
    from sitl.benches.runtime import _FrameFeeder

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


def bench_logging(cycles: int = CYCLES, flight_s: float = FLIGHT_S) -> dict:
    from sitl.benches.runtime import _recorded_frames
    from sitl.runners.orchestrate import run_sitl
    from sitl.runners.report import newest_log

    frames = _recorded_frames(3000)
    root = Path(tempfile.mkdtemp(prefix="minave-bench-logging-"))
    pair = {label: _daemon(root / label, frames, label == "with") for label in ("with", "without")}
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
