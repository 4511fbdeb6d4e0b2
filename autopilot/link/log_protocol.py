"""MAVLink log download: the onboard DataFlash logs to a ground station's log page.

Theory of operation
-------------------
After ArduPilot's AP_Logger MAVLink log transfer (what QGroundControl's and Mission Planner's
log pages and MAVProxy's ``log`` module speak). The logs are the numbered ``NNNNNNNN.BIN``
files of the log directory; a ground station knows them by list entry, 1 for the oldest up to
``num_logs`` for the newest, as ArduPilot numbers them (QGroundControl counts on it).

* LOG_REQUEST_LIST(start, end) answers one LOG_ENTRY(id, num_logs, last_log_num, time_utc,
  size) per log in the range (``end`` past the newest means up to the newest); with no logs,
  one LOG_ENTRY with num_logs 0.
* LOG_REQUEST_DATA(id, ofs, count) streams LOG_DATA of DATA_LEN bytes from ``ofs`` over the
  requested range, the last one shorter; a transfer that reaches the end of the log ends with
  a short packet (count 0 when the log ends on a packet boundary, or when ``ofs`` is at or past
  the end), so the client knows it has all of it. A client fills gaps by asking for the missing
  ranges again: a request for the log being sent, on the same channel, queues behind the
  range being sent (up to MAX_QUEUED ranges: MAVProxy asks for up to 20 missing ranges at
  once); a request for another log, or from another channel, replaces the transfer (one at a
  time, as ArduPilot's).
* LOG_ERASE removes every log (and LASTLOG.TXT); refused while armed, as the log being
  written is one of them.
* LOG_REQUEST_END stops the transfer.

The loop never touches the disk: listing the directory, reading a log and erasing run on the
IO worker (``autopilot.io_worker``), one job each; ``poll`` picks up what is done and sends at
most PACKETS_PER_POLL LOG_DATA (and ENTRIES_PER_POLL LOG_ENTRY) per cycle, so a download never
costs the loop its rate: at 100 Hz that is 288 kB/s. A read fetches READ_BYTES ahead in one
job, asked for again when less than two cycles' worth is left. A full job queue drops the
request, as a lost packet (the client asks again); a failed read ends the transfer as at the
end of the log, with a STATUSTEXT.
"""

from __future__ import annotations

import os
import re
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.io_worker import IoWorker, Ticket
from autopilot.link.channel import Channel

if TYPE_CHECKING:
    from autopilot.link.context import LinkContext

__all__ = ["LogProtocol", "LogInfo", "list_logs", "DATA_LEN", "PACKETS_PER_POLL", "ENTRIES_PER_POLL", "READ_BYTES"]

M = mavlink
DATA_LEN = 90  # LOG_DATA's payload
PACKETS_PER_POLL = 32  # LOG_DATA per link cycle
ENTRIES_PER_POLL = 20  # LOG_ENTRY per link cycle
READ_BYTES = 64 * 1024  # one read job's share of a log
MAX_QUEUED = 32  # ranges of the log being sent waiting their turn
LOG_NAME = re.compile(r"^(\d{1,8})\.BIN$", re.IGNORECASE)
LAST_ENTRY = 0xFFFF


@dataclass(frozen=True)
class LogInfo:
    number: int  # the file's number: 00000007.BIN is 7
    path: Path
    size: int
    time_utc: int  # the file's modification time, s since the Unix epoch


def list_logs(folder: Path) -> list[LogInfo]:
    """The logs in ``folder``, oldest (lowest number) first: the list entry of each is its index + 1."""
    logs = []
    for entry in os.scandir(folder):
        match = LOG_NAME.match(entry.name)
        if match and entry.is_file():
            st = entry.stat()
            logs.append(LogInfo(int(match.group(1)), Path(entry.path), st.st_size, int(st.st_mtime)))
    return sorted(logs, key=lambda log: log.number)


@dataclass
class Listing:
    channel: Channel
    start: int
    end: int
    ticket: Ticket | None  # the listing job; None once its entries are queued
    entries: deque[Any] = field(default_factory=deque)


@dataclass
class Transfer:
    channel: Channel
    log_id: int
    ofs: int  # the next byte to send
    remaining: int  # bytes of the requested range still to send
    ticket: Ticket | None
    read_ofs: int = 0  # where the read in flight starts
    buffer: bytes = b""  # read from ``ofs - used`` on
    used: int = 0  # bytes of ``buffer`` already sent (an index: slicing off the front copies the rest)
    at_end: bool = False  # the buffer reaches the end of the log
    queued: deque[tuple[int, int]] = field(default_factory=deque)  # (ofs, count) asked while sending


