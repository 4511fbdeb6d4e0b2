"""The MAVLink FTP server: request payloads in, reply payloads out, the disk work on the IO
worker (each helper drains it, as the loop's next polls would find the replies)."""

from __future__ import annotations

import errno
import os
import struct
import threading
import time
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.io_worker import IoWorker
from autopilot.link.ftp import (
    BURST_PACKETS,
    MAX_DATA,
    MAX_PENDING,
    MAX_SESSIONS,
    SESSION_KILL_S,
    SESSION_RECLAIM_S,
    Err,
    FtpServer,
    Op,
    decode,
)

GCS = (0, 255, 190)


def req(
    opcode: int, data: bytes = b"", session: int = 0, offset: int = 0, size: int | None = None, seq: int = 7
) -> bytes:
    n = len(data) if size is None else size
    return struct.pack("<HBBBBBBI", seq, session, opcode, n, 0, 0, 0, offset) + data.ljust(239, b"\0")


def replies(server: FtpServer, payload: bytes, owner=GCS, now_us: int = 0) -> list:
    server.handle(payload, owner, now_us)
    if server.io is not None:
        assert server.io.drain(10.0)
    return [(who, decode(p)) for who, p in server.poll(now_us)]


def one(server: FtpServer, payload: bytes, owner=GCS, now_us: int = 0):
    got = replies(server, payload, owner, now_us)
    assert len(got) == 1 and got[0][0] == owner
    return got[0][1]


@pytest.fixture
def io():
    worker = IoWorker()
    yield worker
    worker.close()


@pytest.fixture
def server(tmp_path, io):
    (tmp_path / "log").mkdir()
    (tmp_path / "log" / "flight1.bin").write_bytes(bytes(range(256)) * 40)  # 10240 bytes
    (tmp_path / "exact.bin").write_bytes(b"x" * (MAX_DATA * 3))
    s = FtpServer(tmp_path, {"@PARAM/param.pck": lambda query: b"PCK" + query.encode()}, io=io)
    yield s
    s.close()


def read_all(server: FtpServer, name: str) -> bytes:
    opened = one(server, req(Op.OPEN_FILE_RO, name.encode()))
    assert opened.opcode == Op.ACK
    size = struct.unpack("<I", opened.data)[0]
    out = bytearray()
    while True:
        first = replies(server, req(Op.BURST_READ_FILE, session=opened.session, offset=len(out), size=MAX_DATA))
        packets = [p for _, p in first] + [decode(p) for p in server.pump(GCS, 10_000)]
        for p in packets:
            if p.opcode == Op.NAK:
                assert p.data[0] == Err.EOF
                return bytes(out)
            assert p.offset == len(out)
            out += p.data
        if len(out) >= size and packets[-1].burst_complete:
            return bytes(out)


def test_a_reply_echoes_seq_plus_one_session_and_request_opcode(server):
    r = one(server, req(Op.LIST_DIRECTORY, b"/", seq=41))
    assert (r.seq, r.opcode, r.req_opcode) == (42, Op.ACK, Op.LIST_DIRECTORY)


def test_the_root_lists_the_virtual_param_folder_and_the_files_with_sizes(server):
    entries = one(server, req(Op.LIST_DIRECTORY, b"/")).data.split(b"\0")
    assert b"D@PARAM" in entries and b"Dlog" in entries and b"Fexact.bin\t717" in entries
    assert one(server, req(Op.LIST_DIRECTORY, b"/", offset=99)).data[0] == Err.EOF
    assert one(server, req(Op.LIST_DIRECTORY, b"/nope")).data[0] == Err.FILE_NOT_FOUND


@pytest.mark.parametrize("name", ["log/flight1.bin", "exact.bin"], ids=["uneven-end", "ends-on-a-packet"])
def test_a_burst_read_returns_the_file_in_bounded_bursts(server, tmp_path, name):
    assert read_all(server, name) == (tmp_path / name).read_bytes()


