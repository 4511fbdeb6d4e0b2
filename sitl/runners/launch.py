"""The one way the bench starts its processes: the daemon (``minave fly``) and the simulator
(``minave simulator``), each its own process, unbuffered so the daemon's "ready" line
and console and the simulator's progress reach the bench as they are printed."""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["daemon_command", "daemon_env", "simulator_command", "flood_command"]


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
) -> list[str]:
    """The simulator flying ``scenario`` (a name or file) against the daemon on ``bus_port``:
    real time unless ``lockstep`` (``paced`` with ``speedup``: lockstep held to that rate)."""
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
    return cmd


def flood_command(port: int, seconds: float, rate: float, pid: int | None = None) -> list[str]:
    """A MAVLink flood at ``rate`` datagrams a second on 127.0.0.1:``port`` (``minave flood``)."""
    cmd = [sys.executable, "-m", "minave", "flood", "--port", str(port), "--seconds", str(seconds), "--rate", str(rate)]
    return cmd + (["--pid", str(pid)] if pid is not None else [])
