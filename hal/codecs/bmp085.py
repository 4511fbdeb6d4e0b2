"""Bosch BMP085 barometer: registers and the datasheet's integer compensation.

The compensation is the datasheet's algorithm step by step with Python integers; "/" in the
datasheet is done with floor division, which reproduces the datasheet's worked example
(T = 150, i.e. 15.0 degC, and p = 69964 Pa). No library implements this for the BMP085.

A raw reading of all zeros or all ones is a bus error, not air (a read of zeros compensates to
256 808 Pa, 1.7 km below sea level), and a result outside the chip's operating range
(300-1100 hPa, -40..85 degC) is no reading either: both raise ``Bmp085Error``, as does a
calibration that would divide by zero. ``measure`` is what a driver calls: those checks around
``compensate``, the bare arithmetic (which a register model inverts by bisection).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from hal.atmosphere import P0_PA, pressure_altitude_m

__all__ = [
    "ADDRESS",
    "CHIP_ID",
    "Calibration",
    "compensate",
    "measure",
    "altitude_m",
    "CMD_TEMPERATURE",
    "pressure_command",
    "CONVERSION_S",
    "Bmp085Error",
]

ADDRESS = 0x77
CHIP_ID = 0x55
REG_CHIP_ID = 0xD0
REG_CALIBRATION = 0xAA
REG_CONTROL = 0xF4
REG_RESULT = 0xF6
CMD_TEMPERATURE = 0x2E
CONVERSION_S = {"temperature": 0.0045, 0: 0.0045, 1: 0.0075, 2: 0.0135, 3: 0.0255}
PRESSURE_RANGE_PA = (30000, 110000)  # the datasheet's operating range, 300-1100 hPa
TEMPERATURE_RANGE_DC = (-400, 850)  # the datasheet's operating range, -40..85 degC, in 0.1 degC


class Bmp085Error(ValueError):
    """Calibration or reading is invalid (bus error, wrong chip)."""


def pressure_command(oss: int) -> int:
    if oss not in (0, 1, 2, 3):
        raise Bmp085Error(f"oversampling {oss} not in 0..3")
    return 0x34 + (oss << 6)


@dataclass(frozen=True, slots=True)
class Calibration:
    ac1: int
    ac2: int
    ac3: int
    ac4: int
    ac5: int
    ac6: int
    b1: int
    b2: int
    mb: int
    mc: int
    md: int

    @classmethod
    def from_bytes(cls, data: bytes) -> Calibration:
        if len(data) != 22:
            raise Bmp085Error(f"calibration block must be 22 bytes, got {len(data)}")
        words = struct.unpack(">hhhHHHhhhhh", data)
        raw = struct.unpack(">11H", data)
        for i, w in enumerate(raw):
            if w in (0x0000, 0xFFFF):
                raise Bmp085Error(f"calibration word {i} at 0x{0xAA + 2 * i:02X} reads 0x{w:04X}: bus error")
        return cls(*words)


def measure(cal: Calibration, ut: int, up: int, oss: int) -> tuple[int, int]:
    """(temperature in 0.1 degC, pressure in Pa) of one conversion pair, raw UT (16 bits) and UP
    (16 + oss bits); ``Bmp085Error`` for a raw value of all zeros or all ones or a result
    outside the chip's operating range."""
    if ut in (0, 0xFFFF):
        raise Bmp085Error(f"raw temperature 0x{ut:04X}: bus error")
    if up in (0, (1 << (16 + oss)) - 1):
        raise Bmp085Error(f"raw pressure 0x{up:X}: bus error")
    temperature, p = compensate(cal, ut, up, oss)
    if not TEMPERATURE_RANGE_DC[0] <= temperature <= TEMPERATURE_RANGE_DC[1]:
        raise Bmp085Error(f"temperature {temperature / 10:.1f} degC outside the chip's range")
    if not PRESSURE_RANGE_PA[0] <= p <= PRESSURE_RANGE_PA[1]:
        raise Bmp085Error(f"pressure {p} Pa outside the chip's range")
    return temperature, p


def compensate(cal: Calibration, ut: int, up: int, oss: int) -> tuple[int, int]:
    """(temperature in 0.1 degC, pressure in Pa) from raw UT and UP, the raw values unchecked
    (``Bmp085Error`` only where the calibration would divide by zero)."""
    x1 = ((ut - cal.ac6) * cal.ac5) >> 15
    if x1 + cal.md == 0:
        raise Bmp085Error("calibration divides by zero (x1 + md = 0)")
    x2 = (cal.mc << 11) // (x1 + cal.md)
    b5 = x1 + x2
    temperature = (b5 + 8) >> 4
    b6 = b5 - 4000
    x1 = (cal.b2 * ((b6 * b6) >> 12)) >> 11
    x2 = (cal.ac2 * b6) >> 11
    x3 = x1 + x2
    b3 = (((cal.ac1 * 4 + x3) << oss) + 2) // 4
    x1 = (cal.ac3 * b6) >> 13
    x2 = (cal.b1 * ((b6 * b6) >> 12)) >> 16
    x3 = ((x1 + x2) + 2) >> 2
    b4 = (cal.ac4 * ((x3 + 32768) & 0xFFFFFFFF)) >> 15
    if b4 == 0:
        raise Bmp085Error("calibration divides by zero (b4 = 0)")
    b7 = (((up & 0xFFFFFFFF) - b3) * (50000 >> oss)) & 0xFFFFFFFF
    p = (b7 * 2) // b4 if b7 < 0x80000000 else (b7 // b4) * 2
    x1 = (p >> 8) * (p >> 8)
    x1 = (x1 * 3038) >> 16
    x2 = (-7357 * p) >> 16
    return temperature, p + ((x1 + x2 + 3791) >> 4)


def altitude_m(pressure_pa: float, sea_level_pa: float = P0_PA) -> float:
    return pressure_altitude_m(pressure_pa, sea_level_pa)
