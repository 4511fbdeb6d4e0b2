"""The client side of MAVLink FTP: what a ground station sends to read a vehicle's file.

Sans-IO apart from a peer that can send a message and wait for one (``FtpPeer``): the ground
station replays (``sitl/runners/gcs_replay.py``), the link bench and the browser view all read files
through ``ftp_read``. Requests are retried ``FTP_RETRIES`` times after ``FTP_TIMEOUT_S`` of
silence (QGroundControl's and MAVProxy's figures), then ``FtpTimeout`` is raised.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["FTP_HEADER", "FTP_TIMEOUT_S", "FtpPeer", "FtpTimeout", "decode_ftp", "ftp_request", "ftp_read", "FtpRead"]

M = mavlink
FTP_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
FTP_TIMEOUT_S = 1.0
FTP_RETRIES = 3
FTP_PAYLOAD = 251
OPEN_FILE_RO, READ_FILE, BURST_READ_FILE, TERMINATE_SESSION, NAK = 4, 5, 15, 1, 129
TARGET = (1, 1)


class FtpPeer(Protocol):
    def send(self, msg: Any) -> None: ...

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None: ...


class FtpTimeout(TimeoutError):
    """The vehicle did not answer an FTP request after the retries."""


def decode_ftp(msg: Any) -> dict[str, Any]:
    raw = bytes(msg.payload)
    seq, session, opcode, size, req, burst, _pad, offset = FTP_HEADER.unpack_from(raw)
    return {
        "seq": seq,
        "session": session,
        "opcode": opcode,
        "size": size,
        "req": req,
        "burst_complete": burst,
        "offset": offset,
        "data": raw[FTP_HEADER.size : FTP_HEADER.size + size],
    }


def ftp_request(
    peer: FtpPeer, seq: int, session: int, opcode: int, data: bytes = b"", offset: int = 0, size: int | None = None
) -> dict[str, Any]:
    """One FTP request, retried on FTP_TIMEOUT_S; returns the decoded reply."""
    payload = FTP_HEADER.pack(seq, session, opcode, len(data) if size is None else size, 0, 0, 0, offset) + data
    for _ in range(FTP_RETRIES):
        peer.send(M.MAVLink_file_transfer_protocol_message(0, *TARGET, payload.ljust(FTP_PAYLOAD, b"\0")))
        reply = peer.recv(
            lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL" and decode_ftp(m)["seq"] == (seq + 1) & 0xFFFF,
            FTP_TIMEOUT_S,
        )
        if reply is not None:
            return decode_ftp(reply)
    raise FtpTimeout(f"FTP opcode {opcode}: no reply")


class FtpRead(NamedTuple):
    data: bytes | None  # the contents; None when the file is not there
    error: int  # the open's NAK error (0: read)
    next_seq: int  # the sequence number the peer's next request must carry


def ftp_read(peer: FtpPeer, name: str, seq: int = 0) -> FtpRead:
    """OpenFileRO + BurstReadFile + TerminateSession, the first request numbered ``seq``."""
    reply = ftp_request(peer, seq, 0, OPEN_FILE_RO, name.encode())
    seq += 1
    if reply["opcode"] == NAK:
        return FtpRead(None, reply["data"][0], seq)
    session = reply["session"]
    size = struct.unpack("<I", reply["data"][:4])[0]
    out = bytearray()
    while len(out) < size:
        payload = FTP_HEADER.pack(seq, session, BURST_READ_FILE, 239, 0, 0, 0, len(out))
        peer.send(M.MAVLink_file_transfer_protocol_message(0, *TARGET, payload.ljust(FTP_PAYLOAD, b"\0")))
        done = False
        while not done:
            msg = peer.recv(
                lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL" and decode_ftp(m)["req"] == BURST_READ_FILE,
                FTP_TIMEOUT_S,
            )
            if msg is None:
                raise FtpTimeout(f"FTP burst read of {name}: silent at offset {len(out)}")
            f = decode_ftp(msg)
            if f["opcode"] == NAK:
                break
            if f["offset"] == len(out):
                out += f["data"]
            done = bool(f["burst_complete"]) or len(out) >= size
        seq += 1
    ftp_request(peer, seq, session, TERMINATE_SESSION)
    return FtpRead(bytes(out), 0, (seq + 1) & 0xFFFF)
