"""Waiting for the next datagram on a lockstep bus: spin briefly, then block.

Theory of operation
-------------------
In lockstep the simulator and the autopilot take turns: each waits for the other's datagram
on every frame, so the wake-up latency of that wait is paid twice a frame. A blocked process
on Linux needs the scheduler and an inter-processor interrupt to wake; a process that polls
the socket sees the datagram as soon as the kernel queues it. ``DatagramReceiver`` first
polls with non-blocking reads (``MSG_DONTWAIT``) for up to ``spin_s``, yielding the CPU each
time round (``sched_yield``: a spinning waiter never holds a core that another runnable process
could use), and then blocks in ``recv`` with the kernel's ``SO_RCVTIMEO`` in slices, so a
signal handler gets to run within a slice. ``spin_s = 0`` never spins (the choice for many
flights sharing few cores, and for anything in real time).
"""

from __future__ import annotations

import os
import socket
import struct
import time

__all__ = ["DatagramReceiver", "LOCKSTEP_SPIN_S"]

_BLOCK_SLICE_S = 0.1
LOCKSTEP_SPIN_S = 0.001   # covers a frame's work on the other side; beyond it the wait blocks


class DatagramReceiver:
    def __init__(self, sock: socket.socket, spin_s: float = 0.0, bufsize: int = 4096) -> None:
        if spin_s < 0:
            raise ValueError(f"spin time {spin_s} s is negative")
        self.sock = sock
        self.spin_s = spin_s
        self.bufsize = bufsize
        self._slice_us = 0
        sock.settimeout(None)

    def _set_slice(self, seconds: float) -> None:
        slice_us = max(1, min(int(seconds * 1e6), int(_BLOCK_SLICE_S * 1e6)))
        if slice_us != self._slice_us:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", 0, slice_us))
            self._slice_us = slice_us

    def receive(self, timeout_s: float) -> tuple[bytes, tuple[str, int]] | None:
        """The next datagram and its sender, or None when none came within ``timeout_s``
        (``timeout_s <= 0``: only what is already queued)."""
        recvfrom, bufsize = self.sock.recvfrom, self.bufsize
        clock = time.perf_counter
        start = clock()
        spin_until = start + min(self.spin_s, timeout_s)
        while True:
            try:
                return recvfrom(bufsize, socket.MSG_DONTWAIT)
            except BlockingIOError:
                if clock() >= spin_until:
                    break
                os.sched_yield()
        deadline = start + timeout_s
        while True:
            remaining = deadline - clock()
            if remaining <= 0:
                return None
            self._set_slice(remaining)
            try:
                return recvfrom(bufsize)
            except BlockingIOError:
                pass
