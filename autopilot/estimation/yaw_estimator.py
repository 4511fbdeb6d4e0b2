"""Heading without a compass: an EKF on [v_north, v_east, yaw] driven by the accelerometer,
corrected by GPS velocity, seeded by a Gaussian-sum bank of the same filter.

Theory of operation
-------------------
The attitude filter knows roll and pitch from gravity, but nothing in the IMU alone says
which way is north. GPS velocity does, through acceleration: rotating the measured specific
force from the body into a level frame aligned with the aircraft (by roll and pitch) gives
the horizontal kinematic acceleration in that heading-aligned frame; rotating it by yaw gives
it in north-east. Integrated, it must reproduce the change of GPS velocity, and only the
right yaw does so. This is ArduPilot's EKF-GSF model (``EKFGSF_yaw``): the state is
[v_n, v_e, yaw]; predict with the delta velocity of each IMU sample rotated by yaw (its
Jacobian is what couples yaw to velocity) and yaw with the gyro's Euler yaw rate; update with
GPS north-east velocity (its latency compensated by the current acceleration). Wind does not
enter at all, so turbulence, which moves the air but not the inertial frame, does not bias
the heading; every change of velocity (a turn, a gust's push) informs it. Straight, steady
flight adds no information and the yaw variance grows with the gyro noise until the next
turn.

The main filter adds two states, the horizontal acceleration the attitude filter's tilt error
puts into the levelled specific force (g times that error, a slow random walk). For one
acceleration a small heading error and a small tilt error look alike; over time they do not,
since the tilt's contribution stays put in north-east while a heading error's turns with the
aircraft's acceleration, and estimating both is what keeps the heading from drifting into the
tilt in long smooth turns.

The first heading comes from GSF_MODELS copies of the filter started at yaws spread round the
circle (-144, -72, 0, 72, 144 deg, as ArduPilot's), each weighted by the Gaussian likelihood
of its innovations; the bank's yaw is their weighted circular mean, valid once its spread is
below GSF_VALID_DEG; then the main filter starts from it. An innovation beyond GATE_SIGMA is
not fused; after YAW_RESET_REJ fixes in a row that are rejected, or whose heading is more than
DISAGREE_DEG from the bank's, the main filter is reset from the bank (at most YAW_RESET_MAX
times), as EKF3 does with EK3_GSF_RST_MAX; the tilt states are bounded to TILT_BIAS_MAX, so
they cannot explain away a wrong heading.

The estimator uses this yaw as the attitude filter's heading reference (in place of a
magnetometer), so heading, not course, is what dead reckoning, the wind estimate and the law
see: the wind comes from GPS velocity less the airspeed along that heading (zero sideslip),
and with the GPS gone the ground velocity is the airspeed along the heading plus that wind,
crab included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.params import ParamSpec

__all__ = ["PARAMS", "YawEstimator", "YawBank", "GSF_MODELS"]

GSF_MODELS = 5
GSF_VALID_DEG = 15.0
GATE_SIGMA = 5.0
MIN_GPS_SPEED_MPS = 3.0  # below it a fix says little about the heading
INITIAL_VEL_VAR = 1.0**2
INITIAL_YAW_VAR = math.radians(72.0 / 2) ** 2  # half the spacing of the bank's headings
TILT_BIAS_VAR = 0.5**2  # (m/s^2)^2: the attitude filter's tilt error, times g, at the start
TILT_BIAS_MAX = 1.0  # m/s^2: g x 6 deg, more than a working attitude filter is ever off
DISAGREE_DEG = 45.0  # main filter and bank further apart than this: toward a reset
TILT_BIAS_NSE = 0.2  # m/s^2 per sqrt(s): how fast that error may wander

PARAMS = (
    ParamSpec("YAW_ACC_NSE", 2.0, 0.1, 10.0, "m/s^2", "accelerometer noise of the compass-free yaw filter"),
    ParamSpec("YAW_VEL_NSE", 0.25, 0.05, 5.0, "m/s", "GPS velocity noise of the compass-free yaw filter"),
    ParamSpec("YAW_RATE_NSE", 0.1, 0.001, 1.0, "rad/s", "gyro yaw-rate noise of the compass-free yaw filter"),
    ParamSpec("YAW_RESET_REJ", 10, 2, 100, "", "rejected fixes in a row before a reset from the bank", integer=True),
    ParamSpec("YAW_RESET_MAX", 2, 0, 10, "", "resets from the yaw bank per flight", integer=True),
)


def _wrap(a: float) -> float:
    return math.remainder(a, math.tau)


@dataclass(slots=True)
class _Ekf:
    """[vn, ve, yaw] and the upper triangle of its covariance."""

    vn: float
    ve: float
    yaw: float
    p00: float = INITIAL_VEL_VAR
    p01: float = 0.0
    p02: float = 0.0
    p11: float = INITIAL_VEL_VAR
    p12: float = 0.0
    p22: float = INITIAL_YAW_VAR

    def predict(self, dx: float, dy: float, dyaw: float, q_vel: float, q_yaw: float) -> None:
        """(dx, dy): delta velocity in the heading-aligned level frame; dyaw: yaw increment."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dvn, dve = c * dx - s * dy, s * dx + c * dy
        self.vn += dvn
        self.ve += dve
        self.yaw = _wrap(self.yaw + dyaw)
        f02, f12 = -dve, dvn  # d(increment)/d(yaw)
        p02, p12, p22 = self.p02, self.p12, self.p22
        self.p00 += 2 * f02 * p02 + f02 * f02 * p22 + q_vel
        self.p01 += f02 * p12 + f12 * p02 + f02 * f12 * p22
        self.p11 += 2 * f12 * p12 + f12 * f12 * p22 + q_vel
        self.p02 = p02 + f02 * p22
        self.p12 = p12 + f12 * p22
        self.p22 = p22 + q_yaw

    def innovation(self, vn: float, ve: float, r: float) -> tuple[float, float, float, float, float]:
        """(innovation n, e, and S = P_vv + R as s00, s01, s11)."""
        return vn - self.vn, ve - self.ve, self.p00 + r, self.p01, self.p11 + r

    def update(self, yn: float, ye: float, s00: float, s01: float, s11: float) -> None:
        det = s00 * s11 - s01 * s01
        if det <= 0:
            return
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        p00, p01, p02, p11, p12, p22 = self.p00, self.p01, self.p02, self.p11, self.p12, self.p22
        # K = P H^T S^-1, H = [I 0]: the first two columns of P times S^-1
        k00, k01 = p00 * i00 + p01 * i01, p00 * i01 + p01 * i11
        k10, k11 = p01 * i00 + p11 * i01, p01 * i01 + p11 * i11
        k20, k21 = p02 * i00 + p12 * i01, p02 * i01 + p12 * i11
        self.vn += k00 * yn + k01 * ye
        self.ve += k10 * yn + k11 * ye
        self.yaw = _wrap(self.yaw + k20 * yn + k21 * ye)
        # P = P - K H P
        self.p00 = p00 - (k00 * p00 + k01 * p01)
        self.p01 = p01 - (k00 * p01 + k01 * p11)
        self.p02 = p02 - (k00 * p02 + k01 * p12)
        self.p11 = p11 - (k10 * p01 + k11 * p11)
        self.p12 = p12 - (k10 * p02 + k11 * p12)
        self.p22 = max(p22 - (k20 * p02 + k21 * p12), 1e-9)


