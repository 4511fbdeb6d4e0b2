"""The client side of MAVLink log download: what a ground station sends to list and fetch logs.

Sans-IO apart from a peer that can send a message and wait for one (``LogPeer``: a pymavlink
connection for ``minave log``, the bench's UDP peer). ``log_list`` asks LOG_REQUEST_LIST and
gathers the LOG_ENTRY replies (asking again for the ones lost). ``log_download`` asks for the
whole log, keeps every LOG_DATA by its offset, and when the stream ends or stalls for
GAP_TIMEOUT_S asks for the first missing range alone (the vehicle serves one request at a
time, as ArduPilot does), until every byte of the entry's size is there; STALLS_ALLOWED
stalls in a row without a new byte raise ``LogTimeout``. LOG_REQUEST_END closes it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["LogPeer", "LogEntry", "LogTimeout", "log_list", "log_download", "GAP_TIMEOUT_S", "STALLS_ALLOWED"]

M = mavlink
DATA_LEN = 90
GAP_TIMEOUT_S = 0.5  # silence after which the missing ranges are asked again
LIST_TIMEOUT_S = 1.0
STALLS_ALLOWED = 10
EVERYTHING = 0xFFFFFFFF


class LogPeer(Protocol):
    def send(self, msg: Any) -> None: ...

    def recv(self, accept: Callable[[Any], bool], timeout_s: float) -> Any | None: ...


class LogTimeout(TimeoutError):
    """The vehicle stopped answering the log protocol."""


@dataclass(frozen=True)
class LogEntry:
    id: int
    size: int
    time_utc: int


def log_list(peer: LogPeer, target: tuple[int, int] = (1, 1), tries: int = 3) -> list[LogEntry]:
    """The vehicle's logs, by id; [] when it has none."""
    entries: dict[int, LogEntry] = {}
    count: int | None = None
    for _ in range(tries):
        peer.send(M.MAVLink_log_request_list_message(*target, 0, 0xFFFF))
        while count is None or len(entries) < count:
            msg = peer.recv(lambda m: m.get_type() == "LOG_ENTRY", LIST_TIMEOUT_S)
            if msg is None:
                break
            count = msg.num_logs
            if msg.num_logs:
                entries[msg.id] = LogEntry(msg.id, msg.size, msg.time_utc)
        if count is not None and len(entries) >= count:
            return sorted(entries.values(), key=lambda e: e.id)
    if count is None:
        raise LogTimeout(f"no LOG_ENTRY after {tries} LOG_REQUEST_LIST")
    raise LogTimeout(f"{len(entries)} of {count} LOG_ENTRY after {tries} LOG_REQUEST_LIST")


def log_download(
    peer: LogPeer,
    entry: LogEntry,
    target: tuple[int, int] = (1, 1),
    progress: Callable[[int, int], None] | None = None,
) -> tuple[bytes, int]:
    """The log's bytes and the number of ranges asked again; ``progress(have, size)`` after each packet."""
    size = entry.size
    chunks = -(-size // DATA_LEN)
    data = bytearray(size)
    got: set[int] = set()
    retries, stalls = 0, 0
    asked_end = EVERYTHING  # the end of the range asked for last

    def ask_next_gap() -> int:
        first = next(i for i in range(chunks) if i not in got)
        last = first
        while last + 1 < chunks and last + 1 not in got:
            last += 1
        peer.send(
            M.MAVLink_log_request_data_message(*target, entry.id, first * DATA_LEN, (last + 1 - first) * DATA_LEN)
        )
        return min((last + 1) * DATA_LEN, size)

    peer.send(M.MAVLink_log_request_data_message(*target, entry.id, 0, EVERYTHING))
    while len(got) < chunks:
        msg = peer.recv(lambda m: m.get_type() == "LOG_DATA" and m.id == entry.id, GAP_TIMEOUT_S)
        if msg is None:
            stalls += 1
            if stalls > STALLS_ALLOWED:
                raise LogTimeout(f"log {entry.id}: {len(got)} of {chunks} packets, then silence")
            asked_end, retries = ask_next_gap(), retries + 1
            continue
        index, n = msg.ofs // DATA_LEN, min(msg.count, max(size - msg.ofs, 0))
        if n and msg.ofs % DATA_LEN == 0 and index not in got:
            data[msg.ofs : msg.ofs + n] = bytes(msg.data[:n])
            got.add(index)
            stalls = 0
            if progress is not None:
                progress(min(len(got) * DATA_LEN, size), size)
        ended = msg.count < DATA_LEN or msg.ofs + msg.count >= min(asked_end, size)
        if ended and len(got) < chunks:
            asked_end, retries = ask_next_gap(), retries + 1
    peer.send(M.MAVLink_log_request_end_message(*target))
    return bytes(data), retries
