"""Every in-process test ends with no IO-worker thread running: a harness the test left open
is closed here, and a worker started some other way must have been closed by its test. The
``gcs`` fixture: a loopback ground station on a daemon of its own, closed after the test."""

from __future__ import annotations

import threading

import pytest

from tests.fakes import OPEN_HARNESSES
from tests.unit.test_link_protocol import Gcs


@pytest.fixture(autouse=True)
def no_io_thread_outlives_its_test():
    yield
    for harness in list(OPEN_HARNESSES):
        harness.close()
    left = [t.name for t in threading.enumerate() if t.name.startswith("minave-io") and t.is_alive()]
    assert not left, f"IO worker threads left running: {left}"


@pytest.fixture
def gcs(tmp_path):
    g = Gcs(tmp_path)
    yield g
    g.close()