class _TiltAwareEkf:
    """The main filter: [vn, ve, yaw, bn, be], where (bn, be) is the horizontal acceleration the
    attitude filter's tilt error adds to the levelled specific force (g times the tilt error),
    a slow random walk. Estimating it beside yaw is what separates the two: a tilt error stays
    fixed in north-east while the acceleration a heading error produces turns with the
    aircraft's acceleration."""

    N = 5

    def __init__(self, vn: float, ve: float, yaw: float, p_v: float, p_yaw: float, p_b: float) -> None:
        self.x = [vn, ve, yaw, 0.0, 0.0]
        self.P = [[0.0] * 5 for _ in range(5)]
        self.P[0][0] = self.P[1][1] = p_v
        self.P[2][2] = p_yaw
        self.P[3][3] = self.P[4][4] = p_b

    @property
    def yaw(self) -> float:
        return self.x[2]

    def predict(self, dx: float, dy: float, dyaw: float, dt: float, q_vel: float, q_yaw: float, q_b: float) -> None:
        x, P = self.x, self.P
        c, s = math.cos(x[2]), math.sin(x[2])
        dvn, dve = c * dx - s * dy, s * dx + c * dy
        x[0] += dvn + x[3] * dt
        x[1] += dve + x[4] * dt
        x[2] = _wrap(x[2] + dyaw)
        f02, f12 = -dve, dvn
        # F = I with F[0][2] = f02, F[0][3] = dt, F[1][2] = f12, F[1][4] = dt: rows, then columns
        r0 = [P[0][j] + f02 * P[2][j] + dt * P[3][j] for j in range(5)]
        r1 = [P[1][j] + f12 * P[2][j] + dt * P[4][j] for j in range(5)]
        P[0], P[1] = r0, r1
        for row in P:
            row[0] = row[0] + f02 * row[2] + dt * row[3]
            row[1] = row[1] + f12 * row[2] + dt * row[4]
        P[0][0] += q_vel
        P[1][1] += q_vel
        P[2][2] += q_yaw
        P[3][3] += q_b
        P[4][4] += q_b

    def innovation(self, vn: float, ve: float, r: float) -> tuple[float, float, float, float, float]:
        P = self.P
        return vn - self.x[0], ve - self.x[1], P[0][0] + r, P[0][1], P[1][1] + r

    def update(self, yn: float, ye: float, s00: float, s01: float, s11: float) -> None:
        det = s00 * s11 - s01 * s01
        if det <= 0:
            return
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        P = self.P
        K = [(P[i][0] * i00 + P[i][1] * i01, P[i][0] * i01 + P[i][1] * i11) for i in range(5)]
        for i in range(5):
            self.x[i] += K[i][0] * yn + K[i][1] * ye
        self.x[2] = _wrap(self.x[2])
        for i in (3, 4):  # a tilt effect beyond any plausible attitude error is not believed
            self.x[i] = max(-TILT_BIAS_MAX, min(TILT_BIAS_MAX, self.x[i]))
        h0, h1 = list(P[0]), list(P[1])
        for i in range(5):
            for j in range(5):
                P[i][j] -= K[i][0] * h0[j] + K[i][1] * h1[j]
        for i in range(5):
            for j in range(i + 1, 5):
                P[i][j] = P[j][i] = 0.5 * (P[i][j] + P[j][i])
        P[2][2] = max(P[2][2], 1e-9)


