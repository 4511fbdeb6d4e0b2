"""The SITL bus datagram: a small envelope around byte-exact MNAV100CA packets.

    offset size  field
    0      4     magic b"MNVB"
    4      1     version (1)
    5      1     flags: bit0 END (last frame of the run), bit1 LOCKSTEP, bit2 TRUTH, bit3 BATTERY,
                 bit4 RELAYS
    6      2     payload length, big-endian
    8      4     frame counter, big-endian (the reply echoes the frame it answers)
    12     8     sim time, microseconds, big-endian
    20     n     payload: concatenated MNAV packets ('S'/'N' from the sim, 'SS' back)

With BATTERY set, a battery record follows the MNAV bytes (2 big-endian doubles: the voltage
and current monitor outputs at the ADC pins, V; the MNAV100CA has no battery sense of its own,
so SITL carries it beside the packets, as the MINAVE I's ADC would). With TRUTH set, the
payload ends with a truth record (12 big-endian doubles: latitude,
longitude deg, altitude MSL m; vel N/E/D m/s; roll, pitch, yaw rad; airspeed m/s; wind N/E m/s) for the SITL switch
that feeds truth to the law; the MNAV bytes before it stay byte-exact.

With RELAYS set (the daemon's reply only), a relay record follows the 'SS' packet: one
big-endian uint16, bit k set while relay k is on. The MNAV100CA has no relay outputs (its 'SS'
frame carries nine servo channels and nothing else), and the MINAVE I drives its relays from
its own GPIO pins (``hal.linux.relay_sysfs_gpio``); SITL carries the board's relays beside the
packet instead, so a DO_SET_RELAY (a release, a camera on a relay) reaches the simulator while
the MNAV bytes stay byte-exact.

Like ArduPilot's SIM_JSON servo packet, the frame counter lets both ends count lost,
duplicated and late datagrams. The codec is sans-IO; sockets live in the backends.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

__all__ = [
    "MAGIC",
    "VERSION",
    "FLAG_END",
    "FLAG_LOCKSTEP",
    "FLAG_TRUTH",
    "Envelope",
    "EnvelopeError",
    "pack_envelope",
    "unpack_envelope",
    "HEADER_LEN",
    "split_truth",
    "split_records",
    "TRUTH",
    "BATTERY",
    "FLAG_BATTERY",
    "FLAG_RELAYS",
    "RELAYS",
    "MAX_RELAYS",
    "relay_mask",
    "split_relays",
]

MAGIC = b"MNVB"
VERSION = 1
FLAG_END = 0x01
FLAG_LOCKSTEP = 0x02
FLAG_TRUTH = 0x04
FLAG_BATTERY = 0x08
TRUTH = struct.Struct(">12d")
FLAG_RELAYS = 0x10
BATTERY = struct.Struct(">2d")
RELAYS = struct.Struct(">H")
MAX_RELAYS = 16  # the record's bits
_HEAD = struct.Struct(">4sBBHIQ")
HEADER_LEN = _HEAD.size
MAX_PAYLOAD = 1024


class EnvelopeError(ValueError):
    """A datagram is not a valid bus envelope; the message says why."""


class Envelope(NamedTuple):
    frame: int
    sim_time_us: int
    payload: bytes
    flags: int = 0


def pack_envelope(env: Envelope) -> bytes:
    if len(env.payload) > MAX_PAYLOAD:
        raise EnvelopeError(f"payload of {len(env.payload)} bytes exceeds {MAX_PAYLOAD}")
    return (
        _HEAD.pack(MAGIC, VERSION, env.flags, len(env.payload), env.frame & 0xFFFFFFFF, env.sim_time_us) + env.payload
    )


def unpack_envelope(datagram: bytes) -> Envelope:
    if len(datagram) < HEADER_LEN:
        raise EnvelopeError(f"datagram of {len(datagram)} bytes is shorter than the header")
    magic, version, flags, length, frame, sim_time_us = _HEAD.unpack_from(datagram)
    if magic != MAGIC:
        raise EnvelopeError(f"bad magic {magic!r}")
    if version != VERSION:
        raise EnvelopeError(f"unsupported bus version {version}")
    if len(datagram) != HEADER_LEN + length:
        raise EnvelopeError(f"payload length {length} does not match datagram ({len(datagram)} bytes)")
    return Envelope(frame, sim_time_us, bytes(datagram[HEADER_LEN:]), flags)


def split_truth(env: Envelope) -> tuple[bytes, tuple[float, ...] | None]:
    """(MNAV bytes, truth record or None) of an envelope's payload."""
    if not env.flags & FLAG_TRUTH:
        return env.payload, None
    if len(env.payload) < TRUTH.size:
        raise EnvelopeError("TRUTH flag set but the payload is shorter than a truth record")
    cut = len(env.payload) - TRUTH.size
    return env.payload[:cut], TRUTH.unpack_from(env.payload, cut)


def split_records(env: Envelope) -> tuple[bytes, tuple[float, float] | None, tuple[float, ...] | None]:
    """(MNAV bytes, battery record or None, truth record or None) of an envelope's payload."""
    payload, truth = split_truth(env)
    if not env.flags & FLAG_BATTERY:
        return payload, None, truth
    if len(payload) < BATTERY.size:
        raise EnvelopeError("BATTERY flag set but the payload is shorter than a battery record")
    cut = len(payload) - BATTERY.size
    volts, amps = BATTERY.unpack_from(payload, cut)
    return payload[:cut], (volts, amps), truth


def relay_mask(states: list[bool] | tuple[bool, ...]) -> int:
    """The relay record's value: bit k for relay k on (at most MAX_RELAYS)."""
    if len(states) > MAX_RELAYS:
        raise EnvelopeError(f"{len(states)} relays exceed the record's {MAX_RELAYS}")
    return sum(1 << k for k, on in enumerate(states) if on)


def split_relays(env: Envelope) -> tuple[bytes, int | None]:
    """(MNAV bytes, relay mask or None) of a reply's payload."""
    if not env.flags & FLAG_RELAYS:
        return env.payload, None
    if len(env.payload) < RELAYS.size:
        raise EnvelopeError("RELAYS flag set but the payload is shorter than a relay record")
    cut = len(env.payload) - RELAYS.size
    (mask,) = RELAYS.unpack_from(env.payload, cut)
    return env.payload[:cut], mask
