"""The IO worker, and the daemon's loop that never waits for a disk through it."""

from __future__ import annotations

import os
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.io_worker import PRIORITY_BELOW_LOOP, STEP_REST_RATIO, Appender, IoWorker
from autopilot.link.loopback import GroundStation
from tests.fakes import Harness

M = mavlink


def test_a_storm_of_snapshots_for_one_file_is_one_write_of_the_latest():
    io = IoWorker()
    gate, started, written = threading.Event(), threading.Event(), []
    io.submit(lambda: (started.set(), gate.wait()))  # the disk is slow: the snapshots pile up behind it
    assert started.wait(5.0)
    for i in range(50):
        io.put_latest("params", lambda i=i: written.append(i))
    io.put_latest("state", lambda: written.append("state"))
    gate.set()
    assert io.drain(5.0)
    assert written == [49, "state"] and io.coalesced == 49 and io.written == 2
    io.close()


def test_a_full_job_queue_refuses_and_counts_but_essential_work_is_taken():
    io = IoWorker(depth=2)
    gate, started = threading.Event(), threading.Event()
    io.submit(lambda: (started.set(), gate.wait()))
    assert started.wait(5.0)  # the worker is in the slow job; the queue is empty
    queued = [io.submit(lambda: 1), io.submit(lambda: 2)]
    assert io.submit(lambda: 3) is None and io.refused == 1
    closing = io.submit(lambda: "closed", essential=True)
    gate.set()
    assert io.drain(5.0)
    assert [t.value for t in queued if t is not None] == [1, 2] and closing is not None and closing.value == "closed"
    io.close()


def test_a_long_job_runs_in_steps_with_the_snapshots_written_between_them():
    io = IoWorker()
    order: list[str] = []
    release = threading.Event()

    def crc_like():
        for n in range(3):
            order.append(f"chunk{n}")
            if n == 0:
                release.wait(5.0)
            yield
        return "crc"

    ticket = io.submit(crc_like)
    while not order:
        pass
    io.put_latest("state", lambda: order.append("state"))
    release.set()
    assert io.drain(5.0)
    assert ticket is not None and ticket.value == "crc"
    assert order == ["chunk0", "state", "chunk1", "chunk2"]
    io.close()


def test_a_long_job_rests_between_its_steps_taking_half_a_core_at_most():
    io = IoWorker()
    busy_s = []

    def burn():
        for _ in range(4):
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 0.02:
                pass
            busy_s.append(time.perf_counter() - t0)
            yield

    t0 = time.monotonic()
    io.submit(burn)
    assert io.drain(10.0)
    assert time.monotonic() - t0 >= (1.0 + STEP_REST_RATIO) * sum(busy_s) * 0.95
    io.close()


def test_a_failed_write_or_job_is_counted_and_kept_for_the_loop():
    io = IoWorker()

    def full_disk() -> None:
        raise OSError(28, "No space left on device")

    io.put_latest("minave.param", full_disk)
    ticket = io.submit(full_disk)
    assert io.drain(5.0)
    assert io.failed == 1 and io.take_failures() == ["minave.param: [Errno 28] No space left on device"]
    assert ticket is not None and ticket.done and isinstance(ticket.error, OSError)
    assert io.take_failures() == []
    io.close()


def test_close_writes_what_is_pending_and_stops_the_thread():
    io = IoWorker(name="minave-io-close-test")
    written: list[int] = []
    for i in range(3):
        io.put_latest(i, lambda i=i: written.append(i))
    assert io.close()
    assert written == [0, 1, 2]
    assert not any(t.name == "minave-io-close-test" for t in threading.enumerate())
    io.put_latest("late", lambda: written.append(99))  # refused once closed, never run
    assert io.refused == 1 and written == [0, 1, 2]


def test_a_worker_with_no_work_starts_no_thread():
    io = IoWorker(name="minave-io-idle-test")
    assert not any(t.name == "minave-io-idle-test" for t in threading.enumerate())
    assert io.drain(0.1) and io.close()


def test_a_log_is_appended_by_the_worker_in_order_one_hand_over_at_a_time(tmp_path):
    io = IoWorker()
    gate, started = threading.Event(), threading.Event()
    log = Appender(io, tmp_path / "onboard.csv", limit=30)
    io.submit(lambda: (started.set(), gate.wait()))  # a slow disk
    assert started.wait(5.0)
    log.write(b"row1\n")
    log.flush()  # handed over: waits behind the slow job
    for n in range(2, 12):
        log.write(b"row%d\n" % n)
        log.flush()  # the first is still in flight: kept here
    assert (tmp_path / "onboard.csv").read_bytes() == b""
    gate.set()
    log.close()
    assert io.drain(5.0)
    kept = b"".join(b"row%d\n" % n for n in range(7, 12))  # the 30-byte buffer kept the newest rows
    assert (tmp_path / "onboard.csv").read_bytes() == b"row1\n" + kept
    assert log.dropped == sum(len(b"row%d\n" % n) for n in range(2, 7))
    io.close()


def _record_disk_calls(monkeypatch) -> list[tuple[str, str]]:
    calls: list[tuple[str, str]] = []
    for name in ("fsync", "replace"):
        real = getattr(os, name)

        def spy(*args, _real=real, _name=name, **kwargs):
            calls.append((_name, threading.current_thread().name))
            return _real(*args, **kwargs)

        monkeypatch.setattr(os, name, spy)
    return calls


