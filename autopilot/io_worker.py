"""The IO worker: the one thread that touches the disk for the running daemon.

Theory of operation
-------------------
After ArduPilot's IO/storage thread: the flight loop never waits for a disk. Everything the
daemon writes or reads while it flies (the parameter file, the in-flight restart state, the
mission, fence and rally files, the onboard log and the tlog, MAVLink FTP's reads, writes,
listings and CRCs) runs here, on one background thread, and the loop only hands work over
and polls for results.

Two kinds of work arrive, both without blocking the caller:

* ``put_latest(key, action)``: a snapshot to store (the parameter set, the restart state, a
  mission). Only the newest action per key is kept; a second put of the same key before the
  worker reached the first replaces it (counted as ``coalesced``), so a storm of 50
  PARAM_SETs in one cycle is one write, never 50. The caller captures an immutable snapshot
  in the action; the worker renders and writes it. There is one slot per key, so this never
  refuses.
* ``submit(work)``: a job with a result (an FTP request). ``work()`` returns the result, or
  is a generator function that the worker runs a step at a time (a CRC32 of a 4 GiB file
  yields after each chunk) and whose return value is the result, serving the pending
  ``put_latest`` snapshots between steps (a long job never holds up the restart state) and
  resting as long as each step took (a long job takes half a core at most). The job queue
  is bounded (``depth``): a full queue refuses with None (counted as ``refused``; the FTP
  server answers NAK). ``essential`` jobs (closing a session's file, a log's append) are
  accepted beyond the bound: their number is bounded by the sessions that can exist and
  the logs, one hand-over each. Jobs run one at a time in submission order. The returned :class:`Ticket`
  is polled by the loop (``done``), never waited on.

The thread runs below the loop, as ArduPilot's IO thread below its main loop: it is started
from the loop's thread, and when that runs SCHED_FIFO (the board) the worker takes
SCHED_FIFO PRIORITY_BELOW_LOOP under it, so the loop preempts it at once and nothing of a
lower class preempts it while it holds Python's interpreter lock (a worker on the default
scheduler, descheduled by any busy process while holding it, stalls the loop behind it).
Under a loop on the default scheduler (SITL, tests) it runs on the default scheduler too:
never on the loop's own FIFO priority, which it would inherit and where a thread that
checksums a cached file never yields.

A log (the onboard CSV, the tlog) is an :class:`Appender`: the loop's ``write`` only
buffers; ``flush`` hands the buffer to the worker as one job, at most one in flight per
log (a slow disk makes the buffer grow, up to APPEND_BUFFER_BYTES, past which the oldest
bytes are dropped and counted); the file is opened where the log is made (at start) and
then appended and closed by the worker only. An appender made during the flight (a new
onboard log at arming) is given ``prepare``: the worker runs it (numbering, removing old
logs) and opens the file at the first hand-over, so the loop never touches the disk. A
write that fails (a full disk) is kept in ``error``; the owner decides whether to go on.

Failures of a snapshot write are counted and kept (``take_failures``) for the loop to report;
a job's exception is its ticket's ``error``. ``drain(timeout_s)`` waits until everything
handed over has run (tests, and ``close``); ``close`` drains (bounded) then stops the thread.
The daemon starts the thread before its loop runs (``start``); otherwise it starts with the
first piece of work (an in-process test's vehicle that never writes has none).
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Callable, Generator, Hashable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

__all__ = [
    "IoWorker",
    "Ticket",
    "Appender",
    "JOB_QUEUE_DEPTH",
    "APPEND_BUFFER_BYTES",
    "PRIORITY_BELOW_LOOP",
    "STEP_REST_RATIO",
]

JOB_QUEUE_DEPTH = 32  # FTP requests waiting for the disk; more are refused
CLOSE_DRAIN_S = 5.0  # how long close() lets pending writes finish
FAILURES_KEPT = 16
PRIORITY_BELOW_LOOP = 10  # SCHED_FIFO levels between the loop and the worker
STEP_REST_RATIO = 1.0  # a long job rests this long, per second of its steps
APPEND_BUFFER_BYTES = 4 * 1024 * 1024  # a log's bytes waiting for the disk; older ones are dropped

Work = Callable[[], Any]  # returns the result, or a generator that returns it


@dataclass
class Ticket:
    """One job's result, set by the worker: poll ``done``, then read ``value`` or ``error``."""

    work: Work
    essential: bool = False
    done: bool = False
    value: Any = None
    error: BaseException | None = None


