"""The BMP085 barometer's registers: chip id, the calibration EEPROM, conversions and their
timing, with raw UT and UP chosen so that the datasheet's compensation gives back the
simulated temperature and pressure.

A write of 0x2E or 0x34 + (oss << 6) to the control register starts a conversion; its
result appears in 0xF6..0xF8 only after the conversion time (the datasheet's typical, two
thirds of the maximum a driver must wait), before that the registers still hold the previous
result, as on the chip. The calibration is the
datasheet's example. The raw values are found by bisection: the compensated temperature
rises with UT, and at a given UT the compensated pressure rises with UP.
"""

from __future__ import annotations

import struct

from hal.codecs import bmp085

__all__ = ["Bmp085Registers", "DATASHEET_CALIBRATION"]

TYPICAL_OF_MAX = 2.0 / 3.0  # typical conversion time over the datasheet's maximum (3 of 4.5 ms)
DATASHEET_CALIBRATION = struct.pack(">hhhHHHhhhhh", 408, -72, -14383, 32741, 32757, 23153, 6190, 4, -32768, -8711, 2868)


def _bisect(lo: int, hi: int, too_low) -> int:
    while lo < hi:
        mid = (lo + hi) // 2
        if too_low(mid):
            lo = mid + 1
        else:
            hi = mid
    return lo


class Bmp085Registers:
    def __init__(self, calibration: bytes = DATASHEET_CALIBRATION) -> None:
        self.eeprom = calibration
        self.cal = bmp085.Calibration.from_bytes(calibration)
        self.pressure_pa = 101325.0
        self.temp_c = 15.0
        self.result = bytes(3)
        self._pending: tuple[float, bytes] | None = None  # (ready at, result)
        self.conversions = 0

    def set_air(self, pressure_pa: float, temp_c: float) -> None:
        self.pressure_pa, self.temp_c = pressure_pa, temp_c

    def _ut(self) -> int:
        target = round(self.temp_c * 10)
        return _bisect(0, 65535, lambda ut: bmp085.compensate(self.cal, ut, 0, 0)[0] < target)

    def _up(self, ut: int, oss: int) -> int:
        target = round(self.pressure_pa)
        return _bisect(0, (1 << (16 + oss)) - 1, lambda up: bmp085.compensate(self.cal, ut, up, oss)[1] < target)

    def write(self, reg: int, value: int, now_s: float) -> None:
        if reg != bmp085.REG_CONTROL:
            return
        self._settle(now_s)
        ut = self._ut()
        if value == bmp085.CMD_TEMPERATURE:
            result, wait = struct.pack(">H", ut) + b"\0", TYPICAL_OF_MAX * bmp085.CONVERSION_S["temperature"]
        elif value in tuple(bmp085.pressure_command(o) for o in range(4)):
            oss = (value - 0x34) >> 6
            up = self._up(ut, oss) << (8 - oss)
            result, wait = up.to_bytes(3, "big"), TYPICAL_OF_MAX * bmp085.CONVERSION_S[oss]
        else:
            return
        self._pending = (now_s + wait, result)
        self.conversions += 1

    def _settle(self, now_s: float) -> None:
        if self._pending is not None and now_s >= self._pending[0]:
            self.result, self._pending = self._pending[1], None

    def read(self, reg: int, n: int, now_s: float) -> bytes:
        self._settle(now_s)
        if reg == bmp085.REG_CHIP_ID:
            return bytes([bmp085.CHIP_ID])[:n].ljust(n, b"\0")
        if bmp085.REG_CALIBRATION <= reg < bmp085.REG_CALIBRATION + 22:
            start = reg - bmp085.REG_CALIBRATION
            return self.eeprom[start : start + n].ljust(n, b"\0")
        if bmp085.REG_RESULT <= reg < bmp085.REG_RESULT + 3:
            start = reg - bmp085.REG_RESULT
            return self.result[start : start + n].ljust(n, b"\0")
        return bytes(n)
