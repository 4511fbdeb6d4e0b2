"""Attitude: roll, pitch and heading from the gyro, the accelerometer, GPS and a compass if any.

Theory of operation
-------------------
A Mahony complementary filter on a quaternion (body -> NED). The gyro is integrated; the
accelerometer corrects roll and pitch, but only after the kinematic acceleration is taken
out: in a coordinated turn the specific force is tilted with the aircraft, and a plain
levelling filter would read near-zero bank. The expected kinematic acceleration in the body
is the centripetal term omega x v_body with v_body = (TAS, 0, 0) from the pitot (the
along-track acceleration of cruise is small and is left out; adding the GPS acceleration too
would count the centripetal term twice). With GPS, roll and pitch are instead corrected by the
GPS acceleration (AHRS_GPS_GAIN, as ArduPilot's DCM does): the specific force integrated in
NED between two fixes up to a second apart must equal the change of GPS velocity less gravity
over the same interval (the fixes' latency allowed for); the rotation between the two vectors, less its part
about the vertical, is the tilt error. This sees every acceleration the aircraft really has (a
gust's push as well as the turn), which the centripetal model cannot, and it is what keeps the
tilt, and so a compass-free heading, right in turbulence. The GPS velocity's noise (0.08 m/s at
4 Hz) enters the tilt through it; with a compass, which holds the heading by itself, its weight
is halved (``COMPASS_GPS_GAIN_SCALE``): the tilt's noise halves (0.28 to 0.15 degrees RMS over a
64-run campaign, calibrated boards) and the bank flown stays within a degree of NAV_BANK_MAX.
Without a compass the full weight is kept: the tilt then carries the heading too, and at half
weight the compass-free heading through a GPS loss came back worse (3.1 to 5.7 degrees RMS,
``gps_loss_wind``).
Known limit (measured in SITL with ``minave sitl --no-compass``): without a compass, for any one acceleration a heading
error can be partly explained by a tilt error, so in long, smooth turns some heading error
hides in the tilt; the compass-free yaw filter estimates the tilt's effect beside the yaw to
separate them. A single error-state filter over attitude, velocity and wind would do better
still; it is not built.

Heading is corrected by the tilt-compensated magnetometer where present (declination
AHRS_MAG_DECL). Without one (the MINAVE I's CHR-6d) it is corrected toward the compass-free
yaw filter (``yaw_estimator``: an EKF on [v_n, v_e, yaw] driven by the accelerometer and
corrected by GPS velocity, seeded by a Gaussian-sum yaw bank, as ArduPilot's EKF-GSF); until
that filter has a heading, toward the GPS course above 5 m/s. Gyro biases are integrated from
the same error (the filter's integral term).
"""

from __future__ import annotations

import math
from collections import deque

from autopilot.estimation.state import NavState
from autopilot.estimation.yaw_estimator import PARAMS as YAW_PARAMS
from autopilot.estimation.yaw_estimator import YawEstimator
from autopilot.params import ParamRegistry, ParamSpec
from hal.atmosphere import GRAVITY_MPS2
from hal.contracts import GnssSample, ImuSample

__all__ = ["AttitudeFilter", "PARAMS", "body_to_ned", "euler_to_quat"]

Quaternion = tuple[float, float, float, float]

CENTRIPETAL_MIN_TAS_MPS = 3.0  # below it the turn's centripetal term is not taken out
ACCEL_TRUST_BAND_G = (0.5, 1.5)  # the accelerometer levels the attitude only within this band
GPS_COURSE_MIN_SPEED2 = 25.0  # (5 m/s)^2: above it, without a compass, heading follows the course
DV_LOG_LEN = 192  # IMU samples of integrated specific force kept (1.92 s at 100 Hz)
GPS_TILT_INTERVAL_S = (0.1, 1.0)  # fixes this far apart give a GPS acceleration
GPS_TILT_FIXES_KEPT = 16  # recent fixes, the oldest within the interval is the baseline
GPS_TILT_HOLD_US = 500_000  # a GPS tilt error older than this is not used
COMPASS_GPS_GAIN_SCALE = 0.5  # with a compass the GPS acceleration levels only (see above)