def test_a_burst_ends_with_burst_complete_after_its_packet_count(server):
    (server.root / "big.bin").write_bytes(os.urandom(MAX_DATA * (BURST_PACKETS + 5)))
    opened = one(server, req(Op.OPEN_FILE_RO, b"big.bin"))
    assert replies(server, req(Op.BURST_READ_FILE, session=opened.session, size=MAX_DATA)) == []
    first = [decode(p) for p in server.pump(GCS, 10)]
    assert len(first) == 10 and not any(p.burst_complete for p in first)
    rest = [decode(p) for p in server.pump(GCS, 10_000)]
    assert len(first) + len(rest) == BURST_PACKETS and rest[-1].burst_complete
    assert [p.offset for p in first + rest] == [MAX_DATA * i for i in range(BURST_PACKETS)]
    assert server.pump((0, 254, 1), 100) == []


def test_the_virtual_param_file_takes_its_query(server):
    assert read_all(server, "@PARAM/param.pck?withdefaults=1") == b"PCKwithdefaults=1"


def test_crc32_is_ardupilots_raw_crc(server, tmp_path):
    r = one(server, req(Op.CALC_FILE_CRC32, b"/log/flight1.bin"))
    data = (tmp_path / "log" / "flight1.bin").read_bytes()
    assert struct.unpack("<I", r.data)[0] == zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF


def test_write_rename_truncate_and_remove_within_the_root(server, tmp_path):
    created = one(server, req(Op.CREATE_FILE, b"/notes.txt"))
    assert created.opcode == Op.ACK
    assert one(server, req(Op.WRITE_FILE, b"hello", session=created.session, offset=0)).opcode == Op.ACK
    assert one(server, req(Op.WRITE_FILE, b"!", session=created.session, offset=5)).opcode == Op.ACK
    one(server, req(Op.TERMINATE_SESSION, session=created.session))
    assert (tmp_path / "notes.txt").read_bytes() == b"hello!"
    assert one(server, req(Op.RENAME, b"notes.txt\0kept.txt")).opcode == Op.ACK
    assert one(server, req(Op.TRUNCATE_FILE, b"kept.txt", offset=4)).opcode == Op.ACK
    assert (tmp_path / "kept.txt").read_bytes() == b"hell"
    assert one(server, req(Op.CREATE_DIRECTORY, b"new")).opcode == Op.ACK
    assert one(server, req(Op.CREATE_DIRECTORY, b"new")).data[0] == Err.FILE_EXISTS
    assert one(server, req(Op.REMOVE_DIRECTORY, b"new")).opcode == Op.ACK
    assert one(server, req(Op.REMOVE_FILE, b"kept.txt")).opcode == Op.ACK
    assert one(server, req(Op.REMOVE_FILE, b"kept.txt")).data[0] == Err.FILE_NOT_FOUND


@pytest.mark.parametrize(
    "name",
    [b"../outside.txt", b"log/../../outside.txt", b"link-out/passwd", b"a\\b", b"@PARAM/param.pck"],
    ids=["dotdot", "nested-dotdot", "symlink-out", "backslash", "virtual-is-read-only"],
)
def test_names_outside_the_root_or_read_only_are_protected(server, tmp_path, name):
    (tmp_path / "link-out").symlink_to("/etc")
    for opcode in (Op.CREATE_FILE, Op.REMOVE_FILE, Op.OPEN_FILE_RO if not name.startswith(b"@") else Op.REMOVE_FILE):
        r = one(server, req(opcode, name))
        assert r.opcode == Op.NAK and r.data[0] == Err.FILE_PROTECTED, (opcode, r)
    assert not (tmp_path.parent / "outside.txt").exists()


def test_a_symlink_out_is_not_listed(server, tmp_path):
    (tmp_path / "link-out").symlink_to("/etc")
    assert b"link-out" not in one(server, req(Op.LIST_DIRECTORY, b"/")).data


def test_sessions_are_the_clients_numbers_bounded_and_reset_closes_the_clients_own(server):
    for sid in range(MAX_SESSIONS):
        opened = one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=100 + sid))
        assert opened.opcode == Op.ACK and opened.session == 100 + sid
    assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=100)).data[0] == Err.FAIL  # already open
    assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=7)).data[0] == Err.NO_SESSIONS_AVAILABLE
    assert one(server, req(Op.RESET_SESSIONS)).opcode == Op.ACK
    assert not server.sessions
    assert one(server, req(Op.READ_FILE, session=0, size=10)).data[0] == Err.INVALID_SESSION


