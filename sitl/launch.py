"""The one way the bench starts a daemon: ``minave fly`` as its own process, unbuffered so its
"ready" line and console reach the bench as they are printed."""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["daemon_command", "daemon_env"]


def daemon_command(config: Path | str, board: str = "sitl-udp", python: list[str] | None = None) -> list[str]:
    """``python`` replaces this interpreter (the ARM check runs an armhf Python under qemu)."""
    return [*(python or [sys.executable]), "-m", "minave", "fly", "--board", board, "--config", str(config)]


def daemon_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1") | (extra or {})
