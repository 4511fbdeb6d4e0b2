"""MAVLink FTP (FILE_TRANSFER_PROTOCOL): request payloads in, reply payloads out; the disk
work on the IO worker.

Theory of operation
-------------------
A payload is the 251-byte FTP frame: u16 seq, u8 session, u8 opcode, u8 size, u8
req_opcode, u8 burst_complete, u8 pad, u32 offset, 239 data bytes. Every request gets one
reply (seq + 1, the request's session and opcode echoed in req_opcode, ACK or NAK with an
error byte), except BurstReadFile, which the server answers with a stream of data packets
that ``pump`` releases a bounded number at a time, the last marked burst_complete; a burst
that reaches the end of the file ends with a short packet, or with NAK EOF when the file
ended exactly on a packet.

The loop never waits for the disk: ``handle(payload, owner, now_us)`` checks what it can
without touching a file (the name's syntax, the session table, the quota) and hands
everything that opens, reads, writes, lists, renames, removes or checksums a file to the
IO worker (``autopilot.io_worker``) as one job; ``poll(now_us)`` returns the replies whose
jobs are done, in each client's request order. A burst reads its whole chunk (BURST_PACKETS
packets) in one job and ``pump`` slices it. A CRC32 is computed a chunk at a time. A full
job queue answers NAK FailErrno EBUSY; a write or truncate past ``quota_bytes`` (the
largest file FTP may make; a sparse write at any offset would otherwise make one of any
size) answers NAK FailErrno EFBIG; both are counted and said in a STATUSTEXT (``notices``,
once a second at most). Past MAX_PENDING requests waiting for replies, a request is dropped
as a lost packet (ArduPilot drops what its request queue cannot take).

Names: "/" is the FTP root. ``@PARAM/param.pck`` (``?withdefaults=1``) is a virtual,
read-only file built at open time from the parameter registry (in memory, answered at
once); everything else lives in one directory on disk (the board's /var/lib/minave: logs,
tlogs, parameter and mission files). A name with ``..``, a NUL or a backslash, or one that
resolves (through a symlink) outside that directory, is refused with FileProtected; with no
directory configured only the virtual files exist.

Sessions, as ArduPilot's GCS_FTP: a session belongs to its client (the owner: link
channel, system and component id) under the number the client chose; another client's
number is another session. At most MAX_SESSIONS are open at once. An open on a number the
client already has open answers Fail, before anything is opened (a refused CreateFile never
truncates the file it named). When the table is full, a session idle for SESSION_RECLAIM_S
is closed to make room; one idle for SESSION_KILL_S is closed anyway. ResetSessions closes
the caller's own sessions only.
"""

from __future__ import annotations

import errno
import os
import struct
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from autopilot.io_worker import IoWorker, Ticket

__all__ = [
    "FtpServer",
    "Op",
    "Err",
    "MAX_DATA",
    "MAX_SESSIONS",
    "BURST_PACKETS",
    "FTP_QUOTA_BYTES",
    "MAX_PENDING",
    "SESSION_RECLAIM_S",
    "SESSION_KILL_S",
    "encode",
    "decode",
    "crc32",
]

MAX_DATA = 239
MAX_SESSIONS = 4
BURST_PACKETS = 64  # packets per burst before burst_complete asks the client for more
FTP_QUOTA_BYTES = 64 * 1024 * 1024  # the largest file a client may write
SESSION_RECLAIM_S = 3.0  # an idle session gives its slot to a new one (GCS_FTP's FTP_SESSION_TIMEOUT)
SESSION_KILL_S = 20.0  # an idle session is closed (GCS_FTP's FTP_SESSION_KILL_TIMEOUT)
MAX_PENDING = 64  # requests waiting for their replies; more are dropped, as lost packets
NOTICE_INTERVAL_S = 1.0  # one STATUSTEXT per kind of refusal and second
CRC_CHUNK = 1024 * 1024  # zlib.crc32 and the read both run without the GIL
HEADER = struct.Struct("<HBBBBBBI")


class Op:
    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class Err:
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


@dataclass
class Frame:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes


def decode(payload: bytes) -> Frame:
    seq, session, opcode, size, req, burst, _pad, offset = HEADER.unpack_from(payload)
    body = bytes(payload[HEADER.size : HEADER.size + MAX_DATA])
    return Frame(seq, session, opcode, size, req, burst, offset, body[:size])


def encode(f: Frame) -> bytes:
    data = f.data[:MAX_DATA]
    head = HEADER.pack(f.seq & 0xFFFF, f.session, f.opcode, len(data), f.req_opcode, f.burst_complete, 0, f.offset)
    return head + data.ljust(MAX_DATA, b"\0")


def crc32(data_chunks: Any) -> int:
    """ArduPilot's crc_crc32: the reflected CRC-32 table from a zero seed, no final inversion."""
    crc = 0xFFFFFFFF
    for chunk in data_chunks:
        crc = zlib.crc32(chunk, crc)
    return crc ^ 0xFFFFFFFF


class FtpError(Exception):
    def __init__(self, code: int, errno_value: int = 0) -> None:
        super().__init__(code)
        self.code, self.errno_value = code, errno_value


@dataclass(eq=False)
class Session:
    """One open file. The loop owns the table entry; ``file`` is opened, read, written and
    closed only by IO-worker jobs (in request order, so a read never overtakes its open)."""

    owner: Any
    number: int
    path: str
    writable: bool = False
    snapshot: bytes | None = None  # a virtual file, fixed at open
    last_us: int = 0
    file: IO[bytes] | None = None

    def read(self, offset: int, n: int) -> bytes:
        if self.file is None:
            raise FtpError(Err.FAIL)
        self.file.seek(offset)
        return self.file.read(n)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


@dataclass
class Burst:
    owner: Any
    key: tuple[Any, int]
    seq: int
    offset: int
    packet: int
    data: bytes  # the burst's chunk, read at once: ``pump`` slices it
    left: int = BURST_PACKETS


@dataclass
class Deferred:
    """Disk work for one request: ``work`` on the IO worker; ``finish(value)`` on the loop gives
    the ACK data (None: no reply, a burst); ``undo`` on the loop when it failed or was refused."""

    work: Callable[[], Any]
    finish: Callable[[Any], bytes | None] = lambda value: value
    undo: Callable[[], None] = lambda: None


@dataclass
class Pending:
    owner: Any
    req: Frame
    ticket: Ticket | None = None
    deferred: Deferred | None = None
    replies: list[bytes] = field(default_factory=list)  # when ready without the worker


def _nak(req: Frame, err: Exception) -> bytes:
    if isinstance(err, FtpError):
        data = bytes([err.code, err.errno_value]) if err.code == Err.FAIL_ERRNO else bytes([err.code])
    elif isinstance(err, OSError) and err.errno == errno.ENOENT:
        data = bytes([Err.FILE_NOT_FOUND])
    else:
        data = bytes([Err.FAIL_ERRNO, (getattr(err, "errno", 0) or 0) & 0xFF])
    return encode(Frame(req.seq + 1, req.session, Op.NAK, 0, req.opcode, 0, req.offset, data))


def _ack(req: Frame, data: bytes) -> bytes:
    return encode(Frame(req.seq + 1, req.session, Op.ACK, 0, req.opcode, 0, req.offset, data))


