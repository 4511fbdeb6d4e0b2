"""The lockstep bus wait (hal.udp): spin, then block; never longer than asked."""

import socket
import threading
import time

import pytest

from hal.udp import DatagramReceiver

pytestmark = [pytest.mark.realtime, pytest.mark.xdist_group("cpu")]  # timed to the millisecond (minave check)


@pytest.fixture
def pair():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    yield rx, tx
    rx.close()
    tx.close()


@pytest.mark.parametrize("spin_s", [0.0, 0.001, 0.05])
def test_returns_a_queued_datagram_and_its_sender(pair, spin_s):
    rx, tx = pair
    tx.sendto(b"frame", rx.getsockname())
    data, sender = DatagramReceiver(rx, spin_s).receive(1.0)
    assert data == b"frame" and sender == tx.getsockname()


@pytest.mark.parametrize("spin_s", [0.0, 0.001, 0.5])
def test_gives_up_after_the_timeout_even_while_spinning(pair, spin_s):
    rx, _ = pair
    t0 = time.perf_counter()
    assert DatagramReceiver(rx, spin_s).receive(0.15) is None
    assert 0.15 <= time.perf_counter() - t0 < 0.4


@pytest.mark.parametrize("spin_s", [0.0, 0.002])
def test_wakes_for_a_datagram_that_arrives_after_the_spin(pair, spin_s):
    rx, tx = pair
    timer = threading.Timer(0.05, lambda: tx.sendto(b"late", rx.getsockname()))
    timer.start()
    t0 = time.perf_counter()
    got = DatagramReceiver(rx, spin_s).receive(2.0)
    timer.join()
    assert got is not None and got[0] == b"late"
    assert time.perf_counter() - t0 < 0.5


def test_zero_timeout_only_reads_what_is_queued(pair):
    rx, tx = pair
    receiver = DatagramReceiver(rx, 0.001)
    assert receiver.receive(0.0) is None
    tx.sendto(b"x", rx.getsockname())
    time.sleep(0.01)
    assert receiver.receive(0.0)[0] == b"x"


def test_negative_spin_is_refused(pair):
    with pytest.raises(ValueError, match="negative"):
        DatagramReceiver(pair[0], -1.0)


def test_a_short_timeout_is_kept_to_the_millisecond():
    # A real-time loop polls for the few milliseconds left in its period; a wait rounded up to
    # a scheduler tick (the kernel's SO_RCVTIMEO) would stretch the period.
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    receiver = DatagramReceiver(rx, 0.0)
    waits = []
    for _ in range(7):
        t0 = time.perf_counter()
        receiver.receive(0.002)
        waits.append(time.perf_counter() - t0)
    rx.close()
    assert 0.002 <= sorted(waits)[3] < 0.0039
