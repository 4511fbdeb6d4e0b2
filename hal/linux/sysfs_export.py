"""The sysfs export both the PWM and the GPIO drivers use: write a channel's number to the
parent's ``export`` and wait (bounded) for udev to create the channel's files."""

from __future__ import annotations

import time
from pathlib import Path

__all__ = ["export"]

EXPORT_TRIES = 100  # 10 ms apart: udev may take a moment to create the files


def export(root: Path, node: str, number: int, ready: str, error: type[Exception]) -> Path:
    """``root/node<number>``, exported if it is not there yet; raises ``error`` when its
    ``ready`` file never appears."""
    path = root / f"{node}{number}"
    if path.exists():
        return path
    (root / "export").write_text(str(number))
    for _ in range(EXPORT_TRIES):
        if (path / ready).exists():
            return path
        time.sleep(0.01)
    raise error(f"exporting {node} {number} did not create {path}")