def _likelihood(yn: float, ye: float, s00: float, s01: float, s11: float) -> float:
    det = s00 * s11 - s01 * s01
    if det <= 0:
        return 0.0
    m = (s11 * yn * yn - 2 * s01 * yn * ye + s00 * ye * ye) / det
    return math.exp(-0.5 * min(m, 700.0)) / (math.tau * math.sqrt(det))


class YawBank:
    """The Gaussian-sum yaw estimator: GSF_MODELS filters, weighted by their likelihoods."""

    def __init__(self, vn: float, ve: float) -> None:
        self.models = [_Ekf(vn, ve, math.radians(-144.0 + 72.0 * i)) for i in range(GSF_MODELS)]
        self.weights = [1.0 / GSF_MODELS] * GSF_MODELS

    def predict(self, dx: float, dy: float, dyaw: float, q_vel: float, q_yaw: float) -> None:
        for m in self.models:
            m.predict(dx, dy, dyaw, q_vel, q_yaw)

    def update(self, vn: float, ve: float, r: float) -> None:
        likes = []
        for m in self.models:
            inn = m.innovation(vn, ve, r)
            likes.append(_likelihood(*inn))
            m.update(*inn)
        total = sum(w * lk for w, lk in zip(self.weights, likes, strict=True))
        if total > 1e-300:
            weights = [max(w * lk / total, 1e-6) for w, lk in zip(self.weights, likes, strict=True)]
            norm = sum(weights)
            self.weights = [w / norm for w in weights]

    def estimate(self) -> tuple[float, float]:
        """(weighted circular mean yaw, its spread in radians)."""
        pairs = list(zip(self.weights, self.models, strict=True))
        mean = math.atan2(sum(w * math.sin(m.yaw) for w, m in pairs), sum(w * math.cos(m.yaw) for w, m in pairs))
        var = sum(w * (_wrap(m.yaw - mean) ** 2 + m.p22) for w, m in pairs)
        return mean, math.sqrt(var)

    def seed(self) -> _TiltAwareEkf:
        mean, spread = self.estimate()
        best = self.models[max(range(GSF_MODELS), key=lambda i: self.weights[i])]
        return _TiltAwareEkf(best.vn, best.ve, mean, max(best.p00, best.p11), max(best.p22, spread**2), TILT_BIAS_VAR)


