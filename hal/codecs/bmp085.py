"""Bosch BMP085 barometer: registers and the datasheet's integer compensation.

The compensation is the datasheet's algorithm step by step with Python integers; "/" in the
datasheet is done with floor division, which reproduces the datasheet's worked example
(T = 150, i.e. 15.0 degC, and p = 69964 Pa). No library implements this for the BMP085.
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


def compensate(cal: Calibration, ut: int, up: int, oss: int) -> tuple[int, int]:
    """(temperature in 0.1 degC, pressure in Pa) from raw UT and UP."""
    x1 = ((ut - cal.ac6) * cal.ac5) >> 15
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
    b7 = (((up & 0xFFFFFFFF) - b3) * (50000 >> oss)) & 0xFFFFFFFF
    p = (b7 * 2) // b4 if b7 < 0x80000000 else (b7 // b4) * 2
    x1 = (p >> 8) * (p >> 8)
    x1 = (x1 * 3038) >> 16
    x2 = (-7357 * p) >> 16
    return temperature, p + ((x1 + x2 + 3791) >> 4)


def altitude_m(pressure_pa: float, sea_level_pa: float = P0_PA) -> float:
    return pressure_altitude_m(pressure_pa, sea_level_pa)
