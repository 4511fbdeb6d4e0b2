"""Air data: barometric altitude and climb rate, true airspeed and the pitot's health.

Theory of operation
-------------------
Altitude is barometric relative to home (the pressure altitude at the first sample after home
is set; a baro that starts later starts at the estimate's altitude), low-passed, its offset
trimmed slowly toward the GPS altitude; a daemon restarted in the air starts at the restored
altitude rather than at zero. The climb rate is the filtered altitude's derivative, low-passed
again. The pitot's indicated airspeed becomes true airspeed with the density from the baro's
pressure and temperature (the pressure of the last sample that passed the gates). When the pitot disagrees with
ground speed minus wind by ARSPD_FAIL_MPS for ARSPD_FAIL_S, the airspeed is declared failed
and replaced by that synthetic airspeed until it agrees again. The check waits until the wind
has been learnt for WIND_SETTLED_S: before, ground speed minus a wind not yet learnt is no
airspeed (a start into a 9 m/s headwind failed a healthy pitot 2 s after take-off, and with
the pitot failed the wind is not learnt, so it stayed failed). A pitot that blocks in those
first 20 s (or in the 20 s after an in-flight restart, which starts the wind again) is caught
only once the check starts; the pre-arm checks catch a silent pitot, not a blocked one.

Every barometer sample is gated before it is filtered. ``baro_plausible`` refuses a pressure
outside the atmosphere this aircraft can fly in (a BMP085 read of zeros compensates to
256 808 Pa, 1.7 km below sea level; 0 Pa would zero the air density), a reading repeated
unchanged for BARO_FROZEN_S (a live sensor is never that still: ArduPilot's AP_Baro
data-change timeout) and, with BARO_FLTR_RNG set, one further than that percentage from a
running mean of the pressure (ArduPilot's AP_Baro mean filter, which ArduPilot ships off; a
refused sample moves the mean by about 2 % at most). ``on_baro`` then gates the height
innovation, as the EKF does: a sample more than EKF_HGT_GATE_M from the predicted altitude
(the filtered one moved on by the climb rate) is refused. While GPS measures height the gate
stays fixed, so an offset barometer is never believed over it; with neither, the gate widens
at HGT_GATE_GROWTH_MPS so that the barometer is taken back, its altitude at once.

The baro is healthy (``baro_ok``) while a sample passed every gate within BARO_TIMEOUT_S
(ArduPilot's AP_Baro health timeout). A failed baro is replaced by GPS: each fix pulls the
altitude toward the GPS altitude and sets the climb rate to the GPS's, and between fixes the
altitude moves on that climb rate (``step``); with the GPS silent too, the altitude is held.
The baro's offset is left alone meanwhile, so that its own samples, not the GPS, must agree
again to bring it back. ``baro_glitch`` holds for BARO_GLITCH_HOLD_S after a refused sample,
so an episode of glitches is announced once.

A pitot sample the estimator refuses (non-finite, negative, absurd) counts toward the same
failure as a disagreement: ARSPD_FAIL_S of refused samples fails the airspeed, accepted ones
wear the count down again.
"""

from __future__ import annotations

import math

from autopilot.estimation.state import NavState
from autopilot.estimation.wind import WIND_SETTLED_S
from autopilot.params import ParamRegistry, ParamSpec
from hal.atmosphere import eas_to_tas
from hal.contracts import AirspeedSample, BaroSample

__all__ = ["AirDataFilter", "PARAMS", "MAX_SAMPLE_GAP_S"]

MAX_SAMPLE_GAP_S = 0.5  # a longer gap between two samples is not integrated
BARO_TRIM_GAIN = 0.002  # per fix: how fast the baro offset trims toward the GPS altitude
BARO_LPF_K = 0.2  # per sample: barometric altitude filter
CLIMB_LPF_K = 0.1  # per sample: climb-rate filter
AIRSPEED_LPF_K = 0.5  # per sample: airspeed filter
MIN_PLAUSIBLE_PRESSURE_PA = 30000.0  # about 9 km: far above this airframe's ceiling
MAX_PLAUSIBLE_PRESSURE_PA = 110000.0  # above the highest sea-level pressure recorded (108.4 kPa)
BARO_MEAN_K = 0.1  # per sample: the BARO_FLTR_RNG running mean (ArduPilot's coefficient)
BARO_TIMEOUT_S = 0.5  # no sample through the gates for this long: the baro has failed
BARO_FROZEN_S = 2.0  # a reading repeated unchanged this long is refused
BARO_GLITCH_HOLD_S = 2.0  # a refused sample this recent keeps the glitch announced
HGT_GATE_GROWTH_MPS = 15.0  # the height gate widens this fast while nothing measures height
GPS_HGT_K = 0.3  # per fix: with the baro failed, the altitude toward the GPS altitude