class YawEstimator:
    """The main filter and its bank; ``yaw`` is None until the bank has converged."""

    def __init__(self) -> None:
        self.bank: YawBank | None = None
        self.ekf: _TiltAwareEkf | None = None
        self.rejects = 0
        self.resets = 0
        self.fused = 0
        self.accel_ne = (0.0, 0.0)

    @property
    def yaw(self) -> float | None:
        return self.ekf.yaw if self.ekf is not None else None

    def predict(
        self, f_level: tuple[float, float], yaw_rate: float, dt: float, acc_nse: float, rate_nse: float
    ) -> None:
        """One IMU sample: ``f_level`` the horizontal specific force in the heading-aligned
        level frame (forward, right), m/s^2; ``yaw_rate`` the Euler yaw rate, rad/s."""
        if self.bank is None:
            return
        dx, dy = f_level[0] * dt, f_level[1] * dt
        q_vel, q_yaw = (acc_nse * dt) ** 2, (rate_nse * dt) ** 2
        self.bank.predict(dx, dy, yaw_rate * dt, q_vel, q_yaw)
        if self.ekf is not None:
            self.ekf.predict(dx, dy, yaw_rate * dt, dt, q_vel, q_yaw, TILT_BIAS_NSE**2 * dt)
            c, s = math.cos(self.ekf.yaw), math.sin(self.ekf.yaw)
            self.accel_ne = (c * f_level[0] - s * f_level[1], s * f_level[0] + c * f_level[1])

    def fuse(self, vn: float, ve: float, lag_s: float, vel_nse: float, reset_after: int, reset_max: int) -> None:
        """One GPS velocity, ``lag_s`` old (brought forward with the current acceleration)."""
        if self.bank is None:
            if math.hypot(vn, ve) >= MIN_GPS_SPEED_MPS:
                self.bank = YawBank(vn, ve)
            return
        an, ae = self.accel_ne
        vn, ve = vn + an * lag_s, ve + ae * lag_s
        r = vel_nse**2
        self.bank.update(vn, ve, r)
        mean, spread = self.bank.estimate()
        valid = spread < math.radians(GSF_VALID_DEG)
        if self.ekf is None:
            if valid:
                self.ekf = self.bank.seed()
            return
        inn = self.ekf.innovation(vn, ve, r)
        yn, ye, s00, _, s11 = inn
        rejected = yn * yn / s00 + ye * ye / s11 > GATE_SIGMA**2
        if not rejected:
            self.ekf.update(*inn)
            self.fused += 1
        # the bank is the independent check: fixes the main filter cannot fuse, or a heading
        # far from the bank's, count toward a reset from the bank
        disagrees = valid and abs(_wrap(self.ekf.yaw - mean)) > math.radians(DISAGREE_DEG)
        self.rejects = self.rejects + 1 if rejected or disagrees else 0
        if self.rejects >= reset_after and valid and self.resets < reset_max:
            self.ekf = self.bank.seed()
            self.rejects = 0
            self.resets += 1
