"""MAVLink FTP (FILE_TRANSFER_PROTOCOL), sans-IO: request payloads in, reply payloads out.

Theory of operation
-------------------
A payload is the 251-byte FTP frame: u16 seq, u8 session, u8 opcode, u8 size, u8
req_opcode, u8 burst_complete, u8 pad, u32 offset, 239 data bytes. Every request gets one
reply (seq + 1, the request's session and opcode echoed in req_opcode, ACK or NAK with an
error byte), except BurstReadFile, which the server answers with a stream of data packets
that ``pump`` releases a bounded number at a time (so a download never stalls the loop),
the last marked burst_complete; a burst that reaches the end of the file ends with a short
packet, or with NAK EOF when the file ended exactly on a packet.

Names: "/" is the FTP root. ``@PARAM/param.pck`` (``?withdefaults=1``) is a virtual,
read-only file built at open time from the parameter registry; everything else lives in one
directory on disk (the board's /var/lib/minave: logs, tlogs, parameter and mission files),
where reading, writing, listing, creating and removing work. A name with ``..``, a NUL or a
backslash, or one that resolves (through a symlink) outside that directory, is refused
with FileProtected; with no directory configured only the virtual files exist. At most
MAX_SESSIONS files are open at once, each under the session number its client chose (an
open on a number already open is refused with Fail); ResetSessions closes them all.
"""

from __future__ import annotations

import errno
import os
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

__all__ = ["FtpServer", "Op", "Err", "MAX_DATA", "MAX_SESSIONS", "BURST_PACKETS", "encode", "decode", "crc32"]

MAX_DATA = 239
MAX_SESSIONS = 4
BURST_PACKETS = 64  # packets per burst before burst_complete asks the client for more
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


@dataclass
class Session:
    owner: Any
    path: str
    reader: IO[bytes] | None = None
    snapshot: bytes | None = None  # a virtual file, fixed at open
    writer: IO[bytes] | None = None

    def size(self) -> int:
        if self.snapshot is not None:
            return len(self.snapshot)
        assert self.reader is not None
        return os.fstat(self.reader.fileno()).st_size

    def read(self, offset: int, n: int) -> bytes:
        if self.snapshot is not None:
            return self.snapshot[offset : offset + n]
        assert self.reader is not None
        self.reader.seek(offset)
        return self.reader.read(n)

    def close(self) -> None:
        for f in (self.reader, self.writer):
            if f is not None:
                f.close()


@dataclass
class Burst:
    owner: Any
    session: int
    seq: int
    offset: int
    packet: int
    left: int = BURST_PACKETS


