"""The fixed-rate scheduler: one task table, absolute deadlines, overruns and load.

Theory of operation
-------------------
Each task has a rate and a time budget. ``run_due(now_us)`` runs, in table order, every
task whose deadline has come, then moves its deadline on by whole periods from the
*previous deadline* (absolute deadlines: relative sleeps drift to ~98 Hz on Linux).
A task that has missed several deadlines runs once and the missed ones are counted as
skipped. A run longer than its budget counts as an overrun. Load is busy time over
elapsed time, smoothed. The daemon's loop calls ``run_due`` at its rate (on SITL lockstep
once per simulator frame, with the board's clock).

No exception escapes a task: one that raises is counted (``faults``) and handed to
``on_fault(task, error, now_us)`` — the vehicle's containment, which knows from the task's
``critical`` flag whether the aircraft must go to its safe state — and the table goes on
with the next task. A fault in ``on_fault`` itself is counted and dropped.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["Task", "Scheduler"]


@dataclass
class Task:
    name: str
    run: Callable[[int], None]
    rate_hz: float
    budget_us: int
    critical: bool = False  # flight-critical: a fault puts the aircraft in its safe state
    next_due_us: int = 0
    runs: int = 0
    overruns: int = 0
    skipped: int = 0
    max_us: float = 0.0
    total_us: float = 0.0
    faults: int = 0
    period_us: int = field(init=False)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"task {self.name!r}: rate {self.rate_hz} Hz must be positive")
        self.period_us = round(1e6 / self.rate_hz)


@dataclass
class Scheduler:
    tasks: list[Task] = field(default_factory=list)
    busy_us: float = 0.0
    load: float = 0.0
    on_fault: Callable[[Task, Exception, int], None] | None = None
    handler_faults: int = 0
    cycle_us: deque[float] = field(default_factory=lambda: deque(maxlen=60_000))  # busy time per call
    _last_now_us: int | None = None

    def add(
        self, name: str, run: Callable[[int], None], rate_hz: float, budget_us: int, critical: bool = False
    ) -> Task:
        task = Task(name, run, rate_hz, budget_us, critical)
        self.tasks.append(task)
        return task

    def _contain(self, task: Task, err: Exception, now_us: int) -> None:
        task.faults += 1
        if self.on_fault is not None:
            try:
                self.on_fault(task, err, now_us)
            except Exception:  # the fault handler may not take the loop down either
                self.handler_faults += 1

    def run_due(self, now_us: int) -> int:
        ran = 0
        busy = 0.0
        clock = time.perf_counter
        for task in self.tasks:
            if now_us < task.next_due_us:
                continue
            t0 = clock()
            try:
                task.run(now_us)
            except Exception as err:  # contained, counted, reported by on_fault
                self._contain(task, err, now_us)
            spent = (clock() - t0) * 1e6
            busy += spent
            task.runs += 1
            task.total_us += spent
            if spent > task.max_us:
                task.max_us = spent
            if spent > task.budget_us:
                task.overruns += 1
            period = task.period_us
            if task.next_due_us == 0:
                task.next_due_us = now_us
            task.next_due_us += period
            if task.next_due_us <= now_us:
                missed = (now_us - task.next_due_us) // period + 1
                task.skipped += missed
                task.next_due_us += missed * period
            ran += 1
        if self._last_now_us is not None and now_us > self._last_now_us:
            elapsed = now_us - self._last_now_us
            self.load += 0.05 * (min(busy / elapsed, 1.0) - self.load)
        self._last_now_us = now_us
        self.busy_us += busy
        if ran:
            self.cycle_us.append(busy)
        return ran

    def next_deadline_us(self) -> int:
        return min(t.next_due_us for t in self.tasks)

    @property
    def overruns(self) -> int:
        return sum(t.overruns for t in self.tasks)

    @property
    def faults(self) -> int:
        return sum(t.faults for t in self.tasks)

    def report(self) -> dict:
        cycles = sorted(self.cycle_us)
        if cycles:
            stats = {
                "cycle_us_median": round(cycles[len(cycles) // 2], 1),
                "cycle_us_p99": round(cycles[int(0.99 * (len(cycles) - 1))], 1),
            }
        else:
            stats = {}
        return stats | {
            "load": self.load,
            "overruns": self.overruns,
            "faults": self.faults,
            "fault_handler_faults": self.handler_faults,
            "tasks": {
                t.name: {
                    "runs": t.runs,
                    "overruns": t.overruns,
                    "skipped": t.skipped,
                    "faults": t.faults,
                    "max_us": round(t.max_us, 1),
                    "mean_us": round(t.total_us / t.runs, 1) if t.runs else 0.0,
                }
                for t in self.tasks
            },
        }