def test_a_param_set_storm_does_no_fsync_in_the_loop(tmp_path, monkeypatch):
    """50 PARAM_SETs in one cycle were 100 fsyncs inside it (46-113 ms)."""
    param_file = tmp_path / "minave.param"
    h = Harness({"params": {"file": str(param_file)}})
    gcs = GroundStation.attach(h.daemon.adapter)
    try:
        h.run(1.0)
        calls = _record_disk_calls(monkeypatch)
        for i in range(50):
            gcs.send(M.MAVLink_param_set_message(1, 1, b"LYA_K_S", 1.0 + i / 64, M.MAV_PARAM_TYPE_REAL32))
        h.daemon.scheduler.run_due(h.now_us + 10_000)  # the cycle that handles all 50
        in_loop = [c for c in calls if c[1] == threading.current_thread().name]
        assert in_loop == [], in_loop
        assert h.daemon.io.drain(5.0)
        assert any(name == "fsync" for name, _ in calls)  # the worker made it durable
        assert "LYA_K_S 1.765625\n" in param_file.read_text()
    finally:
        h.close()


def test_the_restart_state_mission_and_rally_are_saved_off_the_loop(tmp_path, monkeypatch):
    from autopilot.mission import Frame, Mission, MissionItem
    from autopilot.vehicle.rally import RALLY_POINT

    files = {name: tmp_path / name for name in ("state.json", "mission.waypoints", "rally.waypoints")}
    h = Harness(
        {
            "vehicle": {
                "state_file": str(files["state.json"]),
                "mission_file": str(files["mission.waypoints"]),
                "rally_file": str(files["rally.waypoints"]),
            }
        }
    )
    try:
        h.run(1.0)
        calls = _record_disk_calls(monkeypatch)
        main = threading.current_thread().name
        lat, lon = (round(x * 1e7) for x in h.latlon(500.0, 0.0))
        h.vehicle.load_mission(
            Mission.from_items(
                [
                    MissionItem(0, 16, 0, lat_e7=lat, lon_e7=lon, alt_m=0.0),
                    MissionItem(1, 16, 3, lat_e7=lat, lon_e7=lon, alt_m=100.0),
                ]
            )
        )
        h.vehicle.load_rally(
            [MissionItem(0, RALLY_POINT, Frame.GLOBAL_RELATIVE_ALT_INT, lat_e7=lat, lon_e7=lon, alt_m=70)]
        )
        for _ in range(150):  # 1.5 s: the restart state is saved at 2 Hz
            h.null.clock.advance(0.01)
            h.world.step(h.null.servos.pulses_us, 0.01)
            h.world.publish(h.null)
            h.daemon.scheduler.run_due(h.now_us)
        assert [c for c in calls if c[1] == main] == []
        assert h.daemon.io.drain(5.0)
        assert all(path.exists() for path in files.values())
        assert {c[1] for c in calls} == {h.daemon.io.name}
    finally:
        h.close()


def test_the_worker_runs_below_the_loops_fifo_priority_or_on_the_default_scheduler():
    """A worker on the loop's own FIFO priority would never yield to it; one on the default
    scheduler under a FIFO loop is descheduled while holding the interpreter lock."""
    policy = lambda: (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)  # noqa: E731
    plain = IoWorker()
    plain.start()  # from a loop on the default scheduler
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))  # the loop, as on the board
    except PermissionError:
        plain.close()
        pytest.skip("SCHED_FIFO needs CAP_SYS_NICE")
    try:
        below = IoWorker()
        below.start()
        got = [w.submit(policy) for w in (below, plain)]
        assert below.drain(5.0) and plain.drain(5.0)
        assert [t.value for t in got if t is not None] == [
            (os.SCHED_FIFO, 20 - PRIORITY_BELOW_LOOP),
            (os.SCHED_OTHER, 0),
        ]
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        below.close()
        plain.close()


def test_a_save_that_fails_is_said_and_the_loop_goes_on(tmp_path):
    (tmp_path / "not-a-folder").write_text("")
    h = Harness({"params": {"file": str(tmp_path / "not-a-folder" / "minave.param")}})
    gcs = GroundStation.attach(h.daemon.adapter)
    try:
        h.run(1.0)
        gcs.send(M.MAVLink_param_set_message(1, 1, b"LYA_K_S", 1.5, M.MAV_PARAM_TYPE_REAL32))
        h.run(1.5)
        assert any(text.startswith("Storage: ") for text in h.events), h.events
        assert h.daemon.io.failed == 1 and not h.vehicle.fault_counts
    finally:
        h.close()


def test_an_ftp_crc_of_a_large_sparse_file_does_not_hold_up_a_cycle(tmp_path):
    """A 1 GiB hole's CRC took one 10 ms cycle to 1656 ms when FTP ran it in the handler."""
    from autopilot.link.ftp import Frame, Op, decode, encode

    with open(tmp_path / "hole.bin", "wb") as f:
        f.truncate(1 << 30)
    h = Harness({"link": {"urls": [], "ftp_root": str(tmp_path)}})
    gcs = GroundStation.attach(h.daemon.adapter)
    try:
        h.run(1.0)
        name = b"/hole.bin"
        request = encode(Frame(41, 0, Op.CALC_FILE_CRC32, len(name), 0, 0, 0, name))
        gcs.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, request))
        h.null.clock.advance(0.01)
        t0 = time.perf_counter()
        h.daemon.scheduler.run_due(h.now_us)
        cycle_s = time.perf_counter() - t0
        assert cycle_s < 0.25, cycle_s
        assert h.daemon.io.drain(120.0)
        h.run(0.02)
        (reply,) = [decode(bytes(m.payload)) for m in gcs.take("FILE_TRANSFER_PROTOCOL")]
        assert (reply.seq, reply.opcode, len(reply.data)) == (42, Op.ACK, 4)
    finally:
        h.close()
