"""Navigation: position and velocity about home, from the accelerometer and GPS.

Theory of operation
-------------------
Position and velocity are propagated in the local NED frame about home (the first 3-D fix)
with the accelerometer rotated to NED, and pulled toward each GPS fix by a second-order
complementary correction; the fix is compared with the state of GPS_LAG_S ago, so the
receiver's latency does not bias the estimate. Without a fix for EKF_GPS_TMO_S the filter
dead-reckons: ground velocity = TAS along the heading plus the last wind estimate. A fix
further than EKF_GLITCH_M from the prediction is rejected as a glitch (for at most
EKF_GLITCH_S, after which the GPS is believed and the estimate reset). What the autopilot
sees is the filter's state less the part of each GPS correction not yet released: a
correction reaches the output over EKF_TAU_OUT_S (ArduPilot's EKF output observer,
EK3_TAU_OUTPUT, does the same), so a 4 Hz fix does not step the position and velocity that
guidance differentiates into a bank command. Resets pass through at once. Without IMU samples
(lost or frozen) the position coasts on the velocity, so GPS fixes are still compared with a
moving prediction. The vertical velocity is the air-data filter's climb rate.

The filter's first fix resets it (position and velocity taken from the fix, as ArduPilot's
EKF resets to the GPS when it starts using it). At a cold start that is home itself; after an
in-flight restart home is restored from the state file, possibly kilometres away, and until
that first fix the filter has no position: the GPS counts as timed out, so nothing reads the
placeholder north = east = 0 as a fix-backed estimate.
"""

from __future__ import annotations

import math
from collections import deque

from autopilot.estimation.attitude import Quaternion, body_to_ned
from autopilot.estimation.state import NavState
from autopilot.params import ParamRegistry, ParamSpec
from hal.contracts import GnssSample, ImuSample

__all__ = ["NavigationFilter", "PARAMS"]

COAST_AFTER_S = 0.05  # no IMU propagation for this long: coast the position on the velocity
HISTORY_LEN = 64  # filter states kept to compare a lagged GPS fix with
GLITCH_GATE_GROWTH_MPS = 3.0  # the glitch gate widens this fast while dead reckoning...
GLITCH_GATE_GRACE_S = 1.0  # ...after this long without a fix
POSITION_TO_VELOCITY_K = 0.05  # the share of a position innovation fed to the velocity

PARAMS = (
    ParamSpec("EKF_POS_K", 0.25, 0.0, 1.0, "", "position correction per GPS fix"),
    ParamSpec("EKF_VEL_K", 0.35, 0.0, 1.0, "", "velocity correction per GPS fix"),
    ParamSpec("EKF_GPS_TMO_S", 1.0, 0.2, 10.0, "s", "GPS silence before dead reckoning"),
    ParamSpec("GPS_LAG_S", 0.1, 0.0, 0.5, "s", "GPS receiver latency"),
    ParamSpec("EKF_GLITCH_M", 40.0, 5.0, 1000.0, "m", "GPS innovation above which a fix is rejected"),
    ParamSpec("EKF_GLITCH_S", 10.0, 1.0, 120.0, "s", "rejected fixes for this long: accept the GPS"),
    ParamSpec("EKF_TAU_OUT_S", 0.25, 0.0, 2.0, "s", "time constant over which GPS corrections reach the output"),
)