def test_an_unknown_opcode_and_a_missing_file_get_their_nak_codes(server):
    assert one(server, req(77)).data[0] == Err.UNKNOWN_COMMAND
    assert one(server, req(Op.OPEN_FILE_RO, b"/log/none.bin")).data[0] == Err.FILE_NOT_FOUND
    assert one(server, req(Op.WRITE_FILE, b"abc", session=0, size=9)).data[0] == Err.INVALID_SESSION


def test_without_a_root_only_the_virtual_files_exist():
    s = FtpServer(None, {"@PARAM/param.pck": lambda q: b"P"})  # no disk: no IO worker either
    assert one(s, req(Op.LIST_DIRECTORY, b"/")).data.split(b"\0")[0] == b"D@PARAM"
    assert one(s, req(Op.OPEN_FILE_RO, b"/etc/passwd")).data[0] == Err.FILE_NOT_FOUND


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(["..", ".", "log", "etc", "", "passwd", "x\\y", "link-out", "~"]), max_size=6))
def test_no_name_reaches_a_file_outside_the_root(tmp_path_factory, parts):
    root = tmp_path_factory.mktemp("ftp")
    (root / "log").mkdir(exist_ok=True)
    if not (root / "link-out").exists():
        (root / "link-out").symlink_to("/etc")
    io = IoWorker()
    s = FtpServer(root, io=io)
    name = "/".join(parts).encode()
    for opcode in (Op.OPEN_FILE_RO, Op.CREATE_FILE, Op.REMOVE_FILE, Op.LIST_DIRECTORY, Op.CALC_FILE_CRC32):
        r = one(s, req(opcode, name))
        for session in s.sessions.values():
            assert session.file is not None, (opcode, name)
            target = session.file.name
            assert os.path.realpath(target).startswith(str(root.resolve())), (opcode, name, target)
        s.close()
        if r.opcode == Op.ACK and opcode == Op.LIST_DIRECTORY:
            assert b"passwd" not in r.data
    io.close()


# --- the disk off the loop ---------------------------------------------------------------------
def test_a_crc_of_a_large_sparse_file_is_computed_off_the_caller(server, tmp_path):
    """A GiB-sized hole took 1.6 s inside one loop cycle when the CRC ran in the handler."""
    size = 1 << 30  # the size that took 1.66 s inside one cycle
    with open(tmp_path / "hole.bin", "wb") as f:
        f.truncate(size)
    t0 = time.perf_counter()
    server.handle(req(Op.CALC_FILE_CRC32, b"/hole.bin"), GCS, 0)
    handled_s = time.perf_counter() - t0
    first_poll = server.poll(0)
    assert handled_s < 0.2 and first_poll == [], (handled_s, first_poll)
    assert server.io.drain(120.0)
    ((owner, payload),) = server.poll(0)
    zeros, expected = bytes(1 << 20), 0xFFFFFFFF
    for _ in range(size >> 20):
        expected = zlib.crc32(zeros, expected)
    assert owner == GCS and struct.unpack("<I", decode(payload).data)[0] == expected ^ 0xFFFFFFFF


def test_a_write_beyond_the_quota_is_refused_with_efbig_and_said(tmp_path, io):
    s = FtpServer(tmp_path, io=io, quota_bytes=1000)
    created = one(s, req(Op.CREATE_FILE, b"big.bin"))
    assert one(s, req(Op.WRITE_FILE, b"x" * 100, session=created.session, offset=900)).opcode == Op.ACK
    for far in (901, 2**31):  # ends past the quota; a sparse offset far beyond it
        r = one(s, req(Op.WRITE_FILE, b"x" * 100, session=created.session, offset=far))
        assert r.opcode == Op.NAK and tuple(r.data) == (Err.FAIL_ERRNO, errno.EFBIG)
    r = one(s, req(Op.TRUNCATE_FILE, b"big.bin", offset=10**9))
    assert r.opcode == Op.NAK and tuple(r.data) == (Err.FAIL_ERRNO, errno.EFBIG)
    one(s, req(Op.TERMINATE_SESSION, session=created.session))
    assert (tmp_path / "big.bin").stat().st_size == 1000
    assert s.refused_quota == 3 and "quota" in s.notices[-1]
    s.close()


