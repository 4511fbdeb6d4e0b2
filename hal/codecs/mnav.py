"""Crossbow MNAV100CA serial protocol: a sans-IO codec (bytes in, packets out, and back).

Theory of operation
-------------------
Every packet starts 0x55 0x55, then an ASCII type. The checksum is the 16-bit sum of every
byte from the type byte to the last payload byte, sent big-endian in the last two bytes
(docs/devices.md, section 1). Device -> host: 'S' (51 bytes, scaled sensors + 8 PPM/servo
channels) and 'N' (86 bytes, the same plus GPS). Host -> device: 'SS' (24 bytes, 9 servo
channels). The IMU block is big-endian int16, the GPS block little-endian int32 (raw
u-blox style): both orders are kept.

Packets hold the raw integers, so encode(decode(b)) == b byte for byte, including the
undocumented bytes, which are carried through untouched. The type cannot be read from the
type bytes alone: an 'S' packet whose accel-X high byte is 0x53 starts 55 55 53 53 like an
'SS' servo packet, so each direction has its own decoder (``decode_device`` for 'S'/'N',
``decode_host`` for 'SS'), and ``decode`` tells them apart by length. An 'N' packet whose
byte 33 is not 'G' keeps its IMU block: its GPS block is decoded but marked invalid
(``gps_valid``), as is a GPS block of all zeros (the receiver has no fix). ``to_engineering`` /
``from_engineering`` convert with the scale table below. A stream parser for each direction
finds packets in arbitrary chunks: on a bad checksum or an unknown type it drops one byte
and searches for the next header, counting what it discarded; a partial packet waits for
more bytes; its buffer is bounded.

Doubts (docs/devices.md, section 1; kept here and nowhere else):
  * MAG_SCALE: ugear uses 2/32768 Gauss per count; the manual lists +-1 Gauss, which would
    be 1/32768. We follow ugear.
  * SERVO_COUNTS_PER_US: counts = 32768 + (pulse_us - 1500) * 65.536 assumes the full
    uint16 range spans 1000-2000 us; the real counts -> us mapping is unconfirmed.
  * PPM_STATUS_SIGNAL_BIT: the status byte's bits are undocumented. minave's SITL sets bit 0
    when the RC receiver is delivering frames and reads it the same way.
  * The 'N' bytes 31-32 and 62-66 and the 'S' byte 31 are unknown; emitted as zero.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import NamedTuple

from hal.atmosphere import GRAVITY_MPS2
from hal.codecs._resync import align_to_header

__all__ = [
    "HEADER",
    "SENSOR_LEN",
    "GPS_LEN",
    "SERVO_LEN",
    "SCALES",
    "MnavSensors",
    "MnavGps",
    "MnavPacket",
    "MnavServo",
    "MnavError",
    "checksum",
    "encode",
    "decode",
    "DeviceStreamParser",
    "HostStreamParser",
    "pulse_to_counts",
    "counts_to_pulse",
    "PPM_STATUS_SIGNAL_BIT",
    "MAG_SCALE",
    "SERVO_CHANNELS",
    "sensors_from_engineering",
    "to_engineering",
    "Engineering",
    "SERVO_COUNTS_PER_US",
    "decode_device",
    "decode_host",
    "GPS_MARKER",
]

HEADER = b"\x55\x55"
SENSOR_LEN = 51
GPS_LEN = 86
SERVO_LEN = 24
_MAX_BUFFER = 4096

MAG_SCALE = 2.0 / 32768.0  # Gauss per count (doubt: see module docstring)
SCALES = {
    "accel_g": 2.0 / 32768.0,
    "gyro_dps": 200.0 / 32768.0,
    "mag_gauss": MAG_SCALE,
    "temp_c": 200.0 / 32768.0,
    "pressure_alt_m": 10000.0 / 32768.0,
    "airspeed_mps": 80.0 / 32768.0,
}
SERVO_COUNTS_PER_US = 65.536  # doubt: see module docstring
SERVO_CHANNELS = {"aileron": 0, "elevator": 1, "throttle": 2, "rudder": 3}  # ugear's wiring
PPM_STATUS_SIGNAL_BIT = 0x01  # doubt: see module docstring

GPS_MARKER = 0x47  # 'G' at byte 33 of an 'N' packet
_IMU = struct.Struct(">14h")
_GPS = struct.Struct("<6iI")
_CHANNELS = struct.Struct(">8H")
_SERVOS = struct.Struct(">9H")
_CK = struct.Struct(">H")


class MnavError(ValueError):
    """A packet could not be decoded or encoded; the message says which field or byte."""


def checksum(body: bytes) -> int:
    """16-bit sum of the bytes from the type byte up to the last payload byte."""
    return sum(body) & 0xFFFF


class MnavSensors(NamedTuple):
    """The scaled sensor block, raw int16 counts (docs/devices.md, section 1.3)."""

    accel: tuple[int, int, int]
    gyro: tuple[int, int, int]
    mag: tuple[int, int, int]
    temp: tuple[int, int, int]
    pressure_alt: int
    airspeed: int


class MnavGps(NamedTuple):
    """The 'N' packet's GPS block, raw (docs/devices.md, section 1.4)."""

    vel_ned_cmps: tuple[int, int, int]
    lon_e7: int
    lat_e7: int
    alt_mm: int
    tow_ms: int


