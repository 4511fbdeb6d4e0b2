"""Physical constants and the standard atmosphere, written once for every floor.

The ISA pressure-altitude relation is the troposphere form the BMP085 datasheet gives,
h = 44330 (1 - (p / p0)^(1/5.255)), and its inverse; the MNAV reports pressure altitude with
the same relation, and the simulator's barometer model uses it too.
"""

from __future__ import annotations

import math

__all__ = [
    "GRAVITY_MPS2",
    "RHO0_KGPM3",
    "P0_PA",
    "AIR_GAS_CONSTANT_J_KG_K",
    "pressure_altitude_m",
    "isa_pressure_pa",
    "eas_to_tas",
]

GRAVITY_MPS2 = 9.80665  # standard gravity
RHO0_KGPM3 = 1.225  # ISA sea-level air density
P0_PA = 101325.0  # ISA sea-level pressure
AIR_GAS_CONSTANT_J_KG_K = 287.05  # specific gas constant of dry air
PLAUSIBLE_AIR_TEMP_K = (213.15, 333.15)  # -60..+60 degC: outside it the ISA temperature is used
ISA_T0_K = 288.15  # ISA sea-level temperature
ISA_LAPSE_K_PER_M = 0.0065  # ISA troposphere lapse rate
_H_SCALE_M = 44330.0
_EXPONENT = 5.255


def pressure_altitude_m(pressure_pa: float, sea_level_pa: float = P0_PA) -> float:
    return _H_SCALE_M * (1.0 - (pressure_pa / sea_level_pa) ** (1.0 / _EXPONENT))


def isa_pressure_pa(pressure_alt_m: float, sea_level_pa: float = P0_PA) -> float:
    return sea_level_pa * (1.0 - pressure_alt_m / _H_SCALE_M) ** _EXPONENT


def eas_to_tas(pressure_pa: float, temp_c: float) -> float:
    """True over equivalent airspeed, sqrt(rho0 / rho), with rho = p / (R T). The temperature
    is a sensor's (the IMU's or the barometer's, self-heated, one bad count from 200 degC): one
    outside PLAUSIBLE_AIR_TEMP_K (or not finite) is replaced by the ISA temperature at this
    pressure's altitude; a pressure that is not positive and finite reads as sea level (1)."""
    if not (math.isfinite(pressure_pa) and pressure_pa > 0.0):
        return 1.0
    t_k = temp_c + 273.15
    if not (PLAUSIBLE_AIR_TEMP_K[0] <= t_k <= PLAUSIBLE_AIR_TEMP_K[1]):
        t_k = max(ISA_T0_K - ISA_LAPSE_K_PER_M * pressure_altitude_m(pressure_pa), PLAUSIBLE_AIR_TEMP_K[0])
    return (RHO0_KGPM3 * AIR_GAS_CONSTANT_J_KG_K * t_k / pressure_pa) ** 0.5
