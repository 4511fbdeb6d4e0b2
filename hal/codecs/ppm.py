"""The PPM-decoder serial frame (docs/devices.md, section 7: the project's own definition).

    A5 5A | N channels (u8) | seq (u8) | N x uint16 LE pulse width (us) | flags (u8) | CRC (LE)

flags: bit0 failsafe / no signal, bit1 frame lost. The CRC is CRC-16/CCITT-FALSE (poly
0x1021, init 0xFFFF) over N..flags. There is no standard PPM-to-serial format; this is the
one our decoder firmware sends, one frame per PPM frame (~50 Hz).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from hal.codecs._resync import align_to_header

__all__ = ["HEADER", "PpmFrame", "PpmError", "crc16_ccitt_false", "encode", "PpmStreamParser"]

HEADER = b"\xa5\x5a"
MAX_CHANNELS = 16
FLAG_FAILSAFE = 0x01
FLAG_FRAME_LOST = 0x02


class PpmError(ValueError):
    """A PPM frame is invalid; the message says how."""


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@dataclass(frozen=True, slots=True)
class PpmFrame:
    seq: int
    channels_us: tuple[int, ...]
    flags: int = 0

    @property
    def signal(self) -> bool:
        return not self.flags & FLAG_FAILSAFE


def encode(frame: PpmFrame) -> bytes:
    n = len(frame.channels_us)
    if not 1 <= n <= MAX_CHANNELS:
        raise PpmError(f"{n} channels outside 1..{MAX_CHANNELS}")
    body = bytes([n, frame.seq & 0xFF]) + struct.pack(f"<{n}H", *frame.channels_us) + bytes([frame.flags])
    return HEADER + body + struct.pack("<H", crc16_ccitt_false(body))


class PpmStreamParser:
    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad_crc = 0
        self.bytes_discarded = 0

    def feed(self, data: bytes) -> list[PpmFrame]:
        buf = self._buf
        buf += data
        out = []
        while True:
            found, dropped = align_to_header(buf, HEADER)
            self.bytes_discarded += dropped
            if not found:
                break
            if len(buf) < 3:
                break
            n = buf[2]
            if not 1 <= n <= MAX_CHANNELS:
                self.bytes_discarded += 1
                del buf[:1]
                continue
            total = 2 + 2 + 2 * n + 1 + 2
            if len(buf) < total:
                break
            body = bytes(buf[2 : total - 2])
            if crc16_ccitt_false(body) != struct.unpack_from("<H", buf, total - 2)[0]:
                self.bad_crc += 1
                self.bytes_discarded += 1
                del buf[:1]
                continue
            channels = struct.unpack_from(f"<{n}H", body, 2)
            out.append(PpmFrame(body[1], channels, body[-1]))
            del buf[:total]
        return out