class MnavPacket(NamedTuple):
    """An 'S' (gps is None) or 'N' sensor packet. ``unknown`` holds the undocumented bytes ('S':
    byte 31; 'N': bytes 31-32 then 62-66); empty means all zero, which is how decode reports them."""

    sensors: MnavSensors
    status: int
    channels: tuple[int, ...]
    gps: MnavGps | None = None
    unknown: bytes = b""
    gps_marker: int = GPS_MARKER  # byte 33 of an 'N' packet as received

    @property
    def kind(self) -> str:
        return "N" if self.gps is not None else "S"

    @property
    def gps_valid(self) -> bool:
        """The GPS block can be used: marked 'G' and not all zero (no fix)."""
        g = self.gps
        return (
            g is not None
            and self.gps_marker == GPS_MARKER
            and not (g.lat_e7 == 0 and g.lon_e7 == 0 and g.alt_mm == 0 and not any(g.vel_ned_cmps))
        )


class MnavServo(NamedTuple):
    """The host's 'SS' servo command: 9 channels of uint16 counts, 32768 = neutral."""

    channels: tuple[int, ...]


_ACCEL = SCALES["accel_g"] * GRAVITY_MPS2  # m/s^2 per count
_GYRO = SCALES["gyro_dps"] * 0.017453292519943295  # rad/s per count
_MAG, _TEMP, _ALT, _SPEED = SCALES["mag_gauss"], SCALES["temp_c"], SCALES["pressure_alt_m"], SCALES["airspeed_mps"]


Vec3 = tuple[float, float, float]


class Engineering(NamedTuple):
    """The sensor block in SI units (and Gauss, Celsius)."""

    accel_mps2: Vec3
    gyro_rads: Vec3
    mag_gauss: Vec3
    temp_c: Vec3
    pressure_alt_m: float
    airspeed_mps: float


def to_engineering(s: MnavSensors) -> Engineering:
    (ax, ay, az), (gx, gy, gz), (mx, my, mz), (t1, t2, t3) = s.accel, s.gyro, s.mag, s.temp
    return Engineering(
        (ax * _ACCEL, ay * _ACCEL, az * _ACCEL),
        (gx * _GYRO, gy * _GYRO, gz * _GYRO),
        (mx * _MAG, my * _MAG, mz * _MAG),
        (t1 * _TEMP, t2 * _TEMP, t3 * _TEMP),
        s.pressure_alt * _ALT,
        s.airspeed * _SPEED,
    )


def _saturate16(n: int) -> int:
    return n if -32768 <= n <= 32767 else (32767 if n > 0 else -32768)


def sensors_from_engineering(
    accel_mps2, gyro_rads, mag_gauss, temp_c, pressure_alt_m: float, airspeed_mps: float
) -> MnavSensors:
    """Quantise engineering values to the nearest count (ties up), saturating at the int16 limits."""
    f = math.floor
    (ax, ay, az), (gx, gy, gz), (mx, my, mz), (t1, t2, t3) = accel_mps2, gyro_rads, mag_gauss, temp_c
    c: tuple[int, ...] = (
        f(ax / _ACCEL + 0.5),
        f(ay / _ACCEL + 0.5),
        f(az / _ACCEL + 0.5),
        f(gx / _GYRO + 0.5),
        f(gy / _GYRO + 0.5),
        f(gz / _GYRO + 0.5),
        f(mx / _MAG + 0.5),
        f(my / _MAG + 0.5),
        f(mz / _MAG + 0.5),
        f(t1 / _TEMP + 0.5),
        f(t2 / _TEMP + 0.5),
        f(t3 / _TEMP + 0.5),
        f(pressure_alt_m / _ALT + 0.5),
        f(max(airspeed_mps, 0.0) / _SPEED + 0.5),
    )
    if min(c) < -32768 or max(c) > 32767:
        c = tuple(map(_saturate16, c))
    return MnavSensors((c[0], c[1], c[2]), (c[3], c[4], c[5]), (c[6], c[7], c[8]), (c[9], c[10], c[11]), c[12], c[13])


