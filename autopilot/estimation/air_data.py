"""Air data: barometric altitude and climb rate, true airspeed and the pitot's health.

Theory of operation
-------------------
Altitude is barometric relative to home (the pressure altitude at the first sample after home
is set), low-passed, its offset trimmed slowly toward the GPS altitude; a daemon restarted in
the air starts at the restored altitude rather than at zero. The climb rate is the filtered
altitude's derivative, low-passed again. The pitot's indicated airspeed becomes true airspeed
with the density from the baro's pressure and temperature. When the pitot disagrees with
ground speed minus wind by ARSPD_FAIL_MPS for ARSPD_FAIL_S, the airspeed is declared failed
and replaced by that synthetic airspeed until it agrees again. The check waits until the wind
has been learnt for WIND_SETTLED_S: before, ground speed minus a wind not yet learnt is no
airspeed (a start into a 9 m/s headwind failed a healthy pitot 2 s after take-off, and with
the pitot failed the wind is not learnt, so it stayed failed). A pitot that blocks in those
first 20 s (or in the 20 s after an in-flight restart, which starts the wind again) is caught
only once the check starts; the pre-arm checks catch a silent pitot, not a blocked one.
"""

from __future__ import annotations

import math

from autopilot.estimation.state import NavState
from autopilot.estimation.wind import WIND_SETTLED_S
from autopilot.params import ParamRegistry, ParamSpec
from hal.atmosphere import AIR_GAS_CONSTANT_J_KG_K, RHO0_KGPM3
from hal.contracts import AirspeedSample, BaroSample

__all__ = ["AirDataFilter", "PARAMS", "MAX_SAMPLE_GAP_S"]

MAX_SAMPLE_GAP_S = 0.5  # a longer gap between two samples is not integrated
BARO_TRIM_GAIN = 0.002  # per fix: how fast the baro offset trims toward the GPS altitude
BARO_LPF_K = 0.2  # per sample: barometric altitude filter
CLIMB_LPF_K = 0.1  # per sample: climb-rate filter
MIN_PLAUSIBLE_TEMP_K = 150.0  # a colder reading is not used for the density
AIRSPEED_LPF_K = 0.5  # per sample: airspeed filter

PARAMS = (
    ParamSpec("ARSPD_FAIL_S", 2.0, 0.5, 20.0, "s", "pitot disagreement before failure"),
    ParamSpec("ARSPD_FAIL_MPS", 5.0, 1.0, 20.0, "m/s", "pitot disagreement threshold"),
)


class AirDataFilter:
    """Writes ``down_m``, ``airspeed_mps`` and ``airspeed_ok`` of the ``NavState``."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.baro_offset_m: float | None = None
        self.down_velocity_mps = 0.0  # the filtered climb rate, down positive
        self.restored_alt = False  # resumed in the air: the first altitude is not zero
        self.airspeed_raw = 0.0
        self.airspeed_disagree_s = 0.0

    def trim_to_gps(self, gps_down_m: float, s: NavState) -> None:
        """Pull the barometric altitude slowly toward GPS: a larger offset lowers the estimate."""
        if self.baro_offset_m is not None:
            self.baro_offset_m -= BARO_TRIM_GAIN * ((-gps_down_m) - (-s.down_m))

    def on_baro(self, b: BaroSample, dt: float, s: NavState) -> None:
        if self.baro_offset_m is None:
            self.baro_offset_m = b.pressure_alt_m
            return
        alt = b.pressure_alt_m - self.baro_offset_m
        if self.restored_alt:
            self.restored_alt = False
            s.down_m = -alt
        prev = -s.down_m
        s.down_m = -(prev + BARO_LPF_K * (alt - prev))
        if 0.0 < dt < MAX_SAMPLE_GAP_S:
            climb = (-s.down_m - prev) / dt
            self.down_velocity_mps += CLIMB_LPF_K * (-climb - self.down_velocity_mps)

    def on_airspeed(self, a: AirspeedSample, dt: float, s: NavState, vel_ned: tuple[float, float, float]) -> float:
        """The true airspeed of ``a``; the airspeed and its health updated."""
        t_k = s.temp_c + 273.15
        rho = s.pressure_pa / (AIR_GAS_CONSTANT_J_KG_K * t_k) if t_k > MIN_PLAUSIBLE_TEMP_K else RHO0_KGPM3
        tas = a.airspeed_mps * math.sqrt(RHO0_KGPM3 / rho)
        self.airspeed_raw = tas
        vn, ve, _ = vel_ned
        synthetic = math.hypot(vn - s.wind_ne_mps[0], ve - s.wind_ne_mps[1])
        if s.gps_ok and s.wind_learnt_s >= WIND_SETTLED_S and 0.0 < dt < MAX_SAMPLE_GAP_S:
            if abs(tas - synthetic) > self.p["ARSPD_FAIL_MPS"]:
                self.airspeed_disagree_s += dt
            else:
                self.airspeed_disagree_s = max(0.0, self.airspeed_disagree_s - dt)
            if self.airspeed_disagree_s > self.p["ARSPD_FAIL_S"]:
                s.airspeed_ok = False
            elif self.airspeed_disagree_s == 0.0:
                s.airspeed_ok = True
        if s.airspeed_ok:
            s.airspeed_mps += AIRSPEED_LPF_K * (tas - s.airspeed_mps)
        elif s.gps_ok:
            s.airspeed_mps = synthetic
        return tas