@dataclass
class FtpServer:
    root: Path | None
    virtual: dict[str, Callable[[str], bytes]] = field(default_factory=dict)  # "@PARAM/param.pck" -> build(query)
    io: IoWorker | None = None
    quota_bytes: int = FTP_QUOTA_BYTES
    sessions: dict[tuple[Any, int], Session] = field(default_factory=dict)  # (owner, number)
    bursts: list[Burst] = field(default_factory=list)
    pending: deque[Pending] = field(default_factory=deque)
    notices: deque[str] = field(default_factory=lambda: deque(maxlen=8))  # STATUSTEXT to say
    requests: int = 0
    naks: int = 0
    refused_busy: int = 0
    refused_quota: int = 0
    reclaimed: int = 0
    dropped: int = 0
    _noticed_us: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.root is not None and self.io is None:
            raise ValueError("an FTP root on disk needs the IO worker")
        if not self.quota_bytes > 0:
            raise ValueError(f"FTP quota {self.quota_bytes} bytes must be positive")

    # --- names (no disk: the syntax; ``_disk`` resolves, on the worker only) --------------------
    def _split(self, raw: bytes) -> str:
        name = raw.split(b"\0", 1)[0].decode("utf-8", "replace")
        if "\\" in name or "\ufffd" in name:
            raise FtpError(Err.FILE_PROTECTED)
        return name.strip("/")

    def _virtual_dirs(self) -> set[str]:
        return {key.split("/", 1)[0] for key in self.virtual}

    def _disk(self, name: str) -> Path:
        if self.root is None:
            raise FtpError(Err.FILE_NOT_FOUND)
        parts = [p for p in name.split("/") if p not in ("", ".")]
        if ".." in parts:
            raise FtpError(Err.FILE_PROTECTED)
        root = self.root.resolve()
        path = root.joinpath(*parts)
        resolved = path.resolve()
        if resolved != root and root not in resolved.parents:
            raise FtpError(Err.FILE_PROTECTED)
        return path

    def _writable_name(self, raw: bytes) -> str:
        name = self._split(raw)
        if name.split("/", 1)[0] in self._virtual_dirs():
            raise FtpError(Err.FILE_PROTECTED)
        if self.root is None:
            raise FtpError(Err.FILE_NOT_FOUND)
        return name

    # --- the protocol --------------------------------------------------------------------------
    def handle(self, payload: bytes, owner: Any, now_us: int) -> None:
        """One request from ``owner``; its reply comes from ``poll`` (a burst's data from
        ``pump``)."""
        self.requests += 1
        if len(payload) < HEADER.size:
            return
        if len(self.pending) >= MAX_PENDING:  # a flood behind a long job: dropped, as ArduPilot does
            self.dropped += 1
            return
        self._reap(now_us)
        req = decode(payload)
        entry = Pending(owner, req)
        try:
            outcome = self._dispatch(req, owner, now_us)
        except FtpError as err:
            entry.replies.append(self._refused(req, err))
        else:
            if isinstance(outcome, Deferred):
                assert self.io is not None  # only a root on disk defers, and it has the worker
                ticket = self.io.submit(outcome.work)
                if ticket is None:
                    outcome.undo()
                    self.refused_busy += 1
                    self._notice("FTP busy: request refused", now_us)
                    entry.replies.append(self._refused(req, FtpError(Err.FAIL_ERRNO, errno.EBUSY)))
                else:
                    entry.ticket, entry.deferred = ticket, outcome
            elif outcome is not None:
                entry.replies.append(_ack(req, outcome))
        self.pending.append(entry)

    def poll(self, now_us: int) -> list[tuple[Any, bytes]]:
        """The replies that are ready, as (owner, payload), each owner's in request order."""
        self._reap(now_us)
        out: list[tuple[Any, bytes]] = []
        waiting: set[Any] = set()
        keep: deque[Pending] = deque()
        for entry in self.pending:
            if entry.owner in waiting or (entry.ticket is not None and not entry.ticket.done):
                waiting.add(entry.owner)
                keep.append(entry)
                continue
            if entry.ticket is not None:
                self._finish(entry)
            out.extend((entry.owner, reply) for reply in entry.replies)
        self.pending = keep
        return out

    def _finish(self, entry: Pending) -> None:
        ticket, deferred = entry.ticket, entry.deferred
        assert ticket is not None and deferred is not None
        try:
            if ticket.error is not None:
                raise ticket.error
            data = deferred.finish(ticket.value)
        except Exception as err:  # the job's failure (an FtpError, an OSError...) is its NAK
            deferred.undo()
            entry.replies.append(self._refused(entry.req, err))
            return
        if data is not None:
            entry.replies.append(_ack(entry.req, data))

    def _refused(self, req: Frame, err: Exception) -> bytes:
        self.naks += 1
        return _nak(req, err)

    # --- sessions ------------------------------------------------------------------------------
    def _session(self, req: Frame, owner: Any, now_us: int) -> Session:
        s = self.sessions.get((owner, req.session))
        if s is None:
            raise FtpError(Err.INVALID_SESSION)
        s.last_us = now_us
        return s

    def _new_session(self, s: Session, now_us: int) -> None:
        """Take session number ``s.number`` for ``s.owner``, checked before anything is opened:
        the client numbers its sessions (as ArduPilot's server expects); one it already has
        open answers Fail, which a client's retried open reads as "the first open worked". A
        full table gives the slot of one idle for SESSION_RECLAIM_S."""
        key = (s.owner, s.number)
        if key in self.sessions:
            raise FtpError(Err.FAIL)
        if len(self.sessions) >= MAX_SESSIONS:
            oldest = min(self.sessions, key=lambda k: self.sessions[k].last_us)
            if now_us - self.sessions[oldest].last_us < SESSION_RECLAIM_S * 1e6:
                raise FtpError(Err.NO_SESSIONS_AVAILABLE)
            self.reclaimed += 1
            self._close(oldest)
        s.last_us = now_us
        self.sessions[key] = s

    def _reap(self, now_us: int) -> None:
        for key, s in list(self.sessions.items()):
            if now_us - s.last_us > SESSION_KILL_S * 1e6:
                self.reclaimed += 1
                self._close(key)

    def _close(self, key: tuple[Any, int]) -> None:
        s = self.sessions.pop(key, None)
        self.bursts = [b for b in self.bursts if b.key != key]
        if s is None or s.snapshot is not None:
            return
        if self.io is None or self.io.submit(s.close, essential=True) is None:
            s.close()  # the worker has stopped (the daemon is closing): nothing else uses the file

    def _drop(self, key: tuple[Any, int], s: Session) -> Callable[[], None]:
        """The undo of an open: its table entry goes (if it is still this one)."""

        def undo() -> None:
            if self.sessions.get(key) is s:
                self._close(key)

        return undo

    # --- dispatch ------------------------------------------------------------------------------
    def _dispatch(self, req: Frame, owner: Any, now_us: int) -> bytes | Deferred | None:
        op = req.opcode
        if op == Op.TERMINATE_SESSION:
            self._session(req, owner, now_us)
            self._close((owner, req.session))
            return b""
        if op == Op.RESET_SESSIONS:
            for key in [k for k in self.sessions if k[0] == owner]:
                self._close(key)
            return b""
        if op == Op.LIST_DIRECTORY:
            return self._list(self._split(req.data), req.offset)
        if op == Op.OPEN_FILE_RO:
            return self._open_ro(req, owner, now_us)
        if op in (Op.READ_FILE, Op.BURST_READ_FILE):
            return self._read(req, owner, now_us)
        if op in (Op.CREATE_FILE, Op.OPEN_FILE_WO):
            return self._open_wo(req, owner, now_us)
        if op == Op.WRITE_FILE:
            return self._write(req, owner, now_us)
        if op == Op.TRUNCATE_FILE:
            self._check_quota(req.offset, now_us)
        if op in (Op.REMOVE_FILE, Op.CREATE_DIRECTORY, Op.REMOVE_DIRECTORY, Op.TRUNCATE_FILE):
            return self._file_op(op, self._writable_name(req.data), req.offset)
        if op == Op.RENAME:
            parts = req.data.split(b"\0")
            if len(parts) < 2 or not parts[0] or not parts[1]:
                raise FtpError(Err.INVALID_DATA_SIZE)
            old, new = self._writable_name(parts[0]), self._writable_name(parts[1])

            def rename() -> bytes:
                self._disk(old).rename(self._disk(new))
                return b""

            return Deferred(rename)
        if op == Op.CALC_FILE_CRC32:
            return self._crc(self._split(req.data))
        raise FtpError(Err.UNKNOWN_COMMAND)

    def _notice(self, text: str, now_us: int) -> None:
        last = self._noticed_us.get(text)
        if last is None or now_us - last >= NOTICE_INTERVAL_S * 1e6:
            self._noticed_us[text] = now_us
            self.notices.append(text)

    def _check_quota(self, end: int, now_us: int) -> None:
        if end > self.quota_bytes:
            self.refused_quota += 1
            self._notice(f"FTP: beyond the {self.quota_bytes} byte quota, refused", now_us)
            raise FtpError(Err.FAIL_ERRNO, errno.EFBIG)

    def _open_ro(self, req: Frame, owner: Any, now_us: int) -> bytes | Deferred:
        name = self._split(req.data)
        base, _, query = name.partition("?")
        if base in self.virtual:
            virtual = Session(owner, req.session, name, snapshot=b"")
            self._new_session(virtual, now_us)
            virtual.snapshot = self.virtual[base](query)
            return struct.pack("<I", len(virtual.snapshot))
        if self.root is None:
            raise FtpError(Err.FILE_NOT_FOUND)
        s = Session(owner, req.session, name)
        self._new_session(s, now_us)

        def work() -> int:
            path = self._disk(base)
            if not path.is_file():
                raise FtpError(Err.FILE_NOT_FOUND)
            s.file = open(path, "rb")  # noqa: SIM115 (kept open by the session)
            return os.fstat(s.file.fileno()).st_size

        return Deferred(work, lambda size: struct.pack("<I", size), self._drop((owner, req.session), s))

    def _read(self, req: Frame, owner: Any, now_us: int) -> bytes | Deferred | None:
        s = self._session(req, owner, now_us)
        if s.writable:
            raise FtpError(Err.FAIL)
        packet = min(req.size or MAX_DATA, MAX_DATA)
        n = packet if req.opcode == Op.READ_FILE else packet * BURST_PACKETS
        offset, key = req.offset, (owner, req.session)

        def finish(data: bytes) -> bytes | None:
            if not data:
                raise FtpError(Err.EOF)
            if req.opcode == Op.READ_FILE:
                return data
            self.bursts = [b for b in self.bursts if b.key != key]
            if self.sessions.get(key) is s:
                self.bursts.append(Burst(owner, key, req.seq + 1, offset, packet, data))
            return None

        if s.snapshot is not None:
            return finish(s.snapshot[offset : offset + n])
        return Deferred(lambda: s.read(offset, n), finish)

    def _open_wo(self, req: Frame, owner: Any, now_us: int) -> Deferred:
        name = self._writable_name(req.data)
        s = Session(owner, req.session, name, writable=True)
        self._new_session(s, now_us)  # before anything is opened: a refusal truncates nothing
        create = req.opcode == Op.CREATE_FILE

        def work() -> bytes:
            path = self._disk(name)
            if not create and not path.is_file():
                raise FtpError(Err.FILE_NOT_FOUND)
            s.file = open(path, "wb" if create else "r+b")  # noqa: SIM115 (kept open by the session)
            return b""

        return Deferred(work, undo=self._drop((owner, req.session), s))

    def _write(self, req: Frame, owner: Any, now_us: int) -> Deferred:
        s = self._session(req, owner, now_us)
        if not s.writable:
            raise FtpError(Err.FAIL)
        if len(req.data) != req.size:
            raise FtpError(Err.INVALID_DATA_SIZE)
        self._check_quota(req.offset + req.size, now_us)
        offset, data = req.offset, req.data

        def work() -> bytes:
            if s.file is None:
                raise FtpError(Err.FAIL)
            s.file.seek(offset)
            s.file.write(data)
            s.file.flush()
            return b""

        return Deferred(work)

    def _file_op(self, op: int, name: str, offset: int) -> Deferred:
        def work() -> bytes:
            path = self._disk(name)
            if op == Op.REMOVE_FILE:
                if path.is_dir():
                    raise FtpError(Err.FAIL)
                path.unlink()
            elif op == Op.CREATE_DIRECTORY:
                if path.exists():
                    raise FtpError(Err.FILE_EXISTS)
                path.mkdir()
            elif op == Op.REMOVE_DIRECTORY:
                if not name:
                    raise FtpError(Err.FILE_PROTECTED)
                path.rmdir()
            else:
                if not path.is_file():
                    raise FtpError(Err.FILE_NOT_FOUND)
                os.truncate(path, offset)
            return b""

        return Deferred(work)

    def _crc(self, name: str) -> bytes | Deferred:
        base, _, query = name.partition("?")
        if base in self.virtual:
            return struct.pack("<I", crc32([self.virtual[base](query)]))
        if self.root is None:
            raise FtpError(Err.FILE_NOT_FOUND)

        def work():
            path = self._disk(base)
            if not path.is_file():
                raise FtpError(Err.FILE_NOT_FOUND)
            crc, chunk = 0xFFFFFFFF, bytearray(CRC_CHUNK)
            view = memoryview(chunk)
            with open(path, "rb") as f:
                while n := f.readinto(chunk):
                    crc = zlib.crc32(view[:n], crc)
                    yield  # the worker serves the snapshots waiting between chunks
            return struct.pack("<I", crc ^ 0xFFFFFFFF)

        return Deferred(work)

    def _list(self, name: str, offset: int) -> bytes | Deferred:
        virtual_dirs = self._virtual_dirs()
        if name in virtual_dirs:
            return self._listing(
                sorted(
                    f"F{key.split('/', 1)[1]}\t{len(build(''))}"
                    for key, build in self.virtual.items()
                    if key.startswith(name + "/")
                ),
                offset,
            )
        entries = [f"D{d}" for d in sorted(virtual_dirs)] if not name else []
        if self.root is None:
            if name:
                raise FtpError(Err.FILE_NOT_FOUND)
            return self._listing(entries, offset)
        return Deferred(lambda: entries + self._disk_entries(name), lambda found: self._listing(found, offset))

    def _disk_entries(self, name: str) -> list[str]:
        path = self._disk(name)
        if not path.is_dir():
            raise FtpError(Err.FILE_NOT_FOUND)
        entries = []
        for child in sorted(path.iterdir()):
            try:
                self._disk(f"{name}/{child.name}")
            except FtpError:
                continue  # a symlink out of the root is not shown
            if child.is_dir():
                entries.append(f"D{child.name}")
            elif child.is_file():
                entries.append(f"F{child.name}\t{child.stat().st_size}")
        return entries

    @staticmethod
    def _listing(entries: list[str], offset: int) -> bytes:
        if offset >= len(entries):
            raise FtpError(Err.EOF)
        out = b""
        for entry in entries[offset:]:
            raw = entry.encode("utf-8", "replace") + b"\0"
            if len(out) + len(raw) > MAX_DATA:
                break
            out += raw
        return out

    # --- bursts --------------------------------------------------------------------------------
    def pump(self, owner: Any, budget: int) -> list[bytes]:
        """Up to ``budget`` burst data packets for ``owner``'s sessions, from their chunks."""
        out: list[bytes] = []
        for burst in list(self.bursts):
            if burst.owner != owner:
                continue
            start = burst.offset
            while budget > 0 and burst.left > 0:
                pos = burst.offset - start
                data = burst.data[pos : pos + burst.packet]
                budget -= 1
                burst.left -= 1
                if not data:
                    out.append(
                        encode(
                            Frame(
                                burst.seq,
                                burst.key[1],
                                Op.NAK,
                                0,
                                Op.BURST_READ_FILE,
                                1,
                                burst.offset,
                                bytes([Err.EOF]),
                            )
                        )
                    )
                    burst.left = 0
                    break
                last = burst.left == 0 or len(data) < burst.packet
                out.append(
                    encode(Frame(burst.seq, burst.key[1], Op.ACK, 0, Op.BURST_READ_FILE, int(last), burst.offset, data))
                )
                burst.seq += 1
                burst.offset += len(data)
                if last:
                    burst.left = 0
            burst.data = burst.data[burst.offset - start :]
            if burst.left == 0:
                self.bursts.remove(burst)
            if budget <= 0:
                break
        return out

    def close(self) -> None:
        for key in list(self.sessions):
            self._close(key)