def pulse_to_counts(pulse_us: float) -> int:
    return max(0, min(65535, int(round(32768 + (pulse_us - 1500.0) * SERVO_COUNTS_PER_US))))


def counts_to_pulse(counts: int) -> float:
    return 1500.0 + (counts - 32768) / SERVO_COUNTS_PER_US


def _check_u16(values: tuple[int, ...], n: int, what: str) -> None:
    if len(values) != n:
        raise MnavError(f"{what}: expected {n} channels, got {len(values)}")
    for i, v in enumerate(values):
        if not 0 <= v <= 0xFFFF:
            raise MnavError(f"{what}: channel {i} value {v} outside 0..65535")


def _valid_u16(values: tuple[int, ...], n: int) -> bool:
    return len(values) == n and 0 <= min(values) and max(values) <= 0xFFFF


_S_UNKNOWN_ZERO, _N_UNKNOWN_ZERO = bytes(1), bytes(7)
_BYTE = tuple(bytes((i,)) for i in range(256))
_DEVICE_LENGTHS = {0x53: SENSOR_LEN, 0x4E: GPS_LEN}


def encode(packet: MnavPacket | MnavServo) -> bytes:
    if isinstance(packet, MnavServo):
        if not _valid_u16(packet.channels, 9):
            _check_u16(packet.channels, 9, "SS servo packet")
        body = b"SS" + _SERVOS.pack(*packet.channels)
        return HEADER + body + _CK.pack(sum(body) & 0xFFFF)
    if not _valid_u16(packet.channels, 8):
        _check_u16(packet.channels, 8, f"{packet.kind} packet")
    s = packet.sensors
    imu = _IMU.pack(*s.accel, *s.gyro, *s.mag, *s.temp, s.pressure_alt, s.airspeed)
    unknown = packet.unknown
    if packet.gps is None:
        if not unknown:
            unknown = _S_UNKNOWN_ZERO
        elif len(unknown) != 1:
            raise MnavError("S packet: unknown byte 31 must be exactly 1 byte")
        body = b"S" + imu + unknown + _BYTE[packet.status & 0xFF] + _CHANNELS.pack(*packet.channels)
    else:
        if not unknown:
            unknown = _N_UNKNOWN_ZERO
        elif len(unknown) != 7:
            raise MnavError("N packet: unknown bytes 31-32 and 62-66 must be 7 bytes")
        gp = packet.gps
        gps = _GPS.pack(*gp.vel_ned_cmps, gp.lon_e7, gp.lat_e7, gp.alt_mm, gp.tow_ms & 0xFFFFFFFF)
        body = (
            b"N"
            + imu
            + unknown[:2]
            + _BYTE[packet.gps_marker & 0xFF]
            + gps
            + unknown[2:]
            + _BYTE[packet.status & 0xFF]
            + _CHANNELS.pack(*packet.channels)
        )
    return HEADER + body + _CK.pack(sum(body) & 0xFFFF)


def _checked(frame: bytes, kind: str, expected: int) -> None:
    if len(frame) != expected:
        raise MnavError(f"{kind} packet must be {expected} bytes, got {len(frame)}")
    (received,) = _CK.unpack_from(frame, expected - 2)
    computed = sum(frame[2 : expected - 2]) & 0xFFFF
    if received != computed:
        raise MnavError(f"{kind} packet checksum 0x{received:04x} != computed 0x{computed:04x}")


def decode_host(frame: bytes) -> MnavServo:
    """Decode one 'SS' servo packet (host -> device); raises MnavError naming what is wrong."""
    if len(frame) < 5 or frame[:2] != HEADER:
        raise MnavError("packet does not start with 0x55 0x55")
    if frame[2:4] != b"SS":
        raise MnavError(f"type 0x{frame[2]:02x} 0x{frame[3]:02x} is not an 'SS' servo packet")
    _checked(frame, "SS", SERVO_LEN)
    return MnavServo(_SERVOS.unpack_from(frame, 4))


