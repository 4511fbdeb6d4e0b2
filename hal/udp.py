"""Waiting for the next datagram on a lockstep bus: spin briefly, then block.

Theory of operation
-------------------
In lockstep the simulator and the autopilot take turns: each waits for the other's datagram
on every frame, so the wake-up latency of that wait is paid twice a frame. A blocked process
on Linux needs the scheduler and an inter-processor interrupt to wake; a process that polls
the socket sees the datagram as soon as the kernel queues it. ``DatagramReceiver`` first
polls with non-blocking reads (``MSG_DONTWAIT``) for up to ``spin_s``, yielding the CPU each
time round (``sched_yield``: a spinning waiter never holds a core that another runnable process
could use), and then blocks in ``poll()`` for the rest of the timeout (millisecond resolution,
as Python's own socket timeouts; the kernel's SO_RCVTIMEO rounds up to a scheduler tick, which
would break a real-time loop's period). ``spin_s = 0`` never spins: the choice for many flights
sharing few cores, and for anything in real time.
"""

from __future__ import annotations

import math
import os
import select
import socket
import time

__all__ = ["DatagramReceiver", "LOCKSTEP_SPIN_S"]

LOCKSTEP_SPIN_S = 0.001  # covers a frame's work on the other side; beyond it the wait blocks


class DatagramReceiver:
    def __init__(self, sock: socket.socket, spin_s: float = 0.0, bufsize: int = 4096) -> None:
        if spin_s < 0:
            raise ValueError(f"spin time {spin_s} s is negative")
        self.sock = sock
        self.spin_s = spin_s
        self.bufsize = bufsize
        sock.settimeout(None)  # MSG_DONTWAIT reads never wait; poll() does the waiting
        self._poller = select.poll()
        self._poller.register(sock, select.POLLIN)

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
            if self._poller.poll(math.ceil(remaining * 1000.0)):
                try:
                    return recvfrom(bufsize, socket.MSG_DONTWAIT)
                except BlockingIOError:
                    continue