PARAMS = (
    ParamSpec("ARSPD_FAIL_S", 2.0, 0.5, 20.0, "s", "pitot disagreement before failure"),
    ParamSpec("ARSPD_FAIL_MPS", 5.0, 1.0, 20.0, "m/s", "pitot disagreement threshold"),
    ParamSpec(
        "BARO_FLTR_RNG", 0, 0, 100, "%", "refuse a pressure this far from the running mean (0: off)", integer=True
    ),
    ParamSpec("EKF_HGT_GATE_M", 10.0, 1.0, 1000.0, "m", "baro height innovation above which a sample is refused"),
)


class AirDataFilter:
    """Writes ``down_m``, ``baro_ok``, ``baro_glitch``, ``airspeed_mps`` and ``airspeed_ok`` of
    the ``NavState``."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.baro_offset_m: float | None = None
        self.down_velocity_mps = 0.0  # the filtered climb rate, down positive
        self.restored_alt = False  # resumed in the air: the first altitude is not zero
        self.mean_pressure_pa: float | None = None  # BARO_FLTR_RNG's running mean
        self.baro_passed_us = -(10**12)  # the last sample through every gate (the estimator's)
        self.baro_refused_us = -(10**12)  # the last refused sample (the estimator's)
        self.baro_reading: tuple[float, float] | None = None  # the last (pressure, altitude) read
        self.baro_changed_us = 0  # when the reading last changed
        self.stepped_us: int | None = None  # the last ``step``
        self.airspeed_raw = 0.0
        self.airspeed_disagree_s = 0.0
        self.pitot_refused_s = 0.0  # refused pitot samples, worn down by accepted ones
        self.pitot_seen_us: int | None = None  # the last pitot sample, refused or not

    def baro_plausible(self, b: BaroSample) -> bool:
        """A finite pressure within the atmosphere, not frozen and, with BARO_FLTR_RNG, near the
        running mean."""
        pressure_pa = b.pressure_pa
        if not MIN_PLAUSIBLE_PRESSURE_PA <= pressure_pa <= MAX_PLAUSIBLE_PRESSURE_PA:
            return False
        reading = (pressure_pa, b.pressure_alt_m)
        if reading != self.baro_reading:
            self.baro_reading, self.baro_changed_us = reading, b.t_us
        elif b.t_us - self.baro_changed_us > BARO_FROZEN_S * 1e6:
            return False
        range_pct = self.p["BARO_FLTR_RNG"]
        if range_pct <= 0:
            return True
        mean = self.mean_pressure_pa
        if mean is None:
            self.mean_pressure_pa = pressure_pa
            return True
        d = abs(mean - pressure_pa) / (mean + pressure_pa)  # x 200: percent of the mean
        k, ok = BARO_MEAN_K, d * 200.0 <= range_pct
        if not ok:
            k = min(BARO_MEAN_K, BARO_MEAN_K / (d * 10.0))  # the further off, the less it moves the mean
        self.mean_pressure_pa = mean + k * (pressure_pa - mean)
        return ok

    def step(self, t_us: int, s: NavState) -> None:
        """Once a cycle: the baro's health and glitch flags; with the baro failed, the altitude
        moved on the GPS climb rate (held while the GPS is silent too)."""
        s.baro_ok = t_us - self.baro_passed_us <= BARO_TIMEOUT_S * 1e6
        s.baro_glitch = t_us - self.baro_refused_us < BARO_GLITCH_HOLD_S * 1e6
        if self.stepped_us is not None and not s.baro_ok and s.gps_ok:
            dt = (t_us - self.stepped_us) * 1e-6
            if 0.0 < dt < MAX_SAMPLE_GAP_S:
                s.down_m += self.down_velocity_mps * dt
        self.stepped_us = t_us

    def on_gps_height(self, gps_down_m: float, gps_down_velocity_mps: float, s: NavState) -> None:
        """A fix's height: with the baro healthy, pull the barometric altitude slowly toward it
        (a larger offset lowers the estimate); with it failed, fly on the GPS altitude."""
        if not s.baro_ok:
            s.down_m += GPS_HGT_K * (gps_down_m - s.down_m)
            self.down_velocity_mps = gps_down_velocity_mps
        elif self.baro_offset_m is not None:
            self.baro_offset_m -= BARO_TRIM_GAIN * ((-gps_down_m) - (-s.down_m))

    def on_baro(self, b: BaroSample, s: NavState) -> bool:
        """Filter a plausible sample, or refuse it at the height gate (False)."""
        if self.baro_offset_m is None:  # the barometric altitude starts at the estimate's
            self.baro_offset_m = b.pressure_alt_m + s.down_m
            return True
        alt = b.pressure_alt_m - self.baro_offset_m
        if self.restored_alt:
            self.restored_alt = False
            s.down_m = -alt
        dt = (b.t_us - self.baro_passed_us) * 1e-6
        prev = -s.down_m
        predicted = prev - self.down_velocity_mps * dt if 0.0 < dt < MAX_SAMPLE_GAP_S else prev
        innovation, gate = abs(alt - predicted), self.p["EKF_HGT_GATE_M"]
        if innovation > gate:
            if s.gps_ok or innovation > gate + HGT_GATE_GROWTH_MPS * max(0.0, dt - BARO_TIMEOUT_S):
                return False
            s.down_m = -alt  # taken back through the widened gate: believed at once
            return True
        s.down_m = -(prev + BARO_LPF_K * (alt - prev))
        if 0.0 < dt < MAX_SAMPLE_GAP_S:
            climb = (-s.down_m - prev) / dt
            self.down_velocity_mps += CLIMB_LPF_K * (-climb - self.down_velocity_mps)
        return True

    def _judge_pitot(self, s: NavState) -> None:
        fail_s = self.p["ARSPD_FAIL_S"]
        if self.airspeed_disagree_s > fail_s or self.pitot_refused_s > fail_s:
            s.airspeed_ok = False
        elif self.airspeed_disagree_s == 0.0 and self.pitot_refused_s == 0.0:
            s.airspeed_ok = True

    def _synthetic(self, s: NavState, vel_ned: tuple[float, float, float]) -> float:
        vn, ve, _ = vel_ned
        return math.hypot(vn - s.wind_ne_mps[0], ve - s.wind_ne_mps[1])

    def pitot_refused(self, t_us: int, s: NavState, vel_ned: tuple[float, float, float]) -> None:
        """A refused pitot sample: the time since the sample before counts toward the failure."""
        if self.pitot_seen_us is not None:
            dt = (t_us - self.pitot_seen_us) * 1e-6
            if 0.0 < dt < MAX_SAMPLE_GAP_S:
                self.pitot_refused_s += dt
        self.pitot_seen_us = t_us
        self._judge_pitot(s)
        if not s.airspeed_ok and s.gps_ok:
            s.airspeed_mps = self._synthetic(s, vel_ned)

    def on_airspeed(self, a: AirspeedSample, dt: float, s: NavState, vel_ned: tuple[float, float, float]) -> float:
        """The true airspeed of ``a``; the airspeed and its health updated."""
        self.pitot_seen_us = a.t_us
        tas = a.airspeed_mps * eas_to_tas(s.pressure_pa, s.temp_c)
        self.airspeed_raw = tas
        synthetic = self._synthetic(s, vel_ned)
        if 0.0 < dt < MAX_SAMPLE_GAP_S:
            self.pitot_refused_s = max(0.0, self.pitot_refused_s - dt)
        if s.gps_ok and s.wind_learnt_s >= WIND_SETTLED_S and 0.0 < dt < MAX_SAMPLE_GAP_S:
            if abs(tas - synthetic) > self.p["ARSPD_FAIL_MPS"]:
                self.airspeed_disagree_s += dt
            else:
                self.airspeed_disagree_s = max(0.0, self.airspeed_disagree_s - dt)
        self._judge_pitot(s)
        if s.airspeed_ok:
            s.airspeed_mps += AIRSPEED_LPF_K * (tas - s.airspeed_mps)
        elif s.gps_ok:
            s.airspeed_mps = synthetic
        return tas