@dataclass
class IoWorker:
    depth: int = JOB_QUEUE_DEPTH
    name: str = "minave-io"
    _fifo_priority: int | None = None  # the thread's SCHED_FIFO priority, from its starter
    submitted: int = 0
    refused: int = 0
    written: int = 0
    coalesced: int = 0
    failed: int = 0
    _jobs: deque[Ticket] = field(default_factory=deque)
    _essential: int = 0
    _latest: dict[Hashable, Callable[[], None]] = field(default_factory=dict)
    _failures: deque[str] = field(default_factory=lambda: deque(maxlen=FAILURES_KEPT))
    _busy: bool = False
    _stop: bool = False
    _thread: threading.Thread | None = None
    _cond: threading.Condition = field(default_factory=threading.Condition)

    # --- the loop's side: never blocks on the disk (the lock guards a few list operations) ---
    def put_latest(self, key: Hashable, action: Callable[[], None]) -> None:
        with self._cond:
            if self._stop:
                self.refused += 1
                return
            if key in self._latest:
                self.coalesced += 1
                del self._latest[key]  # the newest goes to the back: snapshots stay in order
            self._latest[key] = action
            self._start()
            self._cond.notify()

    def submit(self, work: Work, essential: bool = False) -> Ticket | None:
        with self._cond:
            if self._stop or (not essential and len(self._jobs) - self._essential >= self.depth):
                self.refused += 1
                return None
            ticket = Ticket(work, essential)
            self._jobs.append(ticket)
            self._essential += essential
            self.submitted += 1
            self._start()
            self._cond.notify()
            return ticket

    def record_failure(self, key: Hashable, err: Exception) -> None:
        """A job's own failure that no ticket reports (a log append), kept for the loop."""
        with self._cond:
            self.failed += 1
            self._failures.append(f"{key}: {err}")

    def take_failures(self) -> list[str]:
        with self._cond:
            out = list(self._failures)
            self._failures.clear()
            return out

    # --- tests and shutdown ------------------------------------------------------------------
    def drain(self, timeout_s: float) -> bool:
        """Wait until every job and snapshot handed over so far has run; False on timeout."""
        end = time.monotonic() + timeout_s
        with self._cond:
            while self._jobs or self._latest or self._busy:
                left = end - time.monotonic()
                if left <= 0 or self._thread is None:
                    return False
                self._cond.wait(left)
            return True

    def close(self, timeout_s: float = CLOSE_DRAIN_S) -> bool:
        """Finish what is pending (at most ``timeout_s``), then stop the thread; idempotent."""
        drained = self.drain(timeout_s)
        with self._cond:
            self._stop = True
            self._cond.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(timeout_s)
        return drained

    # --- the worker thread -------------------------------------------------------------------
    def start(self) -> None:
        """Start the thread now (the daemon does, before its loop: a start waits for the new
        thread to run, which a loop cycle must not); idempotent."""
        with self._cond:
            self._start()

    def _start(self) -> None:
        if self._thread is None:
            self._fifo_priority = _priority_below_caller()
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()

    def _run(self) -> None:
        _schedule_thread(self._fifo_priority)
        while True:
            with self._cond:
                while not (self._jobs or self._latest or self._stop):
                    self._cond.wait()
                if self._stop and not (self._jobs or self._latest):
                    return
                ticket = self._jobs.popleft() if self._jobs else None
                if ticket is not None and ticket.essential:
                    self._essential -= 1
                self._busy = True
            self._write_latest()
            if ticket is not None:
                self._run_job(ticket)
            with self._cond:
                self._busy = False
                self._cond.notify_all()

    def _write_latest(self) -> None:
        while True:
            with self._cond:
                if not self._latest:
                    return
                key = next(iter(self._latest))
                action = self._latest.pop(key)
            try:
                action()
                self.written += 1
            except Exception as err:  # a full disk or a missing folder: reported, the loop goes on
                self.record_failure(key, err)

    def _run_job(self, ticket: Ticket) -> None:
        try:
            result = ticket.work()
            if isinstance(result, Generator):
                while True:
                    t0 = time.monotonic()
                    next(result)
                    # as long as the step took: half a core at most, whatever the job's size (on
                    # FIFO a longer burn would meet the kernel's real-time throttling, which
                    # stops the loop too, and would starve every process of a lower class)
                    time.sleep((time.monotonic() - t0) * STEP_REST_RATIO)
                    self._write_latest()  # snapshots go between the chunks of a long job
            ticket.value = result
        except StopIteration as end:
            ticket.value = end.value
        except Exception as err:  # the job's own failure is its result (an FTP NAK)
            ticket.error = err
        ticket.done = True


