"""What the vehicle knows of its battery, in MAVLink's units, with its "unknown" values.

The MINAVE I's power sense is not wired to a monitor yet (no BATT_MONITOR): every field
reads as unknown (voltage UINT16_MAX, current and remaining -1), which is what
SYS_STATUS and BATTERY_STATUS carry so a ground station shows "no battery data" rather
than a made-up voltage.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BatteryReading", "NO_BATTERY"]


@dataclass(frozen=True, slots=True)
class BatteryReading:
    voltage_mv: int  # 0xFFFF: unknown
    current_ca: int  # centiamperes; -1: unknown
    consumed_mah: int  # -1: unknown
    remaining_pct: int  # -1: unknown


NO_BATTERY = BatteryReading(0xFFFF, -1, -1, -1)
