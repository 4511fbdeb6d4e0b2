"""Atomic file replacement: a reader (or a daemon restarted after kill -9) sees the old file or
the new one, never half of either.

The text goes to a temporary file in the same folder, which is flushed (and, when ``durable``,
fsynced with its folder, so a power cut cannot lose it either) and renamed over the target.
The file keeps the mode of the one it replaces; a new one gets the mode ``open`` would give it
(0666 less the umask), not the temporary file's private 0600.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["write_atomic"]


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


UMASK = _read_umask()  # once, at import: setting it to read it is not safe beside other threads


def write_atomic(path: Path | str, text: str, durable: bool = True) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        try:
            mode = path.stat().st_mode & 0o777
        except FileNotFoundError:
            mode = 0o666 & ~UMASK
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            if durable:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    if durable:
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