def decode_device(frame: bytes) -> MnavPacket:
    """Decode one 'S' or 'N' sensor packet (device -> host); raises MnavError naming what is wrong."""
    if len(frame) < 5 or frame[:2] != HEADER:
        raise MnavError("packet does not start with 0x55 0x55")
    expected = _DEVICE_LENGTHS.get(frame[2])
    if expected is None:
        raise MnavError(f"unknown packet type 0x{frame[2]:02x}")
    _checked(frame, chr(frame[2]), expected)
    v = _IMU.unpack_from(frame, 3)
    sensors = MnavSensors(v[0:3], v[3:6], v[6:9], v[9:12], v[12], v[13])
    if expected == SENSOR_LEN:
        unknown = frame[31:32]
        return MnavPacket(
            sensors, frame[32], _CHANNELS.unpack_from(frame, 33), None, b"" if unknown == _S_UNKNOWN_ZERO else unknown
        )
    g = _GPS.unpack_from(frame, 34)
    unknown = frame[31:33] + frame[62:67]
    return MnavPacket(
        sensors,
        frame[67],
        _CHANNELS.unpack_from(frame, 68),
        MnavGps(g[0:3], g[3], g[4], g[5], g[6]),
        b"" if unknown == _N_UNKNOWN_ZERO else unknown,
        frame[33],
    )


def decode(frame: bytes) -> MnavPacket | MnavServo:
    """Decode one complete packet of either direction, told apart by length ('SS' is 24 bytes,
    'S' 51, 'N' 86); raises MnavError naming what is wrong."""
    if len(frame) == SERVO_LEN:
        return decode_host(frame)
    return decode_device(frame)


@dataclass
class ParserStats:
    packets: int = 0
    bad_checksum: int = 0
    bad_type: int = 0
    bytes_discarded: int = 0
    overflows: int = 0


class _StreamParser:
    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = ParserStats()
        self.errors: list[str] = []

    def _length_at(self, buf: bytes | bytearray) -> int | None:
        """The packet length the header at the start of ``buf`` announces, None if no valid one."""
        raise NotImplementedError

    def _decode(self, frame: bytes):
        raise NotImplementedError

    def feed(self, data: bytes) -> list:
        """Add bytes; return every complete valid packet found, in order."""
        buf = self._buf
        if not buf and self._length_at(data) == len(data):
            try:  # the common case on a datagram bus: exactly one whole packet
                packet = self._decode(data)
                self.stats.packets += 1
                return [packet]
            except MnavError:
                pass
        buf += data
        out: list = []
        while True:
            found, dropped = align_to_header(buf, HEADER)
            self.stats.bytes_discarded += dropped
            if not found:
                break
            if len(buf) < 4:
                break
            length = self._length_at(buf)
            if length is None:
                self.stats.bad_type += 1
                self.stats.bytes_discarded += 1
                del buf[:1]
                continue
            if len(buf) < length:
                break
            frame = bytes(buf[:length])
            try:
                out.append(self._decode(frame))
                self.stats.packets += 1
                del buf[:length]
            except MnavError as err:
                self.stats.bad_checksum += 1
                self.stats.bytes_discarded += 1
                if len(self.errors) < 16:
                    self.errors.append(str(err))
                del buf[:1]
        if len(buf) > _MAX_BUFFER:
            self.stats.overflows += 1
            self.stats.bytes_discarded += len(buf)
            buf.clear()
        return out


class DeviceStreamParser(_StreamParser):
    """Parses what an MNAV sends: 'S' and 'N' sensor packets."""

    def _length_at(self, buf: bytes | bytearray) -> int | None:
        return _DEVICE_LENGTHS.get(buf[2]) if len(buf) > 3 and buf[0] == buf[1] == 0x55 else None

    def _decode(self, frame: bytes) -> MnavPacket:
        return decode_device(frame)

    def feed(self, data: bytes) -> list[MnavPacket]:
        return super().feed(data)


class HostStreamParser(_StreamParser):
    """Parses what a host sends an MNAV: 'SS' servo packets."""

    def _length_at(self, buf: bytes | bytearray) -> int | None:
        return SERVO_LEN if len(buf) > 3 and buf[0] == buf[1] == 0x55 and buf[2] == buf[3] == 0x53 else None

    def _decode(self, frame: bytes) -> MnavServo:
        return decode_host(frame)

    def feed(self, data: bytes) -> list[MnavServo]:
        return super().feed(data)
