"""State estimation: the four filters behind one interface, with sensors or truth as the source.

Theory of operation
-------------------
``Estimator`` takes the board's samples as they arrive and hands each to the filters that use
it, in the order their couplings need:

* ``attitude`` (``AttitudeFilter``): roll, pitch, heading, gyro biases — the IMU, GPS
  acceleration and course, a compass where present, the compass-free yaw filter otherwise;
* ``navigation`` (``NavigationFilter``): position and velocity about home — the accelerometer
  rotated by the attitude, GPS fixes, dead reckoning on airspeed and wind;
* ``air`` (``AirDataFilter``): barometric altitude, climb rate, true airspeed, pitot health;
* ``learn_wind`` (``wind``): ground velocity less air velocity.

Before any of them, ``calibration`` (``ImuCalibration``) takes the stored gyro offsets from the
rates and turns both IMU vectors by the level trim, and keeps the raw window its ground
calibrations average (``calibrate``).

Each filter writes its part of one ``NavState``; ``finish`` releases the navigation output and
the geodetic position once a cycle. Home, the origin of the local frame, is the first fix that
passes the GPS checks (``gps_checks``). Every sample is checked where it enters: a non-finite
value, a fix outside the globe or at exactly 0, 0, a pressure outside the atmosphere (or the
BARO_FLTR_RNG band) or off the height gate (``air_data``), a negative or absurd airspeed is
refused and counted (``rejected_samples``), never integrated. Refused pitot samples count
toward the pitot's failure; a barometer with nothing through its gates for BARO_TIMEOUT_S is
failed (``baro_ok``) and the height flown on GPS. A daemon restarted in flight ``restore``s
home, the baro offset and the heading it saved; its navigation filter takes its position from
the first fix, as at any start.

Home is the origin of the local frame: there is one, here, and everything above or about home
reads it. ``move_home`` (DO_SET_HOME) re-centres the frame on the new home: the filters' positions
and the baro offset move by the old origin's place in the new frame, so the aircraft stays where it
is while every position and altitude measured from home follows the new one.

``TruthEstimator`` is the SITL truth switch: the same entry checks and sensor bookkeeping
(fix type, GPS health, home, the first level attitude), with the simulator's truth record as
the source of the attitude, position, velocity, altitude, airspeed and wind instead of the
filters.
"""

from __future__ import annotations

import math

from autopilot.estimation import air_data, attitude, calibration, gps_checks, navigation
from autopilot.estimation.air_data import MAX_SAMPLE_GAP_S, AirDataFilter
from autopilot.estimation.attitude import AttitudeFilter, euler_to_quat
from autopilot.estimation.calibration import ImuCalibration
from autopilot.estimation.geodesy import LocalFrame
from autopilot.estimation.navigation import NavigationFilter
from autopilot.estimation.state import NavState
from autopilot.estimation.wind import learn_wind
from autopilot.params import ParamRegistry
from hal.contracts import AirspeedSample, BaroSample, GnssSample, ImuSample, TruthSample

__all__ = ["Estimator", "TruthEstimator", "PARAMS"]

MAX_PLAUSIBLE_AIRSPEED_MPS = 200.0

