"""Progress of a batch of flights on stderr: a redrawn bar on a terminal, otherwise one line
at every tenth of the batch (a log file gets ten lines, not a carriage return per flight)."""

from __future__ import annotations

import sys

__all__ = ["progress"]

WIDTH = 30


def progress(done: int, total: int) -> None:
    stream = sys.stderr
    if stream.isatty():
        filled = int(WIDTH * done / total)
        stream.write(f"\r[{'#' * filled}{'.' * (WIDTH - filled)}] {done}/{total}")
        if done == total:
            stream.write("\n")
    elif done == total or done * 10 // total != (done - 1) * 10 // total:
        stream.write(f"{done}/{total} ({100 * done // total} %)\n")
    stream.flush()