def test_a_full_io_queue_refuses_ftp_with_ebusy_and_counts_it(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"a")
    io = IoWorker(depth=1)
    s = FtpServer(tmp_path, io=io)
    gate = threading.Event()
    io.submit(gate.wait)  # the worker is busy with a slow disk
    time.sleep(0.05)
    assert io.submit(gate.wait) is not None  # the queue's one place
    s.handle(req(Op.LIST_DIRECTORY, b"/"), GCS, 0)
    ((_, payload),) = s.poll(0)
    r = decode(payload)
    assert r.opcode == Op.NAK and tuple(r.data) == (Err.FAIL_ERRNO, errno.EBUSY)
    assert s.refused_busy == 1 and io.refused == 1 and s.notices[-1] == "FTP busy: request refused"
    gate.set()
    assert io.drain(5.0)
    assert one(s, req(Op.LIST_DIRECTORY, b"/")).opcode == Op.ACK
    s.close()
    io.close()


def test_a_flood_behind_a_slow_disk_stays_bounded(tmp_path):
    io = IoWorker()
    s = FtpServer(tmp_path, io=io)
    gate, started = threading.Event(), threading.Event()
    io.submit(lambda: (started.set(), gate.wait()))
    assert started.wait(5.0)
    for seq in range(MAX_PENDING + 36):
        s.handle(req(Op.LIST_DIRECTORY, b"/", seq=seq), GCS, 0)
    assert s.poll(0) == []  # the first waits for the disk; the rest wait behind it
    assert len(s.pending) == MAX_PENDING and s.dropped == 36 and s.refused_busy == MAX_PENDING - io.depth
    assert len(s.notices) == 1  # said once, not once per refusal
    gate.set()
    assert io.drain(5.0)
    assert len(s.poll(0)) == MAX_PENDING and not s.pending
    s.close()
    io.close()


def test_each_clients_replies_keep_its_request_order(server):
    """A quick virtual read is not answered before the same client's disk request."""
    server.handle(req(Op.LIST_DIRECTORY, b"/log", seq=1), GCS, 0)
    server.handle(req(Op.CALC_FILE_CRC32, b"@PARAM/param.pck", seq=3), GCS, 0)
    assert server.io.drain(10.0)
    assert [decode(p).seq for _, p in server.poll(0)] == [2, 4]


# --- sessions: whose they are, and when they go -------------------------------------------------
OTHER = (1, 254, 1)


def test_a_refused_create_on_a_busy_session_truncates_nothing(server, tmp_path):
    (tmp_path / "minave.param").write_text("X 1\n" * 300)
    assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=3)).opcode == Op.ACK
    r = one(server, req(Op.CREATE_FILE, b"minave.param", session=3))
    assert r.opcode == Op.NAK and r.data[0] == Err.FAIL
    assert (tmp_path / "minave.param").read_text() == "X 1\n" * 300


def test_a_session_is_its_clients_and_reset_closes_only_the_callers(server):
    mine = one(server, req(Op.OPEN_FILE_RO, b"log/flight1.bin", session=0))
    assert mine.opcode == Op.ACK
    theirs = one(server, req(Op.READ_FILE, session=0, size=10), owner=OTHER)
    assert theirs.opcode == Op.NAK and theirs.data[0] == Err.INVALID_SESSION
    assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=0), owner=OTHER).opcode == Op.ACK
    assert one(server, req(Op.RESET_SESSIONS), owner=OTHER).opcode == Op.ACK
    r = one(server, req(Op.READ_FILE, session=0, size=10))
    assert r.opcode == Op.ACK and r.data == bytes(range(10))
    assert one(server, req(Op.READ_FILE, session=0, size=10), owner=OTHER).data[0] == Err.INVALID_SESSION


def test_abandoned_sessions_are_reclaimed_when_idle_as_ardupilots(server):
    for sid in range(MAX_SESSIONS):  # four clients open and vanish
        assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=sid), owner=(0, 200 + sid, 1)).opcode == Op.ACK
    full = one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=9), now_us=int((SESSION_RECLAIM_S - 0.5) * 1e6))
    assert full.data[0] == Err.NO_SESSIONS_AVAILABLE
    later = int((SESSION_RECLAIM_S + 0.5) * 1e6)
    assert one(server, req(Op.OPEN_FILE_RO, b"exact.bin", session=9), now_us=later).opcode == Op.ACK
    assert len(server.sessions) == MAX_SESSIONS and server.reclaimed == 1
    server.poll(later + int(SESSION_KILL_S * 1e6) + 1)
    assert not server.sessions and server.reclaimed == MAX_SESSIONS + 1
