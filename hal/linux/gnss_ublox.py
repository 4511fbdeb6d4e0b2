"""u-blox LEA-6S over UART via pyubx2: configure step by step, then assemble each epoch.

Start-up: UBX-only output at 115200 baud (CFG-PRT; the reply comes at the new baud),
NAV-POSLLH / VELNED / SOL / STATUS every epoch (CFG-MSG), 5 Hz (CFG-RATE 200 ms) and the
airborne <4 g dynamic model (CFG-NAV5). Each step waits for its ACK-ACK; an ACK-NAK or a
silence is a GnssConfigError that names the step. NAV-PVT does not exist on u-blox 6.
An epoch is published when POSLLH, VELNED and SOL with the same iTOW have all arrived.
"""

from __future__ import annotations

import time
from typing import Any

from pyubx2 import SET, UBXMessage, UBXReader

from hal.codecs.ubx_frames import UbxFrameSplitter
from hal.contracts import GnssSample
from hal.mailbox import Latest

__all__ = ["UbloxGnss", "GnssConfigError", "config_steps"]


class GnssConfigError(RuntimeError):
    """A configuration step was refused (ACK-NAK) or never acknowledged."""


def config_steps(baud: int = 115200, rate_hz: float = 5.0) -> list[tuple[str, UBXMessage]]:
    steps = [
        (
            "CFG-PRT UART1 UBX-only",
            UBXMessage(
                "CFG",
                "CFG-PRT",
                SET,
                portID=1,
                reserved2=16,
                charLen=3,
                parity=4,
                nStopBits=0,
                baudRate=baud,
                inUBX=1,
                outUBX=1,
            ),
        )
    ]
    for name in ("NAV-POSLLH", "NAV-VELNED", "NAV-SOL", "NAV-STATUS"):
        msg_id = {"NAV-POSLLH": 0x02, "NAV-VELNED": 0x12, "NAV-SOL": 0x06, "NAV-STATUS": 0x03}[name]
        steps.append(
            (f"CFG-MSG {name} every epoch", UBXMessage("CFG", "CFG-MSG", SET, msgClass=0x01, msgID=msg_id, rateUART1=1))
        )
    steps.append(
        (
            f"CFG-RATE {rate_hz:g} Hz",
            UBXMessage("CFG", "CFG-RATE", SET, measRate=int(1000 / rate_hz), navRate=1, timeRef=1),
        )
    )
    steps.append(("CFG-NAV5 airborne <4g", UBXMessage("CFG", "CFG-NAV5", SET, dyn=1, dynModel=8)))
    return steps


class UbloxGnss:
    """Implements hal.contracts.Gnss. ``port`` is a pyserial Serial (or a test double) with
    read/write/baudrate; ``clock`` the board clock."""

    def __init__(
        self, port, clock, baud: int = 115200, rate_hz: float = 5.0, ack_timeout_s: float = 1.0, configure: bool = True
    ) -> None:
        self.port, self.clock = port, clock
        self._frames = UbxFrameSplitter()
        self._undecodable = 0
        self._epoch: dict[str, Any] = {}  # pyubx2 messages of one epoch, by identity
        self._sample: Latest[GnssSample] = Latest()
        if configure:
            self.configure(baud, rate_hz, ack_timeout_s)

    def configure(self, baud: int, rate_hz: float, ack_timeout_s: float) -> None:
        for i, (step, msg) in enumerate(config_steps(baud, rate_hz)):
            self.port.write(msg.serialize())
            if i == 0 and hasattr(self.port, "baudrate"):
                self.port.baudrate = baud  # CFG-PRT: the receiver answers at the new baud
            self._await_ack(step, msg.msg_cls, msg.msg_id, ack_timeout_s)

    def _await_ack(self, step: str, cls: bytes, msg_id: bytes, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for parsed in self._parse(self.port.read(1024)):
                if (
                    parsed.identity in ("ACK-ACK", "ACK-NAK")
                    and bytes([parsed.clsID]) == cls
                    and bytes([parsed.msgID]) == msg_id
                ):
                    if parsed.identity == "ACK-NAK":
                        raise GnssConfigError(f"u-blox refused step '{step}' (ACK-NAK)")
                    return
            time.sleep(0.005)
        raise GnssConfigError(f"u-blox did not acknowledge step '{step}' within {timeout_s:g} s")

    @property
    def bad_messages(self) -> int:
        return self._frames.oversized + self._undecodable

    def _parse(self, data: bytes) -> list:
        out: list[Any] = []
        for frame in self._frames.feed(data):
            try:
                out.append(UBXReader.parse(frame))
            except Exception:  # pyubx2 raises its own UBX*Error family for a bad checksum or layout
                self._undecodable += 1
        return out

    def poll(self) -> None:
        now = self.clock.now_us()
        for m in self._parse(self.port.read(4096)):
            if m.identity in ("NAV-POSLLH", "NAV-VELNED", "NAV-SOL"):
                if self._epoch and self._epoch.get("iTOW") != m.iTOW:
                    self._epoch = {}
                self._epoch["iTOW"] = m.iTOW
                self._epoch[m.identity] = m
                if all(k in self._epoch for k in ("NAV-POSLLH", "NAV-VELNED", "NAV-SOL")):
                    pos, vel, sol = self._epoch["NAV-POSLLH"], self._epoch["NAV-VELNED"], self._epoch["NAV-SOL"]
                    fix = sol.gpsFix if sol.gpsfixOK else 0
                    self._sample.put(
                        GnssSample(
                            now,
                            pos.lat,
                            pos.lon,
                            pos.hMSL / 1000.0,
                            (vel.velN / 100.0, vel.velE / 100.0, vel.velD / 100.0),
                            fix,
                            sol.numSV,
                            pos.iTOW,
                            pos.hAcc / 1000.0,
                        )
                    )
                    self._epoch = {}

    def read(self) -> GnssSample | None:
        return self._sample.read()
