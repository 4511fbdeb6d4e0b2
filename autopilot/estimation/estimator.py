"""State estimation: attitude, position, velocity, altitude, airspeed and wind.

Theory of operation
-------------------
Attitude is a Mahony complementary filter on a quaternion (body -> NED). The gyro is
integrated; the accelerometer corrects roll and pitch, but only after the kinematic
acceleration is taken out: in a coordinated turn the specific force is tilted with the
aircraft, and a plain levelling filter would read near-zero bank. The expected kinematic
acceleration in the body is the centripetal term omega x v_body with v_body = (TAS, 0, 0)
from the pitot (the along-track acceleration of cruise is small and is left out; adding the
GPS acceleration too would count the centripetal term twice). With GPS, roll and pitch are
instead corrected by the GPS acceleration (AHRS_GPS_GAIN, as ArduPilot's DCM does): the
specific force integrated in NED between two fixes must equal the change of GPS velocity less
gravity over the same interval (the fixes' latency allowed for); the rotation between the two
vectors, less its part about the vertical, is the tilt error. This sees every acceleration
the aircraft really has (a gust's push as well as the turn), which the centripetal model
cannot, and it is what keeps the tilt, and so a compass-free heading, right in turbulence.
Known limit (measured, see the README): without a compass, for any one acceleration a heading
error can be partly explained by a tilt error, so in long, smooth turns some heading error
hides in the tilt; the compass-free yaw filter estimates the tilt's effect beside the yaw to
separate them (3.9 deg RMS in the calm paper flight, 1.6 deg in moderate turbulence, where the
accelerations change direction quickly). A single error-state filter over attitude, velocity
and wind would do better still; it is not built.
Heading is corrected by the
tilt-compensated magnetometer where present (declination AHRS_MAG_DECL). Without one (the
MINAVE I's CHR-6d) it is corrected toward the compass-free yaw filter (``yaw_estimator``: an
EKF on [v_n, v_e, yaw] driven by the accelerometer and corrected by GPS velocity, seeded by a
Gaussian-sum yaw bank, as ArduPilot's EKF-GSF); until that filter has a heading, toward the
GPS course above 5 m/s.
Gyro biases are integrated from the same error (the filter's integral term).

Position and velocity are propagated in the local NED frame about home (the first 3-D
fix) with the accelerometer rotated to NED, and pulled toward each GPS fix by a second-
order complementary correction; the fix is compared with the state of GPS_LAG_S ago, so
the receiver's latency does not bias the estimate. Without a fix for EKF_GPS_TMO_S the
estimator dead-reckons: ground velocity = TAS along the heading plus the last wind
estimate. A fix further than EKF_GLITCH_M from the prediction is rejected as a glitch
(for at most EKF_GLITCH_S, after which the GPS is believed and the estimate reset).
What the autopilot sees is the filter's state less the part of each GPS correction not yet
released: a correction reaches the output over EKF_TAU_OUT_S (ArduPilot's EKF output
observer, EK3_TAU_OUTPUT, does the same), so a 4 Hz fix does not step the position and
velocity that guidance differentiates into a bank command. Resets pass through at once.
Altitude is barometric relative to home, its offset trimmed slowly to GPS.
Wind = ground velocity - air velocity, low-passed, while the pitot is healthy. When the
pitot disagrees with ground speed minus wind for ARSPD_FAIL_S, the airspeed is declared
failed and replaced by that synthetic airspeed.

Every sample is checked where it enters: a non-finite value, a fix outside the globe or at
exactly 0, 0 is refused and counted (``rejected_samples``), never integrated. Without IMU
samples (lost or frozen: the vehicle withholds a frozen IMU) the position coasts on the
velocity estimate, so GPS fixes are still compared with a moving prediction. A daemon
restarted in flight ``restore``s home, the baro offset and the heading it saved.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from autopilot.estimation.geodesy import LocalFrame
from autopilot.estimation.yaw_estimator import PARAMS as YAW_PARAMS
from autopilot.estimation.yaw_estimator import YawEstimator
from autopilot.params import ParamRegistry, ParamSpec
from hal.atmosphere import GRAVITY_MPS2, P0_PA, RHO0_KGPM3
from hal.contracts import AirspeedSample, BaroSample, GnssSample, ImuSample, TruthSample

__all__ = ["NavState", "Estimator", "PARAMS"]

COAST_AFTER_S = 0.05  # no IMU propagation for this long: coast the position on the velocity
MAX_SAMPLE_GAP_S = 0.5  # a longer gap between two samples is not integrated
CENTRIPETAL_MIN_TAS_MPS = 3.0  # below it the turn's centripetal term is not taken out
ACCEL_TRUST_BAND_G = (0.5, 1.5)  # the accelerometer levels the attitude only within this band
GPS_COURSE_MIN_SPEED2 = 25.0  # (5 m/s)^2: above it, without a compass, heading follows the course
HISTORY_LEN = 64  # filter states kept to compare a lagged GPS fix with
BARO_TRIM_GAIN = 0.002  # per fix: how fast the baro offset trims toward the GPS altitude
GLITCH_GATE_GROWTH_MPS = 3.0  # the glitch gate widens this fast while dead reckoning...
GLITCH_GATE_GRACE_S = 1.0  # ...after this long without a fix
POSITION_TO_VELOCITY_K = 0.05  # the share of a position innovation fed to the velocity
BARO_LPF_K = 0.2  # per sample: barometric altitude filter
CLIMB_LPF_K = 0.1  # per sample: climb-rate filter
AIR_GAS_CONSTANT = 287.05  # J/(kg K), dry air
MIN_PLAUSIBLE_TEMP_K = 150.0  # a colder reading is not used for the density
MAX_PLAUSIBLE_AIRSPEED_MPS = 200.0
AIRSPEED_LPF_K = 0.5  # per sample: airspeed filter
WIND_MIN_TAS_MPS = 5.0  # the wind is learnt only above this airspeed
WIND_TAU_S = 10.0  # time constant of the wind estimate
DV_LOG_LEN = 128  # IMU samples of integrated specific force kept (1.28 s at 100 Hz)
GPS_TILT_INTERVAL_S = (0.1, 1.0)  # fixes this far apart give a GPS acceleration
GPS_TILT_HOLD_US = 500_000  # a GPS tilt error older than this is not used

PARAMS = (
    ParamSpec("AHRS_KP", 1.0, 0.0, 10.0, "1/s", "attitude filter proportional gain"),
    ParamSpec("AHRS_KI", 0.05, 0.0, 1.0, "1/s^2", "attitude filter gyro-bias gain"),
    ParamSpec(
        "AHRS_GPS_GAIN", 1.0, 0.0, 10.0, "", "GPS acceleration's weight in the roll and pitch correction (0: off)"
    ),
    ParamSpec("AHRS_MAG_DECL", 4.24, -180.0, 180.0, "deg", "magnetic declination (east +)"),
    ParamSpec("AHRS_YAW_KP", 0.3, 0.0, 5.0, "1/s", "heading correction gain"),
    ParamSpec("EKF_POS_K", 0.25, 0.0, 1.0, "", "position correction per GPS fix"),
    ParamSpec("EKF_VEL_K", 0.35, 0.0, 1.0, "", "velocity correction per GPS fix"),
    ParamSpec("EKF_GPS_TMO_S", 1.0, 0.2, 10.0, "s", "GPS silence before dead reckoning"),
    ParamSpec("GPS_LAG_S", 0.1, 0.0, 0.5, "s", "GPS receiver latency"),
    ParamSpec("EKF_GLITCH_M", 40.0, 5.0, 1000.0, "m", "GPS innovation above which a fix is rejected"),
    ParamSpec("EKF_GLITCH_S", 10.0, 1.0, 120.0, "s", "rejected fixes for this long: accept the GPS"),
    ParamSpec("EKF_TAU_OUT_S", 0.25, 0.0, 2.0, "s", "time constant over which GPS corrections reach the output"),
    ParamSpec("ARSPD_FAIL_S", 2.0, 0.5, 20.0, "s", "pitot disagreement before failure"),
    ParamSpec("ARSPD_FAIL_MPS", 5.0, 1.0, 20.0, "m/s", "pitot disagreement threshold"),
    *YAW_PARAMS,
)


@dataclass(slots=True)
class NavState:
    t_us: int = 0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    rates_rads: tuple[float, float, float] = (0.0, 0.0, 0.0)
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    airspeed_mps: float = 0.0
    wind_ne_mps: tuple[float, float] = (0.0, 0.0)
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_msl_m: float = 0.0
    home: LocalFrame | None = None
    attitude_ok: bool = False
    gps_ok: bool = False
    gps_glitch: bool = False
    dead_reckoning: bool = False
    airspeed_ok: bool = True
    last_gps_us: int = -(10**12)
    last_imu_us: int = -(10**12)
    last_baro_us: int = -(10**12)
    last_airspeed_us: int = -(10**12)
    gps_fix_type: int = 0
    gps_num_sats: int = 0
    accel_mps2: tuple[float, float, float] = (0.0, 0.0, -GRAVITY_MPS2)
    pressure_pa: float = P0_PA
    temp_c: float = 15.0
    mag_gauss: tuple[float, float, float] | None = None

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def course_rad(self) -> float:
        vn, ve, _ = self.vel_ned_mps
        return math.atan2(ve, vn) if vn * vn + ve * ve > 0.25 else self.yaw_rad

    @property
    def alt_rel_m(self) -> float:
        return -self.down_m


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _euler_to_quat(roll: float, pitch: float, yaw: float):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


class Estimator:
    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.state = NavState()
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.bias = [0.0, 0.0, 0.0]
        self.last_imu_us: int | None = None
        self.history: deque[tuple[int, float, float, float, float]] = deque(maxlen=HISTORY_LEN)
        self.baro_offset_m: float | None = None
        self.vz_filtered = 0.0
        self.airspeed_raw = 0.0
        self.airspeed_disagree_s = 0.0
        self.use_truth = False
        self.glitch_since_us: int | None = None
        # the filter's own horizontal state (NavState shows it less the unreleased correction)
        self.north_m = self.east_m = 0.0
        self.vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.unreleased = (0.0, 0.0, 0.0, 0.0)  # north m, east m, vn, ve m/s
        self.rejected_samples = 0
        self._propagated_us: int | None = None
        self._restored_yaw: float | None = None
        self._restored_alt = False
        self.heading = YawEstimator()  # used when the IMU has no magnetometer
        # GPS-aided tilt: the specific force integrated in NED, its recent history, the last fix
        self._dv_sum = (0.0, 0.0, 0.0)
        self._dv_log: deque[tuple[int, float, float, float]] = deque(maxlen=DV_LOG_LEN)
        self._last_fix: tuple[int, float, float, float] | None = None  # (t_us less lag, vn, ve, vd)
        self._gps_tilt: tuple[float, float, float] | None = None
        self._gps_tilt_until_us = 0
        self.has_compass = False

    def restore(self, home: LocalFrame, baro_offset_m: float | None, yaw_rad: float) -> None:
        """Resume after an in-flight restart: the saved home (so the first fix lands in the
        old frame), the baro offset (so the altitude is not re-zeroed in the air) and the
        heading (the first attitude takes it unless a magnetometer says otherwise)."""
        self.state.home = home
        self.baro_offset_m = baro_offset_m
        self._restored_alt = baro_offset_m is not None
        self._restored_yaw = yaw_rad

    @staticmethod
    def _finite(*values: float) -> bool:
        return all(math.isfinite(v) for v in values)

    # --- inputs ----------------------------------------------------------------------------
    def on_truth(self, t: TruthSample) -> None:
        s = self.state
        if s.home is None:
            return
        self.north_m, self.east_m, s.down_m = s.home.to_ned(t.lat_deg, t.lon_deg, t.alt_msl_m)
        self.vel_ned_mps = t.vel_ned_mps
        self.unreleased = (0.0, 0.0, 0.0, 0.0)
        s.roll_rad, s.pitch_rad, s.yaw_rad = t.roll_rad, t.pitch_rad, t.yaw_rad
        s.airspeed_mps, s.wind_ne_mps = t.airspeed_mps, t.wind_ne_mps
        self.q = _euler_to_quat(t.roll_rad, t.pitch_rad, t.yaw_rad)

    def on_imu(self, m: ImuSample) -> None:
        s = self.state
        if not self._finite(*m.accel_mps2, *m.gyro_rads) or (
            m.mag_gauss is not None and not self._finite(*m.mag_gauss)
        ):
            self.rejected_samples += 1
            return
        s.accel_mps2 = m.accel_mps2
        s.mag_gauss = m.mag_gauss
        if not math.isnan(m.temp_c):
            s.temp_c = m.temp_c
        if self.last_imu_us is None:
            self.last_imu_us = m.t_us
            self._level_from_accel(m)
            s.last_imu_us = m.t_us
            return
        dt = (m.t_us - self.last_imu_us) * 1e-6
        self.last_imu_us = m.t_us
        s.last_imu_us = m.t_us
        if not 0.0 < dt < MAX_SAMPLE_GAP_S:
            return
        gx, gy, gz = (m.gyro_rads[i] - self.bias[i] for i in range(3))
        s.rates_rads = (gx, gy, gz)
        self.has_compass = m.mag_gauss is not None and any(m.mag_gauss)
        if not self.has_compass and not self.use_truth:
            self._predict_yaw(m, gy, gz, dt)
        if self.use_truth:
            self._propagate_position(m, dt)
            return
        q = self.q
        w, x, y, z = q
        # gravity ("down") direction in body from the current attitude
        dx, dy, dz = 2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z
        tas = s.airspeed_mps if s.airspeed_mps > CENTRIPETAL_MIN_TAS_MPS else 0.0
        fx, fy, fz = m.accel_mps2
        # gravity in body = kinematic acceleration - specific force, with the kinematic
        # acceleration of steady flight along the body x axis: omega x (tas, 0, 0)
        mx, my, mz = -fx, gz * tas - fy, -gy * tas - fz
        norm = math.sqrt(mx * mx + my * my + mz * mz)
        ex = ey = ez = 0.0
        fn, fe, fd = self._to_ned(q, fx, fy, fz)
        sx, sy, sz = self._dv_sum
        self._dv_sum = (sx + fn * dt, sy + fe * dt, sz + fd * dt)
        self._dv_log.append((m.t_us, *self._dv_sum))
        gain = self.p["AHRS_GPS_GAIN"]
        if self._gps_tilt is not None and m.t_us < self._gps_tilt_until_us and gain > 0:
            ex, ey, ez = (gain * e for e in self._gps_tilt)
        elif ACCEL_TRUST_BAND_G[0] * GRAVITY_MPS2 < norm < ACCEL_TRUST_BAND_G[1] * GRAVITY_MPS2:
            mx, my, mz = mx / norm, my / norm, mz / norm
            ex, ey, ez = my * dz - mz * dy, mz * dx - mx * dz, mx * dy - my * dx
        yaw_err = self._yaw_error(m)
        if yaw_err is not None:
            k = self.p["AHRS_YAW_KP"]
            ex += dx * yaw_err * k
            ey += dy * yaw_err * k
            ez += dz * yaw_err * k
        kp, ki = self.p["AHRS_KP"], self.p["AHRS_KI"]
        self.bias[0] -= ki * ex * dt
        self.bias[1] -= ki * ey * dt
        self.bias[2] -= ki * ez * dt
        wx, wy, wz = gx + kp * ex, gy + kp * ey, gz + kp * ez
        dq = _qmul(q, (0.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt))
        q = (w + dq[0], x + dq[1], y + dq[2], z + dq[3])
        n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
        self.q = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        self._update_euler()
        self._propagate_position(m, dt)

    def _dv_at(self, t_us: int) -> tuple[float, float, float] | None:
        """The integrated NED specific force at ``t_us`` (the newest entry not after it)."""
        found = None
        for entry in self._dv_log:
            if entry[0] > t_us:
                break
            found = entry
        return found[1:] if found is not None else None

    def _gps_tilt_error(self, g: GnssSample) -> None:
        """Compare the specific force integrated since the last fix with what the GPS velocity
        change says it was; keep the tilt error (body axes) until the next fix."""
        lag_us = int(self.p["GPS_LAG_S"] * 1e6)
        t_fix = g.t_us - lag_us
        vn, ve, vd = g.vel_ned_mps
        last, self._last_fix = self._last_fix, (t_fix, vn, ve, vd)
        if last is None:
            return
        interval = (t_fix - last[0]) * 1e-6
        if not GPS_TILT_INTERVAL_S[0] <= interval <= GPS_TILT_INTERVAL_S[1]:
            return
        a, b = self._dv_at(t_fix), self._dv_at(last[0])
        if a is None or b is None:
            return
        meas = (a[0] - b[0], a[1] - b[1], a[2] - b[2])
        expect = (vn - last[1], ve - last[2], vd - last[3] - GRAVITY_MPS2 * interval)
        norm_m = math.sqrt(sum(x * x for x in meas))
        norm_e = math.sqrt(sum(x * x for x in expect))
        lo, hi = (k * GRAVITY_MPS2 * interval for k in ACCEL_TRUST_BAND_G)
        if not (lo < norm_m < hi and lo < norm_e < hi):
            return
        # the rotation taking the measured vector to the expected one, without its vertical part
        cn = (meas[1] * expect[2] - meas[2] * expect[1]) / (norm_m * norm_e)
        ce = (meas[2] * expect[0] - meas[0] * expect[2]) / (norm_m * norm_e)
        w, x, y, z = self.q
        conj = (w, -x, -y, -z)
        self._gps_tilt = self._to_ned(conj, cn, ce, 0.0)
        self._gps_tilt_until_us = g.t_us + GPS_TILT_HOLD_US

    def _predict_yaw(self, m: ImuSample, gy: float, gz: float, dt: float) -> None:
        """The compass-free yaw filter's step: the specific force levelled by roll and pitch
        (forward, right) and the Euler yaw rate."""
        s = self.state
        cr, sr, cp, sp = math.cos(s.roll_rad), math.sin(s.roll_rad), math.cos(s.pitch_rad), math.sin(s.pitch_rad)
        if cp < 1e-3:
            return
        fx, fy, fz = m.accel_mps2
        level = (cp * fx + sp * sr * fy + sp * cr * fz, cr * fy - sr * fz)
        p = self.p
        self.heading.predict(level, (gy * sr + gz * cr) / cp, dt, p["YAW_ACC_NSE"], p["YAW_RATE_NSE"])

    @staticmethod
    def _to_ned(q, bx: float, by: float, bz: float) -> tuple[float, float, float]:
        w, x, y, z = q
        return (
            (1 - 2 * (y * y + z * z)) * bx + 2 * (x * y - w * z) * by + 2 * (x * z + w * y) * bz,
            2 * (x * y + w * z) * bx + (1 - 2 * (x * x + z * z)) * by + 2 * (y * z - w * x) * bz,
            2 * (x * z - w * y) * bx + 2 * (y * z + w * x) * by + (1 - 2 * (x * x + y * y)) * bz,
        )

    def _yaw_error(self, m: ImuSample) -> float | None:
        s = self.state
        if m.mag_gauss is not None and any(m.mag_gauss):
            bx, by, bz = m.mag_gauss
            cr, sr, cp, sp = (math.cos(s.roll_rad), math.sin(s.roll_rad), math.cos(s.pitch_rad), math.sin(s.pitch_rad))
            hx = bx * cp + by * sr * sp + bz * cr * sp
            hy = by * cr - bz * sr
            heading = math.atan2(-hy, hx) + math.radians(self.p["AHRS_MAG_DECL"])
            return math.remainder(heading - s.yaw_rad, math.tau)
        if self.heading.yaw is not None:
            return math.remainder(self.heading.yaw - s.yaw_rad, math.tau)
        vn, ve, _ = self.vel_ned_mps
        if s.gps_ok and vn * vn + ve * ve > GPS_COURSE_MIN_SPEED2:
            return math.remainder(math.atan2(ve, vn) - s.yaw_rad, math.tau)
        return None

    def _level_from_accel(self, m: ImuSample) -> None:
        fx, fy, fz = m.accel_mps2
        roll = math.atan2(-fy, -fz)
        pitch = math.atan2(fx, math.hypot(fy, fz))
        yaw = self._restored_yaw or 0.0
        self.q = _euler_to_quat(roll, pitch, yaw)
        self._update_euler()
        if m.mag_gauss is not None and any(m.mag_gauss):
            err = self._yaw_error(m)
            if err is not None:
                self.q = _euler_to_quat(roll, pitch, err)
                self._update_euler()
        self.state.attitude_ok = True

    def _update_euler(self) -> None:
        w, x, y, z = self.q
        s = self.state
        s.roll_rad = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        s.pitch_rad = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        s.yaw_rad = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def _propagate_position(self, m: ImuSample, dt: float) -> None:
        s = self.state
        if s.home is None:
            return
        if self.use_truth:
            return
        self._propagated_us = m.t_us
        gps_timeout = (m.t_us - s.last_gps_us) * 1e-6 > self.p["EKF_GPS_TMO_S"]
        s.dead_reckoning = gps_timeout
        s.gps_ok = not gps_timeout
        vn, ve, vd = self.vel_ned_mps
        if gps_timeout:
            cp = math.cos(s.pitch_rad)
            vn = s.airspeed_mps * cp * math.cos(s.yaw_rad) + s.wind_ne_mps[0]
            ve = s.airspeed_mps * cp * math.sin(s.yaw_rad) + s.wind_ne_mps[1]
        else:
            an, ae, ad = self._to_ned(self.q, *m.accel_mps2)
            vn += an * dt
            ve += ae * dt
        vd = self.vz_filtered
        self.north_m += vn * dt
        self.east_m += ve * dt
        self.vel_ned_mps = (vn, ve, vd)
        self.history.append((m.t_us, self.north_m, self.east_m, vn, ve))
        tau = self.p["EKF_TAU_OUT_S"]
        keep = max(0.0, 1.0 - dt / tau) if tau > 0 else 0.0
        un, ue, uvn, uve = self.unreleased
        self.unreleased = (un * keep, ue * keep, uvn * keep, uve * keep)

    def _coast(self, t_us: int) -> None:
        """No IMU propagation lately: move the position on the velocity (dead-reckoned when the
        GPS is silent too)."""
        s = self.state
        if s.home is None or self.use_truth or self._propagated_us is None:
            return
        dt = (t_us - self._propagated_us) * 1e-6
        if dt < COAST_AFTER_S:
            return
        vn, ve, vd = self.vel_ned_mps
        if (t_us - s.last_gps_us) * 1e-6 > self.p["EKF_GPS_TMO_S"]:
            s.dead_reckoning, s.gps_ok = True, False
            cp = math.cos(s.pitch_rad)
            vn = s.airspeed_mps * cp * math.cos(s.yaw_rad) + s.wind_ne_mps[0]
            ve = s.airspeed_mps * cp * math.sin(s.yaw_rad) + s.wind_ne_mps[1]
            self.vel_ned_mps = (vn, ve, vd)
        self.north_m += vn * dt
        self.east_m += ve * dt
        self._propagated_us = t_us

    def on_gnss(self, g: GnssSample) -> None:
        s = self.state
        if not (
            self._finite(g.lat_deg, g.lon_deg, g.alt_msl_m, *g.vel_ned_mps)
            and -90.0 <= g.lat_deg <= 90.0
            and -180.0 <= g.lon_deg <= 180.0
        ) or (g.fix_type >= 3 and g.lat_deg == 0.0 and g.lon_deg == 0.0):
            self.rejected_samples += 1
            return
        s.gps_fix_type, s.gps_num_sats = g.fix_type, g.num_sats
        if g.fix_type < 3:
            return
        if s.home is None:
            s.home = LocalFrame(g.lat_deg, g.lon_deg, g.alt_msl_m)
            self.vel_ned_mps = g.vel_ned_mps
        n, e, d = s.home.to_ned(g.lat_deg, g.lon_deg, g.alt_msl_m)
        if self.use_truth:
            s.last_gps_us, s.gps_ok = g.t_us, True
            return
        if self.baro_offset_m is not None:
            # pull the barometric altitude slowly toward GPS: a larger offset lowers the estimate
            self.baro_offset_m -= BARO_TRIM_GAIN * ((-d) - (-s.down_m))
        lag_us = self.p["GPS_LAG_S"] * 1e6
        ref = None
        for h in self.history:
            if h[0] <= g.t_us - lag_us:
                ref = h
        if ref is None or s.dead_reckoning:
            ref = (g.t_us, self.north_m, self.east_m, *self.vel_ned_mps[:2])
        kp, kv = self.p["EKF_POS_K"], self.p["EKF_VEL_K"]
        innovation = math.hypot(n - ref[1], e - ref[2])
        # dead reckoning drifts: the gate widens by 3 m per second without a fix
        gate = self.p["EKF_GLITCH_M"] + GLITCH_GATE_GROWTH_MPS * max(
            0.0, (g.t_us - s.last_gps_us) * 1e-6 - GLITCH_GATE_GRACE_S
        )
        if innovation > gate:
            if self.glitch_since_us is None:
                self.glitch_since_us = g.t_us
            if (g.t_us - self.glitch_since_us) * 1e-6 < self.p["EKF_GLITCH_S"]:
                s.gps_glitch = True  # reject the fix: keep dead-reckoning on the inertial estimate
                return
        self.glitch_since_us = None
        s.gps_glitch = False
        s.last_gps_us = g.t_us
        s.gps_ok = True
        self._gps_tilt_error(g)
        if not self.has_compass:
            p = self.p
            self.heading.fuse(
                g.vel_ned_mps[0],
                g.vel_ned_mps[1],
                p["GPS_LAG_S"],
                p["YAW_VEL_NSE"],
                int(p["YAW_RESET_REJ"]),
                int(p["YAW_RESET_MAX"]),
            )
        if s.dead_reckoning or innovation > gate:
            self.north_m, self.east_m = n, e
            self.vel_ned_mps = g.vel_ned_mps
            self.unreleased = (0.0, 0.0, 0.0, 0.0)
            self.history.clear()
            s.dead_reckoning = False
            return
        dn, de = n - ref[1], e - ref[2]
        dvn, dve = g.vel_ned_mps[0] - ref[3], g.vel_ned_mps[1] - ref[4]
        cvn, cve = kv * dvn + POSITION_TO_VELOCITY_K * dn, kv * dve + POSITION_TO_VELOCITY_K * de
        self.north_m += kp * dn
        self.east_m += kp * de
        vn, ve, vd = self.vel_ned_mps
        self.vel_ned_mps = (vn + cvn, ve + cve, vd)
        un, ue, uvn, uve = self.unreleased
        self.unreleased = (un + kp * dn, ue + kp * de, uvn + cvn, uve + cve)
        self.history = deque(((h[0], h[1] + kp * dn, h[2] + kp * de, h[3], h[4]) for h in self.history), maxlen=64)

    def on_baro(self, b: BaroSample) -> None:
        s = self.state
        if not self._finite(b.pressure_pa, b.pressure_alt_m):
            self.rejected_samples += 1
            return
        s.pressure_pa = b.pressure_pa
        dt = (b.t_us - s.last_baro_us) * 1e-6
        s.last_baro_us = b.t_us
        if s.home is None:
            return
        if self.baro_offset_m is None:
            self.baro_offset_m = b.pressure_alt_m
            return
        if self.use_truth:
            return
        alt = b.pressure_alt_m - self.baro_offset_m
        if self._restored_alt:  # resumed in the air: start at the altitude, not at zero
            self._restored_alt = False
            s.down_m = -alt
        prev = -s.down_m
        s.down_m = -(prev + BARO_LPF_K * (alt - prev))
        if 0.0 < dt < MAX_SAMPLE_GAP_S:
            climb = (-s.down_m - prev) / dt
            self.vz_filtered += CLIMB_LPF_K * (-climb - self.vz_filtered)

    def on_airspeed(self, a: AirspeedSample) -> None:
        s = self.state
        if not (math.isfinite(a.airspeed_mps) and 0.0 <= a.airspeed_mps < MAX_PLAUSIBLE_AIRSPEED_MPS):
            self.rejected_samples += 1
            return
        dt = (a.t_us - s.last_airspeed_us) * 1e-6
        s.last_airspeed_us = a.t_us
        if self.use_truth:
            return
        t_k = s.temp_c + 273.15
        rho = s.pressure_pa / (AIR_GAS_CONSTANT * t_k) if t_k > MIN_PLAUSIBLE_TEMP_K else RHO0_KGPM3
        tas = a.airspeed_mps * math.sqrt(RHO0_KGPM3 / rho)
        self.airspeed_raw = tas
        vn, ve, _ = self.vel_ned_mps
        synthetic = math.hypot(vn - s.wind_ne_mps[0], ve - s.wind_ne_mps[1])
        if s.gps_ok and 0.0 < dt < MAX_SAMPLE_GAP_S:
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
            if s.gps_ok and tas > WIND_MIN_TAS_MPS and 0.0 < dt < MAX_SAMPLE_GAP_S:
                cp = math.cos(s.pitch_rad)
                wn = vn - tas * cp * math.cos(s.yaw_rad)
                we = ve - tas * cp * math.sin(s.yaw_rad)
                k = dt / WIND_TAU_S
                s.wind_ne_mps = (
                    s.wind_ne_mps[0] + k * (wn - s.wind_ne_mps[0]),
                    s.wind_ne_mps[1] + k * (we - s.wind_ne_mps[1]),
                )
        else:
            s.airspeed_mps = synthetic if s.gps_ok else s.airspeed_mps

    def finish(self, t_us: int) -> NavState:
        s = self.state
        s.t_us = t_us
        self._coast(t_us)
        if self.use_truth and (t_us - s.last_gps_us) * 1e-6 > self.p["EKF_GPS_TMO_S"]:
            s.gps_ok = False  # the truth switch replaces the estimate, not the GPS health
        un, ue, uvn, uve = self.unreleased
        s.north_m, s.east_m = self.north_m - un, self.east_m - ue
        vn, ve, vd = self.vel_ned_mps
        s.vel_ned_mps = (vn - uvn, ve - uve, vd)
        if s.home is not None:
            s.lat_deg, s.lon_deg, s.alt_msl_m = s.home.to_lla(s.north_m, s.east_m, s.down_m)
        return s
