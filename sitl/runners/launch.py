"""The one way the bench starts and stops its processes: the daemon (``minave fly``), the
simulator (``minave simulator``), the flood, each its own process, unbuffered so the daemon's
"ready" line and console and the simulator's progress reach the bench as they are printed.

``start_process`` starts a command and waits (bounded) for the line that says it is ready,
among whatever the process prints before it (a resuming daemon first says where its restart
state is from); ``stop_process`` asks it to stop (SIGTERM, as systemd does) and kills it if it
does not."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

__all__ = [
    "daemon_command",
    "daemon_env",
    "simulator_command",
    "flood_command",
    "start_process",
    "stop_process",
    "ProcessStartError",
    "READY",
]

READY = "ready"  # the daemon says it once it runs (autopilot.daemon prints "minave: ready (...)")


class ProcessStartError(RuntimeError):
    """A process exited, or said something else, before its ready line; the message has its output."""


def start_process(
    cmd: list[str],
    ready: str = READY,
    *,
    env: dict[str, str] | None = None,
    timeout_s: float = 60.0,
    drain: bool = True,
    pid_file: Path | None = None,
) -> tuple[subprocess.Popen, str]:
    """``cmd`` started with its output (stderr too) on a text pipe, and what it printed up to and
    including the first line that contains ``ready``, once that line came (within ``timeout_s``
    of the start). The rest of the output is read and dropped in a thread (``drain``), so a
    chatty process never blocks on a full pipe, unless the caller reads it itself.
    ``pid_file`` gets the pid as soon as the process exists (the daemon talks MAVLink before it
    says it is ready). Otherwise the process is stopped and ProcessStartError says what it printed."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env or daemon_env())
    if pid_file is not None:
        pid_file.write_text(str(proc.pid))
    assert proc.stdout is not None
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=_read_until, args=(proc.stdout, ready, lines), daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout_s
    said: list[str] = []
    while True:
        try:
            line = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
        except queue.Empty:
            stop_process(proc)
            raise ProcessStartError(
                f"{' '.join(cmd)}: no {ready!r} line in {timeout_s:g} s: {''.join(said)[-2000:]}"
            ) from None
        if not line:  # the output ended: it exited
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                stop_process(proc)
            raise ProcessStartError(f"{' '.join(cmd)}: did not start ({proc.returncode}): {''.join(said)[-2000:]}")
        said.append(line)
        if ready in line:
            reader.join()  # it stops after this line: the caller (or the drain) reads on
            if drain:
                threading.Thread(target=_drain, args=(proc.stdout,), daemon=True).start()
            return proc, "".join(said)


def _read_until(stream, ready: str, lines: queue.Queue[str]) -> None:
    """Hand the stream's lines over up to the one that contains ``ready``; "" at its end."""
    try:
        for line in iter(stream.readline, ""):
            lines.put(line)
            if ready in line:
                return
    except (OSError, ValueError):
        pass  # closed under it: the process is being stopped
    lines.put("")


def _drain(stream) -> None:
    try:
        for _ in stream:
            pass
    except (OSError, ValueError):
        pass  # closed by its owner


def stop_process(proc: subprocess.Popen | None, timeout_s: float = 5.0) -> int | None:
    """SIGTERM, then SIGKILL after ``timeout_s``; the exit status (None: there was no process)."""
    if proc is None:
        return None
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def daemon_command(config: Path | str, board: str = "sitl-udp", python: list[str] | None = None) -> list[str]:
    """``python`` replaces this interpreter (the ARM check runs an armhf Python under qemu)."""
    return [*(python or [sys.executable]), "-m", "minave", "fly", "--board", board, "--config", str(config)]


def daemon_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1") | (extra or {})


def simulator_command(
    scenario: str,
    bus_port: int,
    out: Path | str,
    duration_s: float,
    *,
    seed: int | None = None,
    spin_us: int | None = None,
    lockstep: bool = False,
    paced: bool = False,
    speedup: float | None = None,
    truth: bool = False,
    devices: Path | str | None = None,
    stand: bool = False,
    start_on_stdin: bool = False,
    watch_port: int | None = None,
) -> list[str]:
    """The simulator flying ``scenario`` (a name or file) against the daemon on ``bus_port``:
    real time unless ``lockstep`` (``paced`` with ``speedup``: lockstep held to that rate).
    ``start_on_stdin``: it loads and trims the aircraft, then waits for a line on its standard
    input before the first frame (so that it can start while the daemon does). ``watch_port``: it
    hears the daemon's MAVLink there (``sitl.sim.vehicle_watch``)."""
    cmd = [
        sys.executable,
        "-m",
        "minave",
        "simulator",
        "--scenario",
        scenario,
        "--autopilot",
        f"127.0.0.1:{bus_port}",
        "--out",
        str(out),
        "--duration",
        str(duration_s),
    ]
    if seed is not None:
        cmd += ["--seed", str(seed)]
    if spin_us is not None:
        cmd += ["--spin-us", str(spin_us)]
    if lockstep:
        cmd.append("--lockstep")
        if paced:
            cmd.append("--paced")
    if speedup is not None:
        cmd += ["--speedup", str(speedup)]
    if truth:
        cmd.append("--truth")
    if devices is not None:
        cmd += ["--devices", str(devices)]
    if stand:
        cmd.append("--stand")
    if start_on_stdin:
        cmd.append("--start-on-stdin")
    if watch_port is not None:
        cmd += ["--watch-port", str(watch_port)]
    return cmd


def flood_command(port: int, seconds: float, rate: float, pid: int | None = None) -> list[str]:
    """A MAVLink flood at ``rate`` datagrams a second on 127.0.0.1:``port`` (``minave flood``)."""
    cmd = [sys.executable, "-m", "minave", "flood", "--port", str(port), "--seconds", str(seconds), "--rate", str(rate)]
    return cmd + (["--pid", str(pid)] if pid is not None else [])
