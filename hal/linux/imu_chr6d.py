"""CHR-6d IMU on a UART (pyserial): configure at start-up, then parse its broadcast."""

from __future__ import annotations

import math

from hal.atmosphere import GRAVITY_MPS2
from hal.codecs import chr6d
from hal.contracts import AhrsSample, ImuSample
from hal.mailbox import Latest

__all__ = ["Chr6dImu"]

CHANNELS = chr6d.CHANNEL_ORDER


class Chr6dImu:
    """Implements hal.contracts.Imu and Ahrs. ``port`` is any object with read/write (a
    pyserial Serial opened with timeout=0, or a test double)."""

    def __init__(self, port, clock, rate_hz: float = 100.0) -> None:
        self.port = port
        self.clock = clock
        self.parser = chr6d.Chr6dStreamParser()
        self._imu: Latest[ImuSample] = Latest()
        self._ahrs: Latest[AhrsSample] = Latest()
        self.failures: list[str] = []
        self.port.write(chr6d.encode_packet(chr6d.set_active_channels(CHANNELS)))
        self.port.write(chr6d.encode_packet(chr6d.set_broadcast_mode(rate_hz)))

    def poll(self) -> None:
        data = self.port.read(4096)
        if not data:
            return
        now = self.clock.now_us()
        for packet in self.parser.feed(data):
            if packet.packet_type == chr6d.PACKET_IDS["SENSOR_DATA"]:
                try:
                    v = chr6d.decode_sensor_data(packet.data).values
                except chr6d.Chr6dError as err:
                    self.failures.append(str(err))
                    continue
                if all(k in v for k in ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")):
                    self._imu.put(
                        ImuSample(
                            now,
                            (v["accel_x"] * GRAVITY_MPS2, v["accel_y"] * GRAVITY_MPS2, v["accel_z"] * GRAVITY_MPS2),
                            (math.radians(v["gyro_x"]), math.radians(v["gyro_y"]), math.radians(v["gyro_z"])),
                        )
                    )
                if "roll" in v and "pitch" in v:
                    self._ahrs.put(AhrsSample(now, math.radians(v["roll"]), math.radians(v["pitch"])))
            elif packet.packet_type == chr6d.PACKET_IDS["COMMAND_FAILED"]:
                self.failures.append(
                    f"CHR-6d refused command 0x{packet.data[0]:02x}" if packet.data else "CHR-6d refused a command"
                )

    def read(self) -> ImuSample | None:
        return self._imu.read()

    def read_ahrs(self) -> AhrsSample | None:
        return self._ahrs.read()