class LogProtocol:
    def __init__(self, link: LinkContext, folder: Path | None, io: IoWorker | None) -> None:
        if folder is not None and io is None:
            raise ValueError("a log folder on disk needs the IO worker")
        self.link = link
        self.folder = folder
        self.io = io
        self.listing: Listing | None = None
        self.transfer: Transfer | None = None
        self.erase: Ticket | None = None

    # --- in ----------------------------------------------------------------------------------
    def on_request_list(self, ch: Channel, msg: Any, now_us: int) -> None:
        """One LOG_ENTRY per .BIN log in the range, oldest first."""
        folder = self.folder
        if self.io is None or folder is None:  # no log folder: no logs
            self.listing = Listing(ch, msg.start, msg.end, None, deque(_entries([], msg.start, msg.end)))
            return
        ticket = self.io.submit(lambda: list_logs(folder) if folder.is_dir() else [])
        if ticket is not None:  # else the queue is full: lost, as a dropped packet; the client asks again
            self.listing = Listing(ch, msg.start, msg.end, ticket)

    def on_request_data(self, ch: Channel, msg: Any, now_us: int) -> None:
        """LOG_DATA over the range, a bounded number per cycle, read on the IO worker."""
        if self.io is None:  # no log folder: the end of a log that does not exist
            ch.send(M.MAVLink_log_data_message(msg.id, msg.ofs, 0, bytes(DATA_LEN)))
            return
        t = self.transfer
        if t is not None and t.channel is ch and t.log_id == msg.id:
            if len(t.queued) < MAX_QUEUED:
                t.queued.append((msg.ofs, msg.count))
            return
        self.transfer = Transfer(ch, msg.id, msg.ofs, msg.count, None)
        self._read_ahead(self.transfer)
        if self.transfer.ticket is None:
            self.transfer = None  # the queue is full: lost, as a dropped packet; the client asks again

    def on_request_end(self, ch: Channel, msg: Any, now_us: int) -> None:
        """Stops the transfer."""
        self.transfer = None

    def on_erase(self, ch: Channel, msg: Any, now_us: int) -> None:
        """Removes every log, refused while armed."""
        if self.link.vehicle.armed:
            self.link.statustext(M.MAV_SEVERITY_WARNING, "Log erase refused: armed")
            return
        if self.io is None or self.folder is None or self.erase is not None:
            return
        self.transfer = None
        folder = self.folder
        self.erase = self.io.submit(lambda: _erase(folder))

    # --- out ---------------------------------------------------------------------------------
    def poll(self) -> None:
        self._poll_listing()
        self._poll_transfer()
        if self.erase is not None and self.erase.done:
            if self.erase.error is not None:
                self.link.statustext(M.MAV_SEVERITY_WARNING, f"Log erase failed: {self.erase.error}")
            else:
                self.link.statustext(M.MAV_SEVERITY_INFO, f"Logs erased: {self.erase.value}")
            self.erase = None

    def _poll_listing(self) -> None:
        listing = self.listing
        if listing is None:
            return
        if listing.ticket is not None and listing.ticket.done:
            logs = [] if listing.ticket.error is not None else listing.ticket.value
            listing.entries.extend(_entries(logs, listing.start, listing.end))
            listing.ticket = None
        for _ in range(min(ENTRIES_PER_POLL, len(listing.entries))):
            listing.channel.send(listing.entries.popleft())
        if listing.ticket is None and not listing.entries:
            self.listing = None

    def _poll_transfer(self) -> None:
        t = self.transfer
        if t is None:
            return
        ticket = t.ticket
        if ticket is not None and ticket.done:
            t.ticket = None
            if ticket.error is not None:
                if not isinstance(ticket.error, FileNotFoundError):
                    self.link.statustext(M.MAV_SEVERITY_WARNING, f"Log {t.log_id} read failed: {ticket.error}")
                t.at_end = True  # reported as the end of the log, as ArduPilot does
            elif t.read_ofs == t.ofs + len(t.buffer) - t.used:  # else it was read for a range since ended
                size, data = ticket.value
                t.buffer, t.used = t.buffer[t.used :] + data, 0
                t.at_end = t.read_ofs + len(data) >= size
        for _ in range(PACKETS_PER_POLL):
            want = min(DATA_LEN, t.remaining)
            if len(t.buffer) - t.used < want and not t.at_end:
                break  # waiting for the disk
            chunk = t.buffer[t.used : t.used + want]
            t.used += len(chunk)
            t.channel.send(M.MAVLink_log_data_message(t.log_id, t.ofs, len(chunk), chunk.ljust(DATA_LEN, b"\0")))
            t.ofs += len(chunk)
            t.remaining -= len(chunk)
            if len(chunk) < DATA_LEN or t.remaining == 0:
                if not t.queued:
                    self.transfer = None
                    return
                t.ofs, t.remaining = t.queued.popleft()
                t.buffer, t.used, t.at_end = b"", 0, False
                if t.ticket is None:
                    self._read_ahead(t)
        self._read_ahead(t)

    def _read_ahead(self, t: Transfer) -> None:
        ahead = len(t.buffer) - t.used
        if t.ticket is not None or t.at_end or ahead >= 2 * PACKETS_PER_POLL * DATA_LEN:
            return
        folder, log_id, ofs = self.folder, t.log_id, t.ofs + ahead
        n = min(READ_BYTES, t.remaining - ahead)
        if self.io is not None and (n > 0 or not ahead):
            t.read_ofs = ofs
            t.ticket = self.io.submit(lambda: _read(folder, log_id, ofs, n))


def _read(folder: Path | None, log_id: int, ofs: int, n: int) -> tuple[int, bytes]:
    """The log's size and up to ``n`` bytes of it from ``ofs`` (on the IO worker)."""
    logs = list_logs(folder) if folder is not None and folder.is_dir() else []
    if not 1 <= log_id <= len(logs):
        raise FileNotFoundError(f"no log {log_id}")
    with open(logs[log_id - 1].path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if ofs >= size:
            return size, b""
        f.seek(ofs)
        return size, f.read(n)


def _erase(folder: Path) -> int:
    logs = list_logs(folder)
    for log in logs:
        log.path.unlink(missing_ok=True)
    (folder / "LASTLOG.TXT").unlink(missing_ok=True)
    return len(logs)


def _entries(logs: list[LogInfo], start: int, end: int) -> list[Any]:
    n = len(logs)
    if n == 0:
        return [M.MAVLink_log_entry_message(0, 0, 0, 0, 0)]
    first, last = max(start, 1), min(end, n)
    return [
        M.MAVLink_log_entry_message(i, n, n, logs[i - 1].time_utc, logs[i - 1].size) for i in range(first, last + 1)
    ]
