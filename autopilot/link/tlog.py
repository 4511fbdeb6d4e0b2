"""The onboard telemetry log: every MAVLink packet sent or received, as ``.tlog``.

Format (what MAVProxy writes and pymavlink's mavlogdump.py reads): for each packet an
8-byte big-endian timestamp in microseconds since the Unix epoch, then the raw packet
bytes. The timestamp is the board clock (the one clock; in lockstep or faster than real time
the simulator's), anchored to the wall time of the first packet: a 120 s flight flown in 2 s
reads as 120 s in the tools that read tlogs (mavflighttime.py, MAVExplorer).
The loop only buffers them: every ``flush_every_s`` the IO worker appends the buffer to the
file (``autopilot.io_worker.Appender``), so a kill -9 loses about the last second and the
loop never waits for the disk.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

from autopilot.io_worker import Appender, IoWorker

__all__ = ["TlogWriter"]

_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, io: IoWorker, flush_every_s: float = 0.5) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)  # at start, before the loop runs
        self._file = Appender(io, Path(path))
        self._flush_every_s = flush_every_s
        self._last_flush = time.monotonic()
        self._epoch_us: int | None = None  # the Unix time, in us, of the board clock's zero
        self.packets = 0

    def write(self, packet: bytes, now_us: int) -> None:
        if self._epoch_us is None:
            self._epoch_us = int(time.time() * 1e6) - now_us
        self._file.write(_STAMP.pack(self._epoch_us + now_us) + packet)
        self.packets += 1

    def maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every_s:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        self._file.close()
