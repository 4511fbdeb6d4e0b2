"""The MAVLink adapter: transports on one side, the sans-IO link core on the other.

``service(now_us)`` is the scheduler's telemetry task: it drains every transport without
blocking (at most MAX_BYTES_PER_READ each), feeds the bytes to the core on that
transport's channel, lets the core do its timed work on the vehicle clock, then encodes
each channel's outbox and writes it. The tlog records every byte received and the
telemetry of its own channel (a sink transport), so every run is logged with or without a
ground station.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from autopilot.io_worker import IoWorker
from autopilot.link.channel import Channel
from autopilot.link.core import LinkCore
from autopilot.link.ftp import FTP_QUOTA_BYTES
from autopilot.link.tlog import TlogWriter
from autopilot.link.transports import SinkTransport, Transport, parse_link_url
from autopilot.vehicle import Vehicle

__all__ = ["MavlinkAdapter"]


class MavlinkAdapter:
    def __init__(
        self,
        vehicle: Vehicle,
        urls: list[str],
        tlog_path: str | None = None,
        signing_key: bytes | None = None,
        require_signing: bool = False,
        on_params_changed: Callable[[], None] | None = None,
        system_id: int = 1,
        load_report: Callable[[], dict] | None = None,
        ftp_root: Path | None = None,
        io: IoWorker | None = None,
        ftp_quota_bytes: int = FTP_QUOTA_BYTES,
        log_dir: Path | None = None,
    ) -> None:
        self.own_io = io is None  # the daemon passes its IO worker; a bare adapter has its own
        self.io = io if io is not None else IoWorker()
        self.core = LinkCore(
            vehicle,
            system_id=system_id,
            signing_key=signing_key,
            require_signing=require_signing,
            ftp_root=ftp_root,
            on_params_changed=on_params_changed,
            load_report=load_report,
            io=self.io,
            ftp_quota_bytes=ftp_quota_bytes,
            log_dir=log_dir,
        )
        self.tlog = TlogWriter(tlog_path, self.io) if tlog_path else None
        self.links: list[tuple[Transport, Channel]] = []
        self.tlog_channel: Channel | None = self.attach(SinkTransport()) if self.tlog else None
        for url in urls:
            self.attach(parse_link_url(url))

    def attach(self, transport: Transport) -> Channel:
        """Serve one more transport (a memory pair in tests); returns its channel."""
        ch = self.core.open_channel(transport.name)
        self.links.append((transport, ch))
        return ch

    def service(self, now_us: int) -> None:
        core, tlog = self.core, self.tlog
        for transport, ch in self.links:
            data = transport.read()
            if data:
                if tlog:
                    tlog.write(data, now_us)
                core.receive_bytes(ch, data, now_us)
        core.poll(now_us)
        for transport, ch in self.links:
            for frame in ch.drain():
                transport.write(frame)
                if tlog and ch is self.tlog_channel:
                    tlog.write(frame, now_us)
        if tlog:
            tlog.maybe_flush()

    @property
    def rejected(self) -> int:
        return sum(ch.rejected for ch in self.core.channels)

    @property
    def received(self) -> int:
        return sum(ch.received for ch in self.core.channels)

    def names(self) -> list[str]:
        return [transport.name for transport, _ in self.links]

    def close(self) -> None:
        for transport, _ in self.links:
            transport.close()
        self.core.ftp.close()
        if self.tlog:
            self.tlog.close()
        if self.own_io:
            self.io.close()
