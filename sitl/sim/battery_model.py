"""The MINAVE I's 3S LiPo in SITL: drained by the JSBSim motor's current plus the avionics,
its terminal voltage the open-circuit curve less the internal resistance's drop, seen through
a power module as the board's ADC would see it.

Open-circuit volts per cell follow a typical LiPo discharge curve (4.20 V full, a plateau
near 3.8 V, 3.27 V empty). The power module divides the pack voltage by POWER_MODULE_VOLT_MULT
and gives POWER_MODULE_AMP_PERVLT amperes per volt, ArduPilot's BATT_VOLT_MULT and
BATT_AMP_PERVLT defaults, so a daemon with default calibration reads true volts and amperes.
Doubt: JSBSim's motor model draws from a fixed 11.1 V (a linear ESC, no sag): the sag here
shows in the reported voltage, not in the thrust.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BatteryModel", "POWER_MODULE_VOLT_MULT", "POWER_MODULE_AMP_PERVLT", "cell_ocv"]

POWER_MODULE_VOLT_MULT = 10.1
POWER_MODULE_AMP_PERVLT = 17.0
# (state of charge, open-circuit volts per cell)
_OCV = (
    (0.0, 3.27),
    (0.05, 3.61),
    (0.1, 3.69),
    (0.2, 3.74),
    (0.3, 3.77),
    (0.4, 3.79),
    (0.5, 3.82),
    (0.6, 3.87),
    (0.7, 3.92),
    (0.8, 3.97),
    (0.9, 4.10),
    (1.0, 4.20),
)


def cell_ocv(soc: float) -> float:
    soc = min(max(soc, 0.0), 1.0)
    for (s0, v0), (s1, v1) in zip(_OCV, _OCV[1:], strict=False):
        if soc <= s1:
            return v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
    return _OCV[-1][1]


@dataclass
class BatteryModel:
    capacity_mah: float = 2200.0
    cells: int = 3
    resistance_ohm: float = 0.05
    avionics_a: float = 0.4
    used_mah: float = 0.0
    current_a: float = 0.0

    def step(self, dt_s: float, motor_current_a: float) -> None:
        self.current_a = max(motor_current_a, 0.0) + self.avionics_a
        self.used_mah += self.current_a * dt_s * 1000.0 / 3600.0

    @property
    def voltage_v(self) -> float:
        soc = 1.0 - self.used_mah / self.capacity_mah
        return max(self.cells * cell_ocv(soc) - self.current_a * self.resistance_ohm, 0.0)

    def pins(self) -> tuple[float, float]:
        """(voltage pin, current pin) volts, through the power module."""
        return self.voltage_v / POWER_MODULE_VOLT_MULT, self.current_a / POWER_MODULE_AMP_PERVLT
