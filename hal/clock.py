"""The board clocks (``hal.contracts.Clock``): microseconds that only go forward.

``MonotonicClock`` is the host's monotonic clock from the moment the board was built (a real
board, real-time SITL). ``SteppedClock`` is set by whoever owns time: the lockstep bus sets it
to the simulator's frame time, a test to the time it plays."""

from __future__ import annotations

import time

__all__ = ["MonotonicClock", "SteppedClock"]


class MonotonicClock:
    def __init__(self) -> None:
        self._t0 = time.monotonic_ns()

    def now_us(self) -> int:
        return (time.monotonic_ns() - self._t0) // 1000


class SteppedClock:
    def __init__(self, t_us: int = 0) -> None:
        self.t_us = t_us

    def now_us(self) -> int:
        return self.t_us

    def advance(self, seconds: float) -> int:
        self.t_us += round(seconds * 1e6)
        return self.t_us
