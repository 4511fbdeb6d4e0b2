"""RC input from the PPM decoder on a serial port (hal.codecs.ppm frames)."""

from __future__ import annotations

from hal.codecs.ppm import PpmStreamParser
from hal.contracts import RcSample

__all__ = ["PpmSerialRc"]


class PpmSerialRc:
    """Implements hal.contracts.RcInput. Silence longer than 100 ms reads as no signal."""

    def __init__(self, port, clock, timeout_us: int = 100_000) -> None:
        self.port, self.clock, self.timeout_us = port, clock, timeout_us
        self.parser = PpmStreamParser()
        self._last: RcSample | None = None
        self._fresh = False

    def poll(self) -> None:
        frames = self.parser.feed(self.port.read(1024))
        if frames:
            f = frames[-1]
            self._last = RcSample(self.clock.now_us(), f.channels_us, f.signal)
            self._fresh = True
        elif self._last is not None and self.clock.now_us() - self._last.t_us > self.timeout_us and self._last.signal:
            self._last = RcSample(self.clock.now_us(), self._last.channels_us, False)
            self._fresh = True

    def read(self) -> RcSample | None:
        if not self._fresh:
            return None
        self._fresh = False
        return self._last