PARAMS = (
    ParamSpec("AHRS_KP", 1.0, 0.0, 10.0, "1/s", "attitude filter proportional gain"),
    ParamSpec("AHRS_KI", 0.05, 0.0, 1.0, "1/s^2", "attitude filter gyro-bias gain"),
    ParamSpec(
        "AHRS_GPS_GAIN", 1.0, 0.0, 10.0, "", "GPS acceleration's weight in the roll and pitch correction (0: off)"
    ),
    ParamSpec("AHRS_MAG_DECL", 4.24, -180.0, 180.0, "deg", "magnetic declination (east +)"),
    ParamSpec("AHRS_YAW_KP", 0.3, 0.0, 5.0, "1/s", "heading correction gain"),
    *YAW_PARAMS,
)


def quat_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quaternion:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def body_to_ned(q: Quaternion, bx: float, by: float, bz: float) -> tuple[float, float, float]:
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z)) * bx + 2 * (x * y - w * z) * by + 2 * (x * z + w * y) * bz,
        2 * (x * y + w * z) * bx + (1 - 2 * (x * x + z * z)) * by + 2 * (y * z - w * x) * bz,
        2 * (x * z - w * y) * bx + 2 * (y * z + w * x) * by + (1 - 2 * (x * x + y * y)) * bz,
    )


def _has_compass(m: ImuSample) -> bool:
    return m.mag_gauss is not None and any(m.mag_gauss)