@dataclass
class FtpServer:
    root: Path | None
    virtual: dict[str, Callable[[str], bytes]] = field(default_factory=dict)  # "@PARAM/param.pck" -> build(query)
    sessions: dict[int, Session] = field(default_factory=dict)
    bursts: list[Burst] = field(default_factory=list)
    requests: int = 0
    naks: int = 0

    # --- names -------------------------------------------------------------------------------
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

    def _writable(self, name: str) -> Path:
        if name.split("/", 1)[0] in self._virtual_dirs():
            raise FtpError(Err.FILE_PROTECTED)
        return self._disk(name)

    # --- the protocol --------------------------------------------------------------------------
    def handle(self, payload: bytes, owner: Any) -> list[bytes]:
        """One request; returns its reply (the data of a burst comes from ``pump``)."""
        self.requests += 1
        if len(payload) < HEADER.size:
            return []
        req = decode(payload)
        try:
            reply = self._dispatch(req, owner)
        except FtpError as err:
            self.naks += 1
            data = bytes([err.code, err.errno_value]) if err.code == Err.FAIL_ERRNO else bytes([err.code])
            return [encode(Frame(req.seq + 1, req.session, Op.NAK, 0, req.opcode, 0, req.offset, data))]
        except OSError as err:
            self.naks += 1
            code = Err.FILE_NOT_FOUND if err.errno == errno.ENOENT else Err.FAIL_ERRNO
            data = bytes([code]) if code == Err.FILE_NOT_FOUND else bytes([code, (err.errno or 0) & 0xFF])
            return [encode(Frame(req.seq + 1, req.session, Op.NAK, 0, req.opcode, 0, req.offset, data))]
        if reply is None:
            return []
        return [encode(Frame(req.seq + 1, req.session, Op.ACK, 0, req.opcode, 0, req.offset, reply))]

    def _session(self, req: Frame) -> Session:
        s = self.sessions.get(req.session)
        if s is None:
            raise FtpError(Err.INVALID_SESSION)
        return s

    def _new_session(self, sid: int, s: Session) -> None:
        """Open session ``sid``: the client numbers its sessions (as ArduPilot's server
        expects); one already open answers Fail, which a client's retried open reads as
        "the first open worked"."""
        if sid in self.sessions or len(self.sessions) >= MAX_SESSIONS:
            s.close()
            raise FtpError(Err.FAIL if sid in self.sessions else Err.NO_SESSIONS_AVAILABLE)
        self.sessions[sid] = s

    def _close(self, sid: int) -> None:
        s = self.sessions.pop(sid, None)
        if s is not None:
            s.close()
        self.bursts = [b for b in self.bursts if b.session != sid]

    def _dispatch(self, req: Frame, owner: Any) -> bytes | None:
        op = req.opcode
        if op == Op.TERMINATE_SESSION:
            self._session(req)
            self._close(req.session)
            return b""
        if op == Op.RESET_SESSIONS:
            for sid in list(self.sessions):
                self._close(sid)
            return b""
        if op == Op.LIST_DIRECTORY:
            return self._list(self._split(req.data), req.offset)
        if op == Op.OPEN_FILE_RO:
            return self._open_ro(req, owner)
        if op == Op.READ_FILE:
            s = self._session(req)
            if s.reader is None and s.snapshot is None:
                raise FtpError(Err.FAIL)
            data = s.read(req.offset, min(req.size or MAX_DATA, MAX_DATA))
            if not data:
                raise FtpError(Err.EOF)
            return data
        if op == Op.BURST_READ_FILE:
            s = self._session(req)
            if s.reader is None and s.snapshot is None:
                raise FtpError(Err.FAIL)
            if req.offset >= s.size():
                raise FtpError(Err.EOF)
            packet = min(req.size or MAX_DATA, MAX_DATA)
            self.bursts = [b for b in self.bursts if b.session != req.session]
            self.bursts.append(Burst(owner, req.session, req.seq + 1, req.offset, packet))
            return None
        if op in (Op.CREATE_FILE, Op.OPEN_FILE_WO):
            name = self._split(req.data)
            path = self._writable(name)
            if op == Op.OPEN_FILE_WO and not path.exists():
                raise FtpError(Err.FILE_NOT_FOUND)
            writer = open(path, "wb" if op == Op.CREATE_FILE else "r+b")  # noqa: SIM115 (kept open by the session)
            self._new_session(req.session, Session(owner, name, writer=writer))
            return b""
        if op == Op.WRITE_FILE:
            s = self._session(req)
            if s.writer is None:
                raise FtpError(Err.FAIL)
            if len(req.data) != req.size:
                raise FtpError(Err.INVALID_DATA_SIZE)
            s.writer.seek(req.offset)
            s.writer.write(req.data)
            s.writer.flush()
            return b""
        if op == Op.REMOVE_FILE:
            path = self._writable(self._split(req.data))
            if path.is_dir():
                raise FtpError(Err.FAIL)
            path.unlink()
            return b""
        if op == Op.CREATE_DIRECTORY:
            path = self._writable(self._split(req.data))
            if path.exists():
                raise FtpError(Err.FILE_EXISTS)
            path.mkdir()
            return b""
        if op == Op.REMOVE_DIRECTORY:
            name = self._split(req.data)
            if not name:
                raise FtpError(Err.FILE_PROTECTED)
            self._writable(name).rmdir()
            return b""
        if op == Op.TRUNCATE_FILE:
            path = self._writable(self._split(req.data))
            if not path.is_file():
                raise FtpError(Err.FILE_NOT_FOUND)
            os.truncate(path, req.offset)
            return b""
        if op == Op.RENAME:
            parts = req.data.split(b"\0")
            if len(parts) < 2 or not parts[0] or not parts[1]:
                raise FtpError(Err.INVALID_DATA_SIZE)
            self._writable(self._split(parts[0])).rename(self._writable(self._split(parts[1])))
            return b""
        if op == Op.CALC_FILE_CRC32:
            return struct.pack("<I", self._crc(self._split(req.data)))
        raise FtpError(Err.UNKNOWN_COMMAND)

    def _open_ro(self, req: Frame, owner: Any) -> bytes:
        name = self._split(req.data)
        base, _, query = name.partition("?")
        if base in self.virtual:
            session = Session(owner, name, snapshot=self.virtual[base](query))
        else:
            path = self._disk(base)
            if not path.is_file():
                raise FtpError(Err.FILE_NOT_FOUND)
            session = Session(owner, name, reader=open(path, "rb"))  # noqa: SIM115 (kept open by the session)
        self._new_session(req.session, session)
        return struct.pack("<I", session.size())

    def _crc(self, name: str) -> int:
        base, _, query = name.partition("?")
        if base in self.virtual:
            return crc32([self.virtual[base](query)])
        path = self._disk(base)
        if not path.is_file():
            raise FtpError(Err.FILE_NOT_FOUND)
        with open(path, "rb") as f:
            return crc32(iter(lambda: f.read(65536), b""))

    def _entries(self, name: str) -> list[str]:
        virtual_dirs = self._virtual_dirs()
        if name in virtual_dirs:
            return sorted(
                f"F{key.split('/', 1)[1]}\t{len(build(''))}"
                for key, build in self.virtual.items()
                if key.startswith(name + "/")
            )
        entries = [f"D{d}" for d in sorted(virtual_dirs)] if not name else []
        if self.root is None:
            if name:
                raise FtpError(Err.FILE_NOT_FOUND)
            return entries
        path = self._disk(name)
        if not path.is_dir():
            raise FtpError(Err.FILE_NOT_FOUND)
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

    def _list(self, name: str, offset: int) -> bytes:
        entries = self._entries(name)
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
        """Up to ``budget`` burst data packets for ``owner``'s sessions."""
        out: list[bytes] = []
        for burst in list(self.bursts):
            if burst.owner != owner:
                continue
            session = self.sessions.get(burst.session)
            if session is None:
                self.bursts.remove(burst)
                continue
            while budget > 0 and burst.left > 0:
                data = session.read(burst.offset, burst.packet)
                budget -= 1
                burst.left -= 1
                if not data:
                    out.append(
                        encode(
                            Frame(
                                burst.seq,
                                burst.session,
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
                    encode(
                        Frame(burst.seq, burst.session, Op.ACK, 0, Op.BURST_READ_FILE, int(last), burst.offset, data)
                    )
                )
                burst.seq += 1
                burst.offset += len(data)
                if last:
                    burst.left = 0
            if burst.left == 0:
                self.bursts.remove(burst)
            if budget <= 0:
                break
        return out

    def close(self) -> None:
        for sid in list(self.sessions):
            self._close(sid)