@dataclass(eq=False)
class Appender:
    """A file the loop appends to without touching it (see the module's docstring)."""

    io: IoWorker
    path: Path
    limit: int = APPEND_BUFFER_BYTES
    prepare: Callable[[], None] | None = None  # run by the worker before it opens the file
    dropped: int = 0  # bytes lost to a disk that did not keep up
    error: OSError | None = None  # the last failed write (a full disk), for the owner
    _chunks: deque[bytes] = field(default_factory=deque)
    _size: int = 0
    _in_flight: Ticket | None = None
    _file: IO[bytes] | None = None  # the worker's, once made

    def __post_init__(self) -> None:
        if self.prepare is None:
            self._file = open(self.path, "ab")  # noqa: SIM115 (made at start, before the loop runs)

    @property
    def pending_bytes(self) -> int:
        """Bytes buffered, not yet handed to the worker."""
        return self._size

    def write(self, data: bytes) -> None:
        self._chunks.append(data)
        self._size += len(data)
        while self._size > self.limit:
            lost = len(self._chunks.popleft())
            self._size -= lost
            self.dropped += lost

    def flush(self) -> None:
        """Hand what is buffered to the worker, unless the last hand-over is still running."""
        if self._in_flight is not None and not self._in_flight.done:
            return
        self._hand_over(close=False)

    def close(self) -> None:
        """The rest, and the file's close, to the worker (after any hand-over in flight)."""
        self._hand_over(close=True)

    def _hand_over(self, close: bool) -> None:
        if not self._chunks and not close:
            return
        data = b"".join(self._chunks)
        self._chunks.clear()
        self._size = 0
        ticket = self.io.submit(lambda: self._append(data, close), essential=True)
        if ticket is None:  # the worker has stopped: nothing more reaches the disk
            self.dropped += len(data)
        self._in_flight = ticket

    def _append(self, data: bytes, close: bool) -> None:
        try:
            if self.prepare is not None:
                prepare, self.prepare = self.prepare, None
                prepare()
                self._file = open(self.path, "ab")  # noqa: SIM115 (the worker's from here on)
            if data and self._file is not None:
                self._file.write(data)
                self._file.flush()
            if close and self._file is not None:
                self._file.close()
                self._file = None
        except OSError as err:
            self.error = err
            self.io.record_failure(self.path, err)


def _priority_below_caller() -> int | None:
    """PRIORITY_BELOW_LOOP under the calling thread's SCHED_FIFO priority; None when it is not
    on SCHED_FIFO (or not on Linux)."""
    try:
        policy = os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
        if policy != os.SCHED_FIFO:
            return None
        return max(1, os.sched_getparam(0).sched_priority - PRIORITY_BELOW_LOOP)
    except (AttributeError, OSError):
        return None


def _schedule_thread(fifo_priority: int | None) -> None:
    """This thread (Linux: the policy is per thread) on SCHED_FIFO at ``fifo_priority``, or
    on the default scheduler; a refusal leaves it on the default scheduler."""
    default = (os.SCHED_OTHER, os.sched_param(0))
    try:
        if fifo_priority is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
                return
            except PermissionError:
                pass
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, *default)
    except (AttributeError, OSError):  # not Linux: the worker still works, as it was started
        pass
