"""One ground-station channel: its codec (sequence numbers, signing), stream rates and the
per-peer protocol state, plus the bounded outbox the core fills and the adapter empties."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["Channel", "OUTBOX_DEPTH"]

OUTBOX_DEPTH = 4096  # messages; a channel nobody drains drops its oldest


@dataclass
class Channel:
    name: str
    number: int  # MAVLink signing link id
    codec: mavlink.MAVLink
    rates_hz: dict[str, float]
    next_due_us: dict[str, int] = field(default_factory=dict)
    outbox: deque[Any] = field(default_factory=lambda: deque(maxlen=OUTBOX_DEPTH))
    param_queue: deque[int] = field(default_factory=deque)
    transfers: dict[int, Any] = field(default_factory=dict)  # mission type -> its upload in progress
    rejected: int = 0  # frames refused: bad CRC, bad or missing signature, undecodable
    received: int = 0

    @classmethod
    def open(cls, name: str, number: int, system_id: int, rates_hz: dict[str, float]) -> Channel:
        codec = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        codec.robust_parsing = True
        return cls(name, number, codec, dict(rates_hz))

    def send(self, msg: Any) -> None:
        self.outbox.append(msg)

    def encode(self, msg: Any) -> bytes:
        data: bytes = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256
        return data

    def drain(self) -> list[bytes]:
        out = []
        while self.outbox:
            out.append(self.encode(self.outbox.popleft()))
        return out
