"""An in-memory ground station: a pymavlink codec on the far end of a memory transport.

``GroundStation.attach(adapter)`` adds a channel to a running adapter (the daemon's, or one
built on a vehicle in a test) and returns the ground station's end; the adapter's service
call moves the bytes, so protocol tests run in process, on the vehicle clock, with the real
codec on both sides.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.adapter import MavlinkAdapter
from autopilot.link.transports import MemoryTransport

__all__ = ["GroundStation"]


class GroundStation:
    def __init__(self, transport: MemoryTransport, system_id: int = 255, component_id: int = 190) -> None:
        self.transport = transport
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.inbox: deque[Any] = deque(maxlen=100_000)

    @classmethod
    def attach(cls, adapter: MavlinkAdapter, name: str = "memory-gcs", **ids: int) -> GroundStation:
        vehicle_end, gcs_end = MemoryTransport.pair(name)
        adapter.attach(vehicle_end)
        return cls(gcs_end, **ids)

    def send(self, msg: Any) -> None:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.transport.write(data)

    def pump(self) -> list[Any]:
        """Decode what the vehicle sent since the last call; keep it in ``inbox`` too."""
        data = self.transport.read()
        msgs = [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"] if data else []
        self.inbox.extend(msgs)
        return msgs

    def take(self, msg_type: str) -> list[Any]:
        """Remove and return every received message of one type."""
        self.pump()
        found = [m for m in self.inbox if m.get_type() == msg_type]
        self.inbox = deque((m for m in self.inbox if m.get_type() != msg_type), maxlen=self.inbox.maxlen)
        return found
