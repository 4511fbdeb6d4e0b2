"""CH Robotics CHR-6d IMU serial protocol: a sans-IO codec.

Frame (both directions): 's' 'n' 'p' | packet type | N | N data bytes | checksum, the 16-bit
sum of every preceding byte ('s', 'n', 'p', type and N included), big-endian.
SENSOR_DATA carries the active-channel mask and then each active channel as int16 BE, in
the order of the mask's bits from high to low: pitch, roll, gyro z, y, x, accel z, y, x.

Doubts (docs/devices.md, section 2), kept here and configurable, nowhere else:
  * PACKET_IDS are the CHR-6dm firmware's; the CHR-6d's own numbers were not confirmed.
  * MASK_BYTES: the reference driver reads a 1-byte mask in one place and 2 in another.
  * SCALES: the CHR-6d datasheet (Rev 1.4, SENSOR_DATA) was not available; the defaults are
    the CHR-6dm's published factors and must be checked against the real unit.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from hal.codecs._resync import align_to_header

__all__ = [
    "HEADER",
    "PACKET_IDS",
    "SCALES",
    "Chr6dPacket",
    "Chr6dSensors",
    "Chr6dError",
    "encode_packet",
    "decode_sensor_data",
    "Chr6dStreamParser",
    "set_active_channels",
    "set_broadcast_mode",
    "CHANNEL_ORDER",
    "broadcast_code",
]

HEADER = b"snp"
PACKET_IDS = {
    "SET_ACTIVE_CHANNELS": 0x80,
    "SET_SILENT_MODE": 0x81,
    "SET_BROADCAST_MODE": 0x82,
    "ZERO_RATE_GYROS": 0x87,
    "EKF_RESET": 0x95,
    "GET_DATA": 0x01,
    "COMMAND_COMPLETE": 0xB0,
    "COMMAND_FAILED": 0xB1,
    "BAD_CHECKSUM": 0xB2,
    "BAD_DATA_LENGTH": 0xB3,
    "UNRECOGNIZED_PACKET": 0xB4,
    "BUFFER_OVERFLOW": 0xB5,
    "STATUS_REPORT": 0xB6,
    "SENSOR_DATA": 0xB7,
}
MASK_BYTES = 1
CHANNEL_ORDER = ("pitch", "roll", "gyro_z", "gyro_y", "gyro_x", "accel_z", "accel_y", "accel_x")
SCALES = {  # per LSB; doubt: CHR-6dm values, see module docstring
    "pitch": 0.0109863,
    "roll": 0.0109863,  # degrees
    "gyro_z": 0.01812,
    "gyro_y": 0.01812,
    "gyro_x": 0.01812,  # degrees / s
    "accel_z": 0.106812e-3,
    "accel_y": 0.106812e-3,
    "accel_x": 0.106812e-3,  # g
}
MAX_DATA = 64


class Chr6dError(ValueError):
    """A CHR-6d packet is malformed; the message says how."""


@dataclass(frozen=True, slots=True)
class Chr6dPacket:
    packet_type: int
    data: bytes = b""


@dataclass(frozen=True, slots=True)
class Chr6dSensors:
    """Decoded SENSOR_DATA in engineering units; channels not active are absent."""

    values: dict[str, float] = field(default_factory=dict)


def _checksum(body: bytes) -> int:
    return sum(body) & 0xFFFF


def encode_packet(packet: Chr6dPacket) -> bytes:
    if len(packet.data) > 255:
        raise Chr6dError(f"data of {len(packet.data)} bytes exceeds 255")
    body = HEADER + bytes([packet.packet_type, len(packet.data)]) + packet.data
    return body + struct.pack(">H", _checksum(body))


def set_active_channels(channels: tuple[str, ...]) -> Chr6dPacket:
    mask = 0
    for name in channels:
        if name not in CHANNEL_ORDER:
            raise Chr6dError(f"unknown channel {name!r}; expected {', '.join(CHANNEL_ORDER)}")
        mask |= 1 << (7 - CHANNEL_ORDER.index(name))
    return Chr6dPacket(PACKET_IDS["SET_ACTIVE_CHANNELS"], bytes([mask]))


def broadcast_code(rate_hz: float) -> int:
    """SET_BROADCAST_MODE byte: rate ~= 20 + x * 280 / 255 Hz (20-300 Hz)."""
    if not 20.0 <= rate_hz <= 300.0:
        raise Chr6dError(f"broadcast rate {rate_hz} Hz outside 20..300")
    return int(round((rate_hz - 20.0) * 255.0 / 280.0))


def set_broadcast_mode(rate_hz: float) -> Chr6dPacket:
    return Chr6dPacket(PACKET_IDS["SET_BROADCAST_MODE"], bytes([broadcast_code(rate_hz)]))


def decode_sensor_data(data: bytes) -> Chr6dSensors:
    if len(data) < MASK_BYTES:
        raise Chr6dError("SENSOR_DATA without its channel mask")
    mask = data[0]
    names = [n for i, n in enumerate(CHANNEL_ORDER) if mask & (1 << (7 - i))]
    expected = MASK_BYTES + 2 * len(names)
    if len(data) != expected:
        raise Chr6dError(f"SENSOR_DATA with mask 0x{mask:02x} needs {expected} bytes, got {len(data)}")
    raw = struct.unpack_from(f">{len(names)}h", data, MASK_BYTES)
    return Chr6dSensors({n: r * SCALES[n] for n, r in zip(names, raw, strict=True)})


def encode_sensor_data(values: dict[str, int]) -> bytes:
    """Raw counts -> SENSOR_DATA payload (what the IMU sends; for tests and simulation)."""
    mask = 0
    names = [n for n in CHANNEL_ORDER if n in values]
    for n in names:
        mask |= 1 << (7 - CHANNEL_ORDER.index(n))
    return bytes([mask]) + struct.pack(f">{len(names)}h", *(values[n] for n in names))


@dataclass
class ParserStats:
    packets: int = 0
    bad_checksum: int = 0
    bytes_discarded: int = 0


class Chr6dStreamParser:
    """Finds packets in arbitrary chunks; resynchronises on 'snp' after a bad checksum."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = ParserStats()

    def feed(self, data: bytes) -> list[Chr6dPacket]:
        buf = self._buf
        buf += data
        out = []
        while True:
            found, dropped = align_to_header(buf, HEADER)
            self.stats.bytes_discarded += dropped
            if not found:
                break
            if len(buf) < 5:
                break
            n = buf[4]
            if n > MAX_DATA:
                self.stats.bytes_discarded += 1
                del buf[:1]
                continue
            total = 5 + n + 2
            if len(buf) < total:
                break
            frame = bytes(buf[:total])
            if _checksum(frame[:-2]) != int.from_bytes(frame[-2:], "big"):
                self.stats.bad_checksum += 1
                self.stats.bytes_discarded += 1
                del buf[:1]
                continue
            out.append(Chr6dPacket(frame[3], frame[5 : 5 + n]))
            self.stats.packets += 1
            del buf[:total]
        return out
