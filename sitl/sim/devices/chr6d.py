"""The CHR-6d IMU: answers the start-up commands, then broadcasts SENSOR_DATA at its rate.

Commands the driver sends (SET_ACTIVE_CHANNELS, SET_BROADCAST_MODE) are answered with
COMMAND_COMPLETE; anything else it does not know with UNRECOGNIZED_PACKET, a bad checksum
with BAD_CHECKSUM, as the device would. Until broadcast mode is set it stays silent. Values
are quantised with the codec's scale factors (hal.codecs.chr6d.SCALES), saturating at int16.
"""

from __future__ import annotations

import math

from hal.atmosphere import GRAVITY_MPS2
from hal.codecs import chr6d

__all__ = ["Chr6dEmulator"]


def _counts(value: float, scale: float) -> int:
    return max(-32768, min(32767, round(value / scale)))


class Chr6dEmulator:
    def __init__(self) -> None:
        self.parser = chr6d.Chr6dStreamParser()
        self.channels: tuple[str, ...] = ()
        self.broadcasting = False
        self.commands = 0

    def feed(self, data: bytes) -> bytes:
        """The driver's bytes in; the device's replies out."""
        out = b""
        ids = chr6d.PACKET_IDS
        for packet in self.parser.feed(data):
            self.commands += 1
            if packet.packet_type == ids["SET_ACTIVE_CHANNELS"]:
                mask = packet.data[0] if packet.data else 0
                self.channels = tuple(name for bit, name in enumerate(chr6d.CHANNEL_ORDER) if mask & (0x80 >> bit))
                reply = chr6d.Chr6dPacket(ids["COMMAND_COMPLETE"], bytes([packet.packet_type]))
            elif packet.packet_type == ids["SET_BROADCAST_MODE"]:
                self.broadcasting = True
                reply = chr6d.Chr6dPacket(ids["COMMAND_COMPLETE"], bytes([packet.packet_type]))
            else:
                reply = chr6d.Chr6dPacket(ids["UNRECOGNIZED_PACKET"], bytes([packet.packet_type]))
            out += chr6d.encode_packet(reply)
        return out

    def emit(
        self, accel_mps2: tuple[float, float, float], gyro_rads: tuple[float, float, float], roll: float, pitch: float
    ) -> bytes:
        """One SENSOR_DATA packet (empty while not broadcasting)."""
        if not self.broadcasting or not self.channels:
            return b""
        s = chr6d.SCALES
        value = {
            "accel_x": accel_mps2[0] / GRAVITY_MPS2,
            "accel_y": accel_mps2[1] / GRAVITY_MPS2,
            "accel_z": accel_mps2[2] / GRAVITY_MPS2,
            "gyro_x": math.degrees(gyro_rads[0]),
            "gyro_y": math.degrees(gyro_rads[1]),
            "gyro_z": math.degrees(gyro_rads[2]),
            "roll": math.degrees(roll),
            "pitch": math.degrees(pitch),
        }
        counts = {name: _counts(value[name], s[name]) for name in self.channels}
        data = chr6d.encode_sensor_data(counts)
        return chr6d.encode_packet(chr6d.Chr6dPacket(chr6d.PACKET_IDS["SENSOR_DATA"], data))