class AttitudeFilter:
    """Writes roll, pitch, yaw and ``attitude_ok`` of the ``NavState``; reads its airspeed and
    GPS health. ``vel_ned`` arguments are the navigation filter's velocity (the GPS course)."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        self.q: Quaternion = (1.0, 0.0, 0.0, 0.0)
        self.bias = [0.0, 0.0, 0.0]
        self.heading = YawEstimator()  # used when the IMU has no magnetometer
        self.has_compass = False
        self.restored_yaw: float | None = None  # the first attitude's heading after a restart
        # GPS-aided tilt: the specific force integrated in NED, its recent history, the last fix
        self._dv_sum = (0.0, 0.0, 0.0)
        self._dv_log: deque[tuple[int, float, float, float]] = deque(maxlen=DV_LOG_LEN)
        self._fixes: deque[tuple[int, float, float, float]] = deque(maxlen=GPS_TILT_FIXES_KEPT)  # t less lag, v
        self._gps_tilt: tuple[float, float, float] | None = None
        self._gps_tilt_until_us = 0

    def rates(self, m: ImuSample) -> tuple[float, float, float]:
        """The body rates less the estimated gyro biases."""
        gx, gy, gz = (m.gyro_rads[i] - self.bias[i] for i in range(3))
        return gx, gy, gz

    def level(self, m: ImuSample, s: NavState, vel_ned: tuple[float, float, float]) -> None:
        """The first attitude: roll and pitch from the accelerometer, the heading from the
        compass, else the restored heading, else north."""
        fx, fy, fz = m.accel_mps2
        roll = math.atan2(-fy, -fz)
        pitch = math.atan2(fx, math.hypot(fy, fz))
        yaw = self.restored_yaw or 0.0
        self.q = euler_to_quat(roll, pitch, yaw)
        self._update_euler(s)
        if _has_compass(m):
            err = self._yaw_error(m, s, vel_ned)
            if err is not None:
                self.q = euler_to_quat(roll, pitch, err)
                self._update_euler(s)
        s.attitude_ok = True

    def update(
        self,
        m: ImuSample,
        dt: float,
        rates: tuple[float, float, float],
        s: NavState,
        vel_ned: tuple[float, float, float],
    ) -> None:
        """One IMU sample: the compass-free yaw filter's prediction, then the quaternion's."""
        gx, gy, gz = rates
        self.has_compass = _has_compass(m)
        if not self.has_compass:
            self._predict_yaw(m, s, gy, gz, dt)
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
        fn, fe, fd = body_to_ned(q, fx, fy, fz)
        sx, sy, sz = self._dv_sum
        self._dv_sum = (sx + fn * dt, sy + fe * dt, sz + fd * dt)
        self._dv_log.append((m.t_us, *self._dv_sum))
        gain = self.p["AHRS_GPS_GAIN"] * (COMPASS_GPS_GAIN_SCALE if self.has_compass else 1.0)
        if self._gps_tilt is not None and m.t_us < self._gps_tilt_until_us and gain > 0:
            ex, ey, ez = (gain * e for e in self._gps_tilt)
        elif ACCEL_TRUST_BAND_G[0] * GRAVITY_MPS2 < norm < ACCEL_TRUST_BAND_G[1] * GRAVITY_MPS2:
            mx, my, mz = mx / norm, my / norm, mz / norm
            ex, ey, ez = my * dz - mz * dy, mz * dx - mx * dz, mx * dy - my * dx
        yaw_err = self._yaw_error(m, s, vel_ned)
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
        dq = quat_mul(q, (0.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt))
        q = (w + dq[0], x + dq[1], y + dq[2], z + dq[3])
        n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
        self.q = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        self._update_euler(s)

    def on_fix(self, g: GnssSample) -> None:
        """An accepted GPS fix: the tilt error it shows, and the compass-free yaw filter's
        correction."""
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

    def _dv_at(self, t_us: int) -> tuple[float, float, float] | None:
        """The integrated NED specific force at ``t_us`` (the newest entry not after it)."""
        found = None
        for entry in self._dv_log:
            if entry[0] > t_us:
                break
            found = entry
        return found[1:] if found is not None else None

    def _gps_tilt_error(self, g: GnssSample) -> None:
        """Compare the specific force integrated since the oldest recent fix (up to
        ``GPS_TILT_INTERVAL_S[1]`` back) with what the GPS velocity change says it was; keep
        the tilt error (body axes) until the next fix. Over the longest baseline a fix's
        velocity noise is divided by the most time (fix to fix, 4 Hz, the GPS's 0.08 m/s moved
        the attitude about 0.4 degrees RMS); a shorter one (after start or a gap) is noisier
        and is weighted by its length."""
        lag_us = int(self.p["GPS_LAG_S"] * 1e6)
        t_fix = g.t_us - lag_us
        vn, ve, vd = g.vel_ned_mps
        lo_us, hi_us = (int(x * 1e6) for x in GPS_TILT_INTERVAL_S)
        fixes = self._fixes
        while fixes and t_fix - fixes[0][0] > hi_us:
            fixes.popleft()
        a = self._dv_at(t_fix)
        found = None  # the oldest fix with its integrated specific force still in the log
        for fix in fixes:
            if t_fix - fix[0] < lo_us:
                break
            dv = self._dv_at(fix[0])
            if dv is not None:
                found = fix, dv
                break
        fixes.append((t_fix, vn, ve, vd))
        if a is None or found is None:
            return
        base, b = found
        interval = (t_fix - base[0]) * 1e-6
        meas = (a[0] - b[0], a[1] - b[1], a[2] - b[2])
        expect = (vn - base[1], ve - base[2], vd - base[3] - GRAVITY_MPS2 * interval)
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
        weight = interval / GPS_TILT_INTERVAL_S[1]  # a shorter baseline, a noisier error
        self._gps_tilt = body_to_ned(conj, weight * cn, weight * ce, 0.0)
        self._gps_tilt_until_us = g.t_us + GPS_TILT_HOLD_US

    def _predict_yaw(self, m: ImuSample, s: NavState, gy: float, gz: float, dt: float) -> None:
        """The compass-free yaw filter's step: the specific force levelled by roll and pitch
        (forward, right) and the Euler yaw rate."""
        cr, sr, cp, sp = math.cos(s.roll_rad), math.sin(s.roll_rad), math.cos(s.pitch_rad), math.sin(s.pitch_rad)
        if cp < 1e-3:
            return
        fx, fy, fz = m.accel_mps2
        level = (cp * fx + sp * sr * fy + sp * cr * fz, cr * fy - sr * fz)
        p = self.p
        self.heading.predict(level, (gy * sr + gz * cr) / cp, dt, p["YAW_ACC_NSE"], p["YAW_RATE_NSE"])

    def _yaw_error(self, m: ImuSample, s: NavState, vel_ned: tuple[float, float, float]) -> float | None:
        if m.mag_gauss is not None and any(m.mag_gauss):
            bx, by, bz = m.mag_gauss
            cr, sr, cp, sp = (math.cos(s.roll_rad), math.sin(s.roll_rad), math.cos(s.pitch_rad), math.sin(s.pitch_rad))
            hx = bx * cp + by * sr * sp + bz * cr * sp
            hy = by * cr - bz * sr
            heading = math.atan2(-hy, hx) + math.radians(self.p["AHRS_MAG_DECL"])
            return math.remainder(heading - s.yaw_rad, math.tau)
        if self.heading.yaw is not None:
            return math.remainder(self.heading.yaw - s.yaw_rad, math.tau)
        vn, ve, _ = vel_ned
        if s.gps_ok and vn * vn + ve * ve > GPS_COURSE_MIN_SPEED2:
            return math.remainder(math.atan2(ve, vn) - s.yaw_rad, math.tau)
        return None

    def _update_euler(self, s: NavState) -> None:
        w, x, y, z = self.q
        s.roll_rad = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        s.pitch_rad = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        s.yaw_rad = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