PARAMS = (*calibration.PARAMS, *attitude.PARAMS, *navigation.PARAMS, *air_data.PARAMS, *gps_checks.PARAMS)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Estimator:
    """The sensors as the source."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.state = NavState()
        self.attitude = AttitudeFilter(params)
        self.navigation = NavigationFilter(params)
        self.air = AirDataFilter(params)
        self.calibration = ImuCalibration(params)
        self.gps_checks = gps_checks.GpsChecks(params)
        self.last_imu_us: int | None = None
        self.rejected_samples = 0

    @property
    def baro_offset_m(self) -> float | None:
        return self.air.baro_offset_m

    def restore(self, home: LocalFrame, baro_offset_m: float | None, yaw_rad: float) -> None:
        """Resume after an in-flight restart: the saved home (so the first fix lands in the
        old frame), the baro offset (so the altitude is not re-zeroed in the air) and the
        heading (the first attitude takes it unless a magnetometer says otherwise)."""
        self.state.home = home
        self.air.baro_offset_m = baro_offset_m
        self.air.restored_alt = baro_offset_m is not None
        self.attitude.restored_yaw = yaw_rad

    def move_home(self, home: LocalFrame) -> tuple[float, float, float]:
        """Re-centre the local frame on a new home; returns the shift of every local position
        (north, east, down m: the old origin's place in the new frame)."""
        s, old = self.state, self.state.home
        s.home = home
        if old is None:
            return 0.0, 0.0, 0.0
        dn, de, dd = home.to_ned_height(old.lat0_deg, old.lon0_deg, old.alt0_m)
        self.navigation.shift(dn, de)
        s.north_m += dn
        s.east_m += de
        s.down_m += dd
        if self.air.baro_offset_m is not None:
            self.air.baro_offset_m += dd  # altitude above home = pressure altitude - offset
        return dn, de, dd

    def calibrate(self, gyro: bool, level: bool) -> list[tuple[bool, str]]:
        """Ground calibrations (the caller checks the vehicle is disarmed): each one's outcome.
        After any that took, the attitude starts again from the next sample, the learnt gyro
        biases with it: they were relative to the old offsets."""
        done = []
        if gyro:
            done.append(self.calibration.calibrate_gyro())
        if level:
            done.append(self.calibration.calibrate_level())
        if any(ok for ok, _ in done):
            self.attitude.bias = [0.0, 0.0, 0.0]
            self.last_imu_us = None
        return done

    # --- inputs: each checked, recorded, then filtered -------------------------------------
    def on_imu(self, m: ImuSample) -> None:
        s = self.state
        if not _finite(*m.accel_mps2, *m.gyro_rads) or (m.mag_gauss is not None and not _finite(*m.mag_gauss)):
            self.rejected_samples += 1
            return
        m = self.calibration.correct(m)
        s.accel_mps2 = m.accel_mps2
        s.mag_gauss = m.mag_gauss
        if not math.isnan(m.temp_c):
            s.temp_c = m.temp_c
        if self.last_imu_us is None:
            self.last_imu_us = m.t_us
            self.attitude.level(m, s, self.navigation.vel_ned_mps)
            s.last_imu_us = m.t_us
            return
        dt = (m.t_us - self.last_imu_us) * 1e-6
        self.last_imu_us = m.t_us
        s.last_imu_us = m.t_us
        if not 0.0 < dt < MAX_SAMPLE_GAP_S:
            return
        rates = self.attitude.rates(m)
        s.rates_rads = rates
        self._filter_imu(m, dt, rates)

    def _filter_imu(self, m: ImuSample, dt: float, rates: tuple[float, float, float]) -> None:
        s = self.state
        self.attitude.update(m, dt, rates, s, self.navigation.vel_ned_mps)
        self.navigation.propagate(m, dt, self.attitude.q, s, self.air.down_velocity_mps)

    def on_gnss(self, g: GnssSample) -> None:
        s = self.state
        if not (
            _finite(g.lat_deg, g.lon_deg, g.alt_msl_m, *g.vel_ned_mps)
            and -90.0 <= g.lat_deg <= 90.0
            and -180.0 <= g.lon_deg <= 180.0
        ) or (g.fix_type >= 3 and g.lat_deg == 0.0 and g.lon_deg == 0.0):
            self.rejected_samples += 1
            return
        s.gps_fix_type, s.gps_num_sats = g.fix_type, g.num_sats
        self.gps_checks.update(g)
        s.gps_problem = self.gps_checks.problem
        if g.fix_type < 3:
            return
        if s.home is None:
            if s.gps_problem:
                return  # home and the origin wait for a fix that passes the GPS checks
            s.home = LocalFrame(g.lat_deg, g.lon_deg, g.alt_msl_m)
            self.navigation.vel_ned_mps = g.vel_ned_mps
        self._filter_fix(g, *s.home.to_ned_height(g.lat_deg, g.lon_deg, g.alt_msl_m))

    def _filter_fix(self, g: GnssSample, north_m: float, east_m: float, down_m: float) -> None:
        s = self.state
        self.air.on_gps_height(down_m, g.vel_ned_mps[2], s)
        if self.navigation.fuse(g, north_m, east_m, s):
            self.attitude.on_fix(g)

    def on_baro(self, b: BaroSample) -> None:
        s, air = self.state, self.air
        if not (_finite(b.pressure_pa, b.pressure_alt_m) and air.baro_plausible(b)):
            self.rejected_samples += 1
            air.baro_refused_us = b.t_us
            return
        s.pressure_pa = b.pressure_pa
        s.last_baro_us = b.t_us
        if s.home is None or self._filter_baro(b):
            air.baro_passed_us = b.t_us
        else:
            self.rejected_samples += 1
            air.baro_refused_us = b.t_us

    def _filter_baro(self, b: BaroSample) -> bool:
        return self.air.on_baro(b, self.state)

    def on_airspeed(self, a: AirspeedSample) -> None:
        s = self.state
        if not (math.isfinite(a.airspeed_mps) and 0.0 <= a.airspeed_mps < MAX_PLAUSIBLE_AIRSPEED_MPS):
            self.rejected_samples += 1
            self._refuse_airspeed(a)
            return
        dt = (a.t_us - s.last_airspeed_us) * 1e-6
        s.last_airspeed_us = a.t_us
        self._filter_airspeed(a, dt)

    def _filter_airspeed(self, a: AirspeedSample, dt: float) -> None:
        s, vel = self.state, self.navigation.vel_ned_mps
        tas = self.air.on_airspeed(a, dt, s, vel)
        if s.airspeed_ok and 0.0 < dt < MAX_SAMPLE_GAP_S:
            learn_wind(s, tas, dt, vel)

    def _refuse_airspeed(self, a: AirspeedSample) -> None:
        self.air.pitot_refused(a.t_us, self.state, self.navigation.vel_ned_mps)

    def finish(self, t_us: int) -> NavState:
        """The cycle's estimate (the same object each time)."""
        s = self.state
        s.t_us = t_us
        self.air.step(t_us, s)
        self._before_output(t_us)
        self.navigation.output(s)
        if s.home is not None:
            s.lat_deg, s.lon_deg, s.alt_msl_m = s.home.to_lla_height(s.north_m, s.east_m, s.down_m)
        return s

    def _before_output(self, t_us: int) -> None:
        self.navigation.coast(t_us, self.state)


class TruthEstimator(Estimator):
    """The simulator's truth record as the source (``minave sitl --truth``); the samples keep
    the GPS health, home and the baro offset as they would, and feed nothing else."""

    def on_truth(self, t: TruthSample) -> None:
        s, nav = self.state, self.navigation
        if s.home is None:
            return
        nav.north_m, nav.east_m, s.down_m = s.home.to_ned_height(t.lat_deg, t.lon_deg, t.alt_msl_m)
        nav.vel_ned_mps = t.vel_ned_mps
        nav.unreleased = (0.0, 0.0, 0.0, 0.0)
        s.roll_rad, s.pitch_rad, s.yaw_rad = t.roll_rad, t.pitch_rad, t.yaw_rad
        s.airspeed_mps, s.wind_ne_mps = t.airspeed_mps, t.wind_ne_mps
        self.attitude.q = euler_to_quat(t.roll_rad, t.pitch_rad, t.yaw_rad)

    def _filter_imu(self, m: ImuSample, dt: float, rates: tuple[float, float, float]) -> None:
        return  # the truth record carries the attitude and the position

    def _filter_fix(self, g: GnssSample, north_m: float, east_m: float, down_m: float) -> None:
        self.state.last_gps_us, self.state.gps_ok = g.t_us, True

    def _filter_baro(self, b: BaroSample) -> bool:
        if self.air.baro_offset_m is None:
            self.air.baro_offset_m = b.pressure_alt_m
        return True

    def _filter_airspeed(self, a: AirspeedSample, dt: float) -> None:
        return  # the truth record carries the airspeed

    def _refuse_airspeed(self, a: AirspeedSample) -> None:
        return  # the truth record carries the airspeed and its health

    def _before_output(self, t_us: int) -> None:
        s = self.state
        if (t_us - s.last_gps_us) * 1e-6 > self.p["EKF_GPS_TMO_S"]:
            s.gps_ok = False  # the truth switch replaces the estimate, not the GPS health
