"""BMP085 barometer on I2C (smbus2): a non-blocking conversion state machine.

Each ``poll`` advances at most one step: start a temperature conversion, read it after
4.5 ms, start a pressure conversion, read it after its oversampling time, compensate
(hal.codecs.bmp085, the datasheet's integer algorithm) and publish a sample. The loop
never sleeps on the sensor. A reading the codec refuses (a bus error's zeros, a result outside
the chip's range) publishes nothing: the error goes to the board's device-error count and the
next poll starts a new conversion.
"""

from __future__ import annotations

import time

from hal.codecs import bmp085
from hal.contracts import BaroSample
from hal.mailbox import Latest

__all__ = ["Bmp085Baro"]


class Bmp085Baro:
    """Implements hal.contracts.Baro. ``bus`` is an smbus2.SMBus (or a test double)."""

    def __init__(self, bus, clock, oss: int = 1, address: int = bmp085.ADDRESS, now_s=time.monotonic) -> None:
        self.bus, self.clock, self.oss, self.address, self.now_s = bus, clock, oss, address, now_s
        chip = bus.read_byte_data(address, bmp085.REG_CHIP_ID)
        if chip != bmp085.CHIP_ID:
            raise bmp085.Bmp085Error(f"I2C 0x{address:02x}: chip id 0x{chip:02x}, expected 0x55 (BMP085)")
        self.cal = bmp085.Calibration.from_bytes(bytes(bus.read_i2c_block_data(address, bmp085.REG_CALIBRATION, 22)))
        self.state, self.ready_at, self.ut = "idle", 0.0, 0
        self._sample: Latest[BaroSample] = Latest()

    def poll(self) -> None:
        now = self.now_s()
        if now < self.ready_at:
            return
        bus, a = self.bus, self.address
        if self.state == "idle":
            bus.write_byte_data(a, bmp085.REG_CONTROL, bmp085.CMD_TEMPERATURE)
            self.state, self.ready_at = "temperature", now + bmp085.CONVERSION_S["temperature"]
        elif self.state == "temperature":
            msb, lsb = bus.read_i2c_block_data(a, bmp085.REG_RESULT, 2)
            self.ut = (msb << 8) | lsb
            bus.write_byte_data(a, bmp085.REG_CONTROL, bmp085.pressure_command(self.oss))
            self.state, self.ready_at = "pressure", now + bmp085.CONVERSION_S[self.oss]
        else:
            msb, lsb, xlsb = bus.read_i2c_block_data(a, bmp085.REG_RESULT, 3)
            up = ((msb << 16) | (lsb << 8) | xlsb) >> (8 - self.oss)
            self.state = "idle"
            t, p = bmp085.measure(self.cal, self.ut, up, self.oss)
            self._sample.put(BaroSample(self.clock.now_us(), float(p), t / 10.0, bmp085.altitude_m(p)))

    def read(self) -> BaroSample | None:
        return self._sample.read()