class NavigationFilter:
    """Writes the position, velocity, ``gps_ok``, ``gps_glitch`` and ``dead_reckoning`` of the
    ``NavState``; reads its attitude, airspeed and wind for dead reckoning."""

    def __init__(self, params: ParamRegistry) -> None:
        self.p = params
        # the filter's own horizontal state (NavState shows it less the unreleased correction)
        self.north_m = self.east_m = 0.0
        self.vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.unreleased = (0.0, 0.0, 0.0, 0.0)  # north m, east m, vn, ve m/s
        self.history: deque[tuple[int, float, float, float, float]] = deque(maxlen=HISTORY_LEN)
        self.glitch_since_us: int | None = None
        self._propagated_us: int | None = None
        self.has_fix = False  # the first fix resets the filter (the placeholder 0, 0 is no position)

    def shift(self, north_m: float, east_m: float) -> None:
        """Home moved: the same positions in the re-centred frame (the history with them, so a
        lagged fix is still compared with where the aircraft was)."""
        self.north_m += north_m
        self.east_m += east_m
        self.history = deque(
            ((t, n + north_m, e + east_m, vn, ve) for t, n, e, vn, ve in self.history), maxlen=HISTORY_LEN
        )

    def _gps_timed_out(self, t_us: int, s: NavState) -> bool:
        return not self.has_fix or (t_us - s.last_gps_us) * 1e-6 > self.p["EKF_GPS_TMO_S"]

    @staticmethod
    def _dead_reckoned(s: NavState) -> tuple[float, float]:
        cp = math.cos(s.pitch_rad)
        return (
            s.airspeed_mps * cp * math.cos(s.yaw_rad) + s.wind_ne_mps[0],
            s.airspeed_mps * cp * math.sin(s.yaw_rad) + s.wind_ne_mps[1],
        )

    def propagate(self, m: ImuSample, dt: float, q: Quaternion, s: NavState, down_velocity_mps: float) -> None:
        if s.home is None:
            return
        self._propagated_us = m.t_us
        gps_timeout = self._gps_timed_out(m.t_us, s)
        s.dead_reckoning = gps_timeout
        s.gps_ok = not gps_timeout
        vn, ve, vd = self.vel_ned_mps
        if gps_timeout:
            vn, ve = self._dead_reckoned(s)
        else:
            an, ae, ad = body_to_ned(q, *m.accel_mps2)
            vn += an * dt
            ve += ae * dt
        vd = down_velocity_mps
        self.north_m += vn * dt
        self.east_m += ve * dt
        self.vel_ned_mps = (vn, ve, vd)
        self.history.append((m.t_us, self.north_m, self.east_m, vn, ve))
        tau = self.p["EKF_TAU_OUT_S"]
        keep = max(0.0, 1.0 - dt / tau) if tau > 0 else 0.0
        un, ue, uvn, uve = self.unreleased
        self.unreleased = (un * keep, ue * keep, uvn * keep, uve * keep)

    def coast(self, t_us: int, s: NavState) -> None:
        """No IMU propagation lately: move the position on the velocity (dead-reckoned when the
        GPS is silent too)."""
        if s.home is None or self._propagated_us is None:
            return
        dt = (t_us - self._propagated_us) * 1e-6
        if dt < COAST_AFTER_S:
            return
        vn, ve, vd = self.vel_ned_mps
        if self._gps_timed_out(t_us, s):
            s.dead_reckoning, s.gps_ok = True, False
            vn, ve = self._dead_reckoned(s)
            self.vel_ned_mps = (vn, ve, vd)
        self.north_m += vn * dt
        self.east_m += ve * dt
        self._propagated_us = t_us

    def fuse(self, g: GnssSample, north_m: float, east_m: float, s: NavState) -> bool:
        """A 3-D fix at (``north_m``, ``east_m``) about home: corrected toward, reset to when it
        is the first or after a long glitch or dead reckoning, or rejected as a glitch (False)."""
        if not self.has_fix:
            self._reset_to(g, north_m, east_m, s)
            return True
        lag_us = self.p["GPS_LAG_S"] * 1e6
        ref = None
        for h in self.history:
            if h[0] <= g.t_us - lag_us:
                ref = h
        if ref is None or s.dead_reckoning:
            ref = (g.t_us, self.north_m, self.east_m, *self.vel_ned_mps[:2])
        kp, kv = self.p["EKF_POS_K"], self.p["EKF_VEL_K"]
        innovation = math.hypot(north_m - ref[1], east_m - ref[2])
        # dead reckoning drifts: the gate widens by 3 m per second without a fix
        gate = self.p["EKF_GLITCH_M"] + GLITCH_GATE_GROWTH_MPS * max(
            0.0, (g.t_us - s.last_gps_us) * 1e-6 - GLITCH_GATE_GRACE_S
        )
        if innovation > gate:
            if self.glitch_since_us is None:
                self.glitch_since_us = g.t_us
            if (g.t_us - self.glitch_since_us) * 1e-6 < self.p["EKF_GLITCH_S"]:
                s.gps_glitch = True  # reject the fix: keep dead-reckoning on the inertial estimate
                return False
        if s.dead_reckoning or innovation > gate:
            self._reset_to(g, north_m, east_m, s)
            return True
        self.glitch_since_us = None
        s.gps_glitch = False
        s.last_gps_us = g.t_us
        s.gps_ok = True
        dn, de = north_m - ref[1], east_m - ref[2]
        dvn, dve = g.vel_ned_mps[0] - ref[3], g.vel_ned_mps[1] - ref[4]
        cvn, cve = kv * dvn + POSITION_TO_VELOCITY_K * dn, kv * dve + POSITION_TO_VELOCITY_K * de
        self.north_m += kp * dn
        self.east_m += kp * de
        vn, ve, vd = self.vel_ned_mps
        self.vel_ned_mps = (vn + cvn, ve + cve, vd)
        un, ue, uvn, uve = self.unreleased
        self.unreleased = (un + kp * dn, ue + kp * de, uvn + cvn, uve + cve)
        self.history = deque(
            ((h[0], h[1] + kp * dn, h[2] + kp * de, h[3], h[4]) for h in self.history), maxlen=HISTORY_LEN
        )
        return True

    def _reset_to(self, g: GnssSample, north_m: float, east_m: float, s: NavState) -> None:
        """Position and velocity taken from the fix, nothing left to release, no history."""
        self.north_m, self.east_m = north_m, east_m
        self.vel_ned_mps = g.vel_ned_mps
        self.unreleased = (0.0, 0.0, 0.0, 0.0)
        self.history.clear()
        self.glitch_since_us = None
        self.has_fix = True
        s.gps_glitch = s.dead_reckoning = False
        s.last_gps_us = g.t_us
        s.gps_ok = True

    def output(self, s: NavState) -> None:
        """The released state: the filter's less the corrections not yet passed on."""
        un, ue, uvn, uve = self.unreleased
        s.north_m, s.east_m = self.north_m - un, self.east_m - ue
        vn, ve, vd = self.vel_ned_mps
        s.vel_ned_mps = (vn - uvn, ve - uve, vd)
