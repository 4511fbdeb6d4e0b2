"""The vehicle: estimation -> navigation -> control -> servos, modes, arming and failsafes.

Theory of operation
-------------------
The scheduler calls three tasks. ``estimate`` drains the board's sensors into the
estimator (or, with the SITL truth switch, takes the simulator's truth). ``navigate``
(50 Hz) runs the mode logic: failsafes first, then the mode's guidance. AUTO flies the
mission (runs of NAV_WAYPOINT items as one waypoint path of tangent arcs, loiters as
circles) or, without a mission, the configured path; LOITER circles where the mode was
entered; RTL circles home; GUIDED circles the DO_REPOSITION target; FBWA and MANUAL take
the sticks. Its outputs are a bank, airspeed and altitude demand. ``control`` (100 Hz)
closes the roll loop, TECS and pitch loops and rudder, mixes to pulse widths with each
channel's trim, reverse and limits, and writes the servos.

Mode numbers are ArduPlane's custom_mode values, so every ground station names them.
Failsafes follow ArduPlane's shape: RC loss (short: CIRCLE outside AUTO; long: RTL),
GCS heartbeat loss (RTL), GPS loss (dead reckoning, then LOITER after FS_GPS_DR_S),
pitot failure (synthetic airspeed), stale sensors (announced, flagged unhealthy).
Each is announced once by STATUSTEXT on entry and on recovery.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

from autopilot import guidance
from autopilot.control import loops
from autopilot.estimation.estimator import PARAMS as EST_PARAMS
from autopilot.estimation.estimator import Estimator, NavState
from autopilot.guidance.common import GuidanceOutput, GuidanceState
from autopilot.guidance.paths import Circle, Path, Waypoints, path_from_spec
from autopilot.mission import Cmd, Mission
from autopilot.params import ParamRegistry, ParamSpec
from hal.contracts import Board

__all__ = ["Mode", "Vehicle", "VEHICLE_PARAMS", "all_params", "Severity"]


class Mode(IntEnum):
    MANUAL = 0
    CIRCLE = 1
    STABILIZE = 2
    FBWA = 5
    AUTO = 10
    RTL = 11
    LOITER = 12
    GUIDED = 15
    INITIALISING = 16


class Severity(IntEnum):
    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


LAW_CODES = {0: "lyapunov", 1: "l1", 2: "npfg", 3: "vf"}

VEHICLE_PARAMS = (
    ParamSpec("NAV_LAW", 0, 0, 3, "", "path law: 0 lyapunov, 1 L1, 2 NPFG, 3 vector field", integer=True),
    ParamSpec("LOITER_RAD", 120.0, 50.0, 2000.0, "m", "loiter and RTL radius"),
    ParamSpec("WP_RADIUS", 120.0, 50.0, 1000.0, "m", "turn radius joining waypoint legs"),
    ParamSpec("ALT_HOLD_RTL", 100.0, -1.0, 1000.0, "m", "RTL altitude above home (-1: hold current)"),
    ParamSpec("FS_SHORT_TMO", 1.5, 0.5, 10.0, "s", "RC loss before the short failsafe"),
    ParamSpec("FS_LONG_TMO", 5.0, 1.0, 300.0, "s", "RC or GCS loss before the long failsafe"),
    ParamSpec("FS_GCS_ENABL", 1, 0, 1, "", "RTL on GCS heartbeat loss (after one was seen)", integer=True),
    ParamSpec("FS_GPS_DR_S", 20.0, 1.0, 600.0, "s", "dead reckoning before loitering on GPS loss"),
    ParamSpec("FS_STALE_S", 0.5, 0.05, 5.0, "s", "sensor silence or freeze counted as stale"),
    ParamSpec("RC_MODE_CH", 5, 1, 8, "", "RC channel that selects manual or autopilot", integer=True),
    ParamSpec("FBWA_PITCH_MAX", 20.0, 5.0, 45.0, "deg", "FBWA pitch at full stick"),
    ParamSpec("ARMING_CHECK", 1, 0, 1, "", "run pre-arm checks", integer=True),
    *(ParamSpec(f"SERVO{i}_{kind}", default, lo, hi, "us", f"output {i} {kind.lower()} pulse")
      for i in range(1, 5)
      for kind, default, lo, hi in (("MIN", 1000.0, 800.0, 2200.0), ("MAX", 2000.0, 800.0, 2200.0),
                                    ("TRIM", 1500.0, 800.0, 2200.0))),
    *(ParamSpec(f"SERVO{i}_REVERSED", 0, 0, 1, "", f"output {i} reversed", integer=True) for i in range(1, 5)),
)


def all_params() -> ParamRegistry:
    """Every parameter of the daemon, declared by the modules that own them."""
    return ParamRegistry(guidance.PARAMS + loops.PARAMS + EST_PARAMS + VEHICLE_PARAMS)


@dataclass
class Demands:
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    airspeed_mps: float = 17.0
    alt_rel_m: float = 100.0
    throttle: float | None = None   # None: TECS decides


@dataclass
class Failsafes:
    rc_short: bool = False
    rc_long: bool = False
    gcs: bool = False
    gps: bool = False
    gps_glitch: bool = False
    airspeed: bool = False
    stale: frozenset[str] = frozenset()


@dataclass
class Telemetry:
    """What the link layer reports; filled by the vehicle each cycle."""

    guidance: GuidanceOutput | None = None
    surfaces: loops.Surfaces = field(default_factory=lambda: loops.Surfaces(0.0, 0.0, 0.0, 0.0))
    pulses_us: tuple[float, ...] = (1500.0, 1500.0, 1000.0, 1500.0)
    wp_dist_m: float = 0.0
    target_bearing_rad: float = 0.0
    mission_current: int = 0
    reached: deque[int] = field(default_factory=lambda: deque(maxlen=32))


class Vehicle:
    def __init__(self, board: Board, params: ParamRegistry, path_spec: dict | None = None,
                 path_origin: tuple[float, float] | None = None, use_truth: bool = False,
                 auto_arm: bool = False, initial_mode: Mode = Mode.AUTO) -> None:
        self.board = board
        self.params = params
        self.estimator = Estimator(params)
        self.estimator.use_truth = use_truth
        self.use_truth = use_truth
        self.gains = loops.ControlGains.from_params(params)
        self.memory = loops.ControlMemory()
        params.subscribe(self._on_param)
        self.path_spec = path_spec
        self.path_origin = path_origin
        self.mode = Mode.INITIALISING
        self.requested_mode = initial_mode
        self.armed = False
        self.auto_arm = auto_arm
        self.demands = Demands(airspeed_mps=params["TRIM_ARSPD"])
        self.failsafe = Failsafes()
        self.telemetry = Telemetry()
        self.messages: deque[tuple[int, str]] = deque(maxlen=64)
        self.event_log: deque[tuple[int, int, str]] = deque(maxlen=10_000)
        self.on_event: Callable[[int, Severity, str], None] | None = None   # e.g. the daemon's console
        self.mission = Mission()
        self.mission_index = 0
        self.jump_counts: dict[int, int] = {}
        self.follower: guidance.PathFollower | None = None
        self.path_kind = ""
        self.path_offset_ne = (0.0, 0.0)
        self.loiter_started_us: int | None = None
        self.loiter_turn_start: float | None = None
        self.guided_target: tuple[float, float] | None = None
        self.airspeed_target = params["TRIM_ARSPD"]
        self.rc_override: tuple[tuple[int, ...], int] | None = None   # (channels, t_us)
        self.last_rc: tuple[tuple[int, ...], int, bool] | None = None
        self.last_gcs_heartbeat_us: int | None = None
        self.nav: NavState = self.estimator.state
        self.last_imu: tuple | None = None
        self.imu_same_since_us: int | None = None
        self.nav_t_us = 0
        self.control_t_us: int | None = None
        self.wp_points_seq: list[int] = []
        self.wp_marks: list[float] = []
        self.path_done = False
        self.rtl_ne = (0.0, 0.0)
        self._lost_since: dict[str, int] = {}
        self.rc_seen = False  # RC failsafe only once a receiver or a GCS joystick was seen
        self.servo_table = self._servo_table()

    # --- parameters --------------------------------------------------------------------
    def _servo_table(self) -> tuple[tuple[float, float, float, bool], ...]:
        p = self.params
        return tuple((p[f"SERVO{i}_MIN"], p[f"SERVO{i}_MAX"], p[f"SERVO{i}_TRIM"], bool(p[f"SERVO{i}_REVERSED"]))
                     for i in range(1, 5))

    def _on_param(self, name: str, value: float) -> None:
        self.servo_table = self._servo_table()
        self.gains = loops.ControlGains.from_params(self.params)
        if self.follower is not None:
            self.follower.set_gains_from(self.params)
        if name == "NAV_LAW":
            self._reset_follower()

    @property
    def law(self) -> str:
        return LAW_CODES[int(self.params["NAV_LAW"])]

    def say(self, severity: Severity, text: str) -> None:
        text = text[:50]            # STATUSTEXT's field
        self.messages.append((int(severity), text))
        self.event_log.append((self.nav_t_us, int(severity), text))
        if self.on_event is not None:
            self.on_event(self.nav_t_us, severity, text)

    # --- tasks ---------------------------------------------------------------------------
    def estimate(self, now_us: int) -> None:
        b, est = self.board, self.estimator
        imu = b.imu.read()
        gnss = b.gnss.read()
        baro = b.baro.read()
        air = b.airspeed.read()
        if gnss is not None:
            est.on_gnss(gnss)
        if imu is not None:
            key = (imu.accel_mps2, imu.gyro_rads)
            if key != self.last_imu:
                self.imu_same_since_us = imu.t_us
            self.last_imu = key
            est.on_imu(imu)
        if baro is not None:
            est.on_baro(baro)
        if air is not None:
            est.on_airspeed(air)
        if self.use_truth and b.truth is not None:
            truth = b.truth.read()
            if truth is not None:
                est.on_truth(truth)
        rc = b.rc.read()
        if rc is not None:
            self.last_rc = (rc.channels_us, rc.t_us, rc.signal)
        self.nav = est.finish(now_us)

    def navigate(self, now_us: int) -> None:
        dt = (now_us - self.nav_t_us) * 1e-6 if self.nav_t_us else 0.02
        self.nav_t_us = now_us
        nav = self.nav
        if self.mode == Mode.INITIALISING:
            if nav.home is None or not nav.attitude_ok:
                return
            self._on_home_set()
            self._enter(self.requested_mode, "start")
            if self.auto_arm:
                self.arm(force=True)
        self._check_failsafes(now_us)
        self._rc_mode_switch()
        if self.mode in (Mode.MANUAL, Mode.FBWA, Mode.STABILIZE):
            self._stick_demands()
            return
        if self.follower is None:
            self._reset_follower()
        if self.follower is None:
            return
        state = self._guidance_state()
        out = self.follower.step(state, max(dt, 1e-3))
        self.telemetry.guidance = out
        self.demands.roll_rad = out.bank_rad
        self.demands.throttle = None
        self.demands.airspeed_mps = (out.airspeed_ref_mps if not math.isnan(out.airspeed_ref_mps)
                                     else self.airspeed_target)
        self._progress(out, now_us)

    def control(self, now_us: int) -> None:
        dt = (now_us - self.control_t_us) * 1e-6 if self.control_t_us is not None else 0.01
        self.control_t_us = now_us
        dt = min(max(dt, 1e-3), 0.1)
        g, m, nav, d = self.gains, self.memory, self.nav, self.demands
        p, q, r = nav.rates_rads
        if self.mode == Mode.MANUAL:
            surfaces = self._manual_surfaces()
        else:
            aileron = loops.roll_to_aileron(g, m, d.roll_rad, nav.roll_rad, p, dt)
            if self.mode in (Mode.FBWA, Mode.STABILIZE):
                throttle, pitch_dem = (d.throttle or 0.0), d.pitch_rad
                m.h_dem = None
            else:
                throttle, pitch_dem = loops.tecs(g, m, d.alt_rel_m, d.airspeed_mps, nav.alt_rel_m,
                                                 -nav.vel_ned_mps[2], nav.airspeed_mps,
                                                 nav.accel_mps2[0], nav.pitch_rad, dt)
            d.pitch_rad = pitch_dem
            elevator = loops.pitch_to_elevator(g, m, pitch_dem, nav.pitch_rad, nav.roll_rad, q,
                                               nav.airspeed_mps, dt)
            rudder = loops.coordinate_rudder(g, nav.roll_rad, r, nav.airspeed_mps)
            surfaces = loops.Surfaces(aileron, elevator, throttle, rudder)
        if not self.armed:
            surfaces = loops.Surfaces(surfaces.aileron, surfaces.elevator, 0.0, surfaces.rudder)
        self.telemetry.surfaces = surfaces
        pulses = self._mix(surfaces)
        self.telemetry.pulses_us = pulses
        self.board.servos.write(pulses)

    # --- mixing --------------------------------------------------------------------------
    def _mix(self, s: loops.Surfaces) -> tuple[float, ...]:
        out = []
        for i, (value, (lo, hi, trim, reversed_)) in enumerate(
                zip((s.aileron, s.elevator, s.throttle, s.rudder), self.servo_table, strict=True)):
            throttle = i == 2
            if reversed_:
                value = 1.0 - value if throttle else -value
            pulse = lo + value * (hi - lo) if throttle else trim + value * (hi - lo) / 2.0
            out.append(min(max(pulse, lo), hi))
        return tuple(out)

    # --- modes ---------------------------------------------------------------------------
    def set_mode(self, mode: int, reason: str = "GCS") -> tuple[bool, str]:
        try:
            target = Mode(mode)
        except ValueError:
            return False, f"mode {mode} not supported"
        if target == Mode.INITIALISING:
            return False, "cannot select INITIALISING"
        if self.mode == Mode.INITIALISING:
            self.requested_mode = target
            return True, "mode queued until initialised"
        if target in (Mode.AUTO, Mode.RTL, Mode.LOITER, Mode.GUIDED, Mode.CIRCLE) and self.nav.home is None:
            return False, "no position estimate"
        self._enter(target, reason)
        return True, f"mode {target.name}"

    def _enter(self, mode: Mode, reason: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.say(Severity.INFO, f"Mode {mode.name} ({reason})")
        self.loiter_started_us = None
        self._reset_follower()

    def _reset_follower(self) -> None:
        path = self._path_for_mode()
        if path is None:
            self.follower = None
            return
        self.follower = guidance.PathFollower(self.law, path)
        self.follower.set_gains_from(self.params)
        self.path_done = False

    def _here_ne(self) -> tuple[float, float]:
        return self.nav.north_m, self.nav.east_m

    def _path_for_mode(self) -> Path | None:
        nav = self.nav
        if nav.home is None:
            return None
        radius = self.params["LOITER_RAD"]
        self.path_offset_ne = (0.0, 0.0)
        self.path_kind = self.mode.name
        if self.mode in (Mode.LOITER, Mode.CIRCLE):
            n, e = self._here_ne()
            course = nav.course_rad  # clockwise orbit: centre one radius to the right
            return Circle(n - radius * math.sin(course), e + radius * math.cos(course), radius, True)
        if self.mode == Mode.RTL:
            if self.params["ALT_HOLD_RTL"] >= 0:
                self.demands.alt_rel_m = self.params["ALT_HOLD_RTL"]
            return Circle(*self.rtl_ne, radius, True)
        if self.mode == Mode.GUIDED:
            target = self.guided_target or self._here_ne()
            return Circle(target[0], target[1], radius, True)
        if self.mode == Mode.AUTO:
            if len(self.mission) > 1:
                return self._mission_path()
            if self.path_spec is not None:
                origin = self.path_origin or (nav.home.lat0_deg, nav.home.lon0_deg)
                self.path_offset_ne = nav.home.to_ned(origin[0], origin[1], nav.home.alt0_m)[:2]
                self.path_kind = "scenario"
                return path_from_spec(self.path_spec)
            return Circle(0.0, 0.0, radius, True)
        return None

    def _guidance_state(self) -> GuidanceState:
        nav = self.nav
        vn, ve, _ = nav.vel_ned_mps
        on, oe = self.path_offset_ne
        return GuidanceState(nav.north_m - on, nav.east_m - oe, math.atan2(ve, vn), math.hypot(vn, ve),
                             nav.yaw_rad, max(nav.airspeed_mps, 1.0), *nav.wind_ne_mps)

    # --- missions ------------------------------------------------------------------------
    def load_mission(self, mission: Mission) -> None:
        home = self.nav.home
        self.mission = mission
        self.mission_index = 1 if len(mission) > 1 else 0
        self.jump_counts.clear()
        if home is not None and len(mission):
            self.mission = mission.with_home(home.lat0_deg, home.lon0_deg, home.alt0_m)
        self.telemetry.mission_current = self.mission_index
        if self.mode == Mode.AUTO:
            self._reset_follower()

    def set_mission_current(self, seq: int) -> bool:
        if not 0 <= seq < max(len(self.mission), 1):
            return False
        self.mission_index = max(seq, 1) if len(self.mission) > 1 else 0
        self.telemetry.mission_current = self.mission_index
        if self.mode == Mode.AUTO:
            self._reset_follower()
        return True

    def _item_ne(self, item) -> tuple[float, float]:
        n, e, _ = self.nav.home.to_ned(item.lat_deg, item.lon_deg, self.nav.home.alt0_m)
        return n, e

    def _mission_path(self) -> Path | None:
        """The path for the current nav item; DO items in front of it are executed."""
        items = self.mission.items
        while self.mission_index < len(items):
            item = items[self.mission_index]
            if item.command == Cmd.DO_CHANGE_SPEED:
                if item.param2 > 0:
                    self.airspeed_target = min(max(item.param2, self.params["ARSPD_MIN"]),
                                               self.params["ARSPD_MAX"])
                self._reached(self.mission_index)
                self.mission_index += 1
                continue
            if item.command == Cmd.DO_JUMP:
                done = self.jump_counts.get(item.seq, 0)
                if item.param2 < 0 or done < item.param2:
                    self.jump_counts[item.seq] = done + 1
                    self.mission_index = int(item.param1)
                else:
                    self.mission_index += 1
                continue
            break
        self.telemetry.mission_current = self.mission_index
        if self.mission_index >= len(items):
            self.say(Severity.INFO, "Mission complete, RTL")
            self.mode = Mode.RTL
            return Circle(*self.rtl_ne, self.params["LOITER_RAD"], True)
        item = items[self.mission_index]
        if item.command == Cmd.NAV_RETURN_TO_LAUNCH:
            self.mode = Mode.RTL
            self.say(Severity.INFO, "Mission RTL")
            return Circle(*self.rtl_ne, self.params["LOITER_RAD"], True)
        self.demands.alt_rel_m = item.alt_m
        if item.command == Cmd.NAV_WAYPOINT:
            run = []
            j = self.mission_index
            while j < len(items) and items[j].command == Cmd.NAV_WAYPOINT:
                run.append(j)
                j += 1
            prev = self._previous_point()
            points = [prev] + [self._item_ne(items[k]) for k in run]
            points = [p for i, p in enumerate(points) if i == 0 or math.dist(p, points[i - 1]) > 1.0]
            if len(points) < 2:
                points = [self._here_ne(), self._item_ne(items[run[0]])]
            try:
                path = Waypoints(points, self.params["WP_RADIUS"])
            except ValueError:
                path = Waypoints([points[0], points[-1]], self.params["WP_RADIUS"])
                run = run[-1:]
            self.wp_points_seq = run
            self.wp_marks = [path.nearest(*p) for p in points[-len(run):]]
            return path
        n, e = self._item_ne(item)
        radius = abs(item.param3) or self.params["LOITER_RAD"]
        self.wp_points_seq = [self.mission_index]
        self.wp_marks = []
        self.loiter_started_us = None
        self.loiter_turn_start = None
        return Circle(n, e, max(radius, 50.0), item.param3 >= 0)

    def _previous_point(self) -> tuple[float, float]:
        for k in range(self.mission_index - 1, 0, -1):
            it = self.mission.items[k]
            if it.command in (Cmd.NAV_WAYPOINT, Cmd.NAV_LOITER_UNLIM, Cmd.NAV_LOITER_TIME, Cmd.NAV_LOITER_TURNS):
                return self._item_ne(it)
        return self._here_ne()

    def _reached(self, seq: int) -> None:
        self.telemetry.reached.append(seq)

    def _progress(self, out: GuidanceOutput, now_us: int) -> None:
        follower = self.follower
        path = follower.path
        p = path.at(out.reference_t)
        on, oe = self.path_offset_ne
        if self.mode == Mode.AUTO and len(self.mission) > 1:
            self._mission_progress(out, now_us, path)
        elif self.mode == Mode.AUTO and not self.path_done and path.at_end(out.reference_t) \
                and math.dist((self.nav.north_m - on, self.nav.east_m - oe), (p.north_m, p.east_m)) < 50:
            self.path_done = True
            self.say(Severity.INFO, "Path complete, LOITER")
            self._enter(Mode.LOITER, "path end")
            return
        dn, de = p.north_m + on - self.nav.north_m, p.east_m + oe - self.nav.east_m
        self.telemetry.wp_dist_m = math.hypot(dn, de)
        self.telemetry.target_bearing_rad = math.atan2(de, dn)

    def _mission_progress(self, out: GuidanceOutput, now_us: int, path: Path) -> None:
        items = self.mission.items
        item = items[self.mission_index]
        if item.command == Cmd.NAV_WAYPOINT:
            t = out.reference_t
            while self.wp_points_seq and self.wp_marks and t >= self.wp_marks[0] - 1.0:
                seq = self.wp_points_seq.pop(0)
                self.wp_marks.pop(0)
                self._reached(seq)
                self.mission_index = seq + 1
                self.telemetry.mission_current = self.mission_index
            if not self.wp_points_seq:
                self._reset_follower()
            return
        if abs(out.track_error_m) > 30.0:
            return
        if self.loiter_started_us is None:
            self.loiter_started_us = now_us
            self.loiter_turn_start = out.reference_t
        elapsed = (now_us - self.loiter_started_us) * 1e-6
        done = False
        if item.command == Cmd.NAV_LOITER_TIME:
            done = elapsed >= item.param1
        elif item.command == Cmd.NAV_LOITER_TURNS:
            radius = max(abs(item.param3) or self.params["LOITER_RAD"], 50.0)
            done = elapsed * max(self.nav.ground_speed_mps, 1.0) >= item.param1 * math.tau * radius
        if done:
            self._reached(self.mission_index)
            self.mission_index += 1
            self._reset_follower()

    # --- sticks --------------------------------------------------------------------------
    def _sticks(self) -> tuple[int, ...] | None:
        now = self.board.clock.now_us()
        if self.rc_override is not None and (now - self.rc_override[1]) < 1_000_000:
            return self.rc_override[0]
        if self.last_rc is not None and self.last_rc[2]:
            return self.last_rc[0]
        return None

    def _stick_demands(self) -> None:
        ch = self._sticks()
        d = self.demands
        if ch is None:
            d.roll_rad, d.pitch_rad, d.throttle = 0.0, 0.0, self.params["TRIM_THR"]
            return
        roll = (ch[0] - 1500) / 500.0
        pitch = -(ch[1] - 1500) / 500.0
        d.roll_rad = roll * math.radians(self.params["NAV_BANK_MAX"])
        d.pitch_rad = pitch * math.radians(self.params["FBWA_PITCH_MAX"])
        d.throttle = min(max((ch[2] - 1000) / 1000.0, 0.0), 1.0)

    def _manual_surfaces(self) -> loops.Surfaces:
        ch = self._sticks()
        if ch is None:
            return loops.Surfaces(self.gains.trim_ail, self.gains.trim_elev, 0.0, self.gains.trim_rud)

        def norm(v: int) -> float:
            return min(max((v - 1500) / 500.0, -1.0), 1.0)

        return loops.Surfaces(norm(ch[0]), norm(ch[1]), min(max((ch[2] - 1000) / 1000.0, 0.0), 1.0),
                              norm(ch[3]))

    def _rc_mode_switch(self) -> None:
        """The paper's manual <-> controlled switch: ugear's CH5 convention on the receiver."""
        if self.last_rc is None or not self.last_rc[2] or self.failsafe.rc_short:
            return
        idx = int(self.params["RC_MODE_CH"]) - 1
        channels = self.last_rc[0]
        if idx >= len(channels):
            return
        manual = 1500 < channels[idx] < 2400
        if manual and self.mode != Mode.MANUAL:
            self._enter(Mode.MANUAL, "RC switch")
        elif not manual and self.mode == Mode.MANUAL and self.requested_mode != Mode.MANUAL:
            self._enter(self.requested_mode, "RC switch")

    # --- arming --------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        nav = self.nav
        problems = []
        if nav.home is None:
            problems.append("no GPS home")
        if not nav.attitude_ok:
            problems.append("attitude not initialised")
        if not nav.gps_ok:
            problems.append("GPS not healthy")
        if self.failsafe.stale:
            problems.append("stale " + ",".join(sorted(self.failsafe.stale)))
        return problems

    def arm(self, force: bool = False) -> tuple[bool, str]:
        if self.armed:
            return True, "already armed"
        problems = [] if force or not self.params["ARMING_CHECK"] else self.prearm_failures()
        if problems:
            text = "PreArm: " + "; ".join(problems)
            self.say(Severity.CRITICAL, text)
            return False, text
        self.armed = True
        self.say(Severity.INFO, "Throttle armed")
        return True, "armed"

    def disarm(self, force: bool = False) -> tuple[bool, str]:
        if not self.armed:
            return True, "already disarmed"
        if not force and self.nav.airspeed_mps > 8.0 and self.nav.alt_rel_m > 5.0:
            return False, "refusing to disarm in flight (use force)"
        self.armed = False
        self.say(Severity.INFO, "Throttle disarmed")
        return True, "disarmed"

    def set_home(self, lat: float, lon: float, alt: float) -> None:
        """DO_SET_HOME: RTL and mission item 0 use the new home; the estimator frame stays."""
        home = self.nav.home
        if home is None:
            return
        n, e, _ = home.to_ned(lat, lon, alt)
        self.rtl_ne = (n, e)
        self.mission = self.mission.with_home(lat, lon, alt)
        self.say(Severity.INFO, f"Home set {lat:.6f} {lon:.6f}")

    def _on_home_set(self) -> None:
        home = self.nav.home
        self.say(Severity.INFO, f"Home {home.lat0_deg:.6f} {home.lon0_deg:.6f}")
        if len(self.mission):
            self.mission = self.mission.with_home(home.lat0_deg, home.lon0_deg, home.alt0_m)
        self.demands.alt_rel_m = self.nav.alt_rel_m  # altitude hold where the autopilot took over

    def gcs_heartbeat(self, now_us: int) -> None:
        self.last_gcs_heartbeat_us = now_us

    # --- failsafes -----------------------------------------------------------------------
    def _check_failsafes(self, now_us: int) -> None:
        fs, p, nav = self.failsafe, self.params, self.nav
        # RC: the receiver reports no signal, or nothing arrives, and no GCS override
        rc_ok = self.last_rc is not None and self.last_rc[2]
        override_ok = self.rc_override is not None and now_us - self.rc_override[1] < 1_000_000
        self.rc_seen = self.rc_seen or rc_ok or override_ok
        if rc_ok or override_ok or not self.rc_seen:
            self._lost_since.pop("rc", None)
            lost_for = 0.0
        else:
            lost_for = self._lost_for("rc", now_us)
        self._transition("rc_short", lost_for > p["FS_SHORT_TMO"], "RC short failsafe", "RC short failsafe cleared",
                         lambda: self._enter(Mode.CIRCLE, "RC short FS") if self.mode in
                         (Mode.MANUAL, Mode.FBWA, Mode.STABILIZE) else None)
        self._transition("rc_long", lost_for > p["FS_LONG_TMO"], "RC long failsafe", "RC long failsafe cleared",
                         lambda: self._enter(Mode.RTL, "RC long FS") if self.mode not in (Mode.AUTO, Mode.RTL)
                         else None)
        gcs_lost = (p["FS_GCS_ENABL"] and self.last_gcs_heartbeat_us is not None
                    and (now_us - self.last_gcs_heartbeat_us) * 1e-6 > p["FS_LONG_TMO"])
        self._transition("gcs", gcs_lost, "GCS failsafe: RTL", "GCS link regained",
                         lambda: self._enter(Mode.RTL, "GCS FS") if self.mode not in (Mode.RTL, Mode.MANUAL)
                         else None)
        gps_lost_s = (now_us - nav.last_gps_us) * 1e-6 if nav.home is not None else 0.0
        self._transition("gps", not nav.gps_ok, "GPS lost: dead reckoning", "GPS regained", None)
        if fs.gps and gps_lost_s > p["FS_GPS_DR_S"] + p["EKF_GPS_TMO_S"] and self.mode == Mode.AUTO:
            self.say(Severity.CRITICAL, "GPS failsafe: LOITER")
            self._enter(Mode.LOITER, "GPS FS")
        self._transition("gps_glitch", nav.gps_glitch, "GPS glitch: fix rejected", "GPS glitch cleared", None)
        self._transition("airspeed", not nav.airspeed_ok, "Airspeed failed: synthetic", "Airspeed recovered", None)
        stale = set()
        tmo_us = p["FS_STALE_S"] * 1e6
        for name, last in (("imu", nav.last_imu_us), ("baro", nav.last_baro_us),
                           ("airspeed", nav.last_airspeed_us)):
            if now_us - last > tmo_us:
                stale.add(name)
        if self.imu_same_since_us is not None and now_us - self.imu_same_since_us > tmo_us:
            stale.add("imu")
        stale = frozenset(stale)
        if stale != fs.stale:
            if stale - fs.stale:
                self.say(Severity.CRITICAL, "Stale sensor: " + ",".join(sorted(stale - fs.stale)))
            if fs.stale - stale:
                self.say(Severity.INFO, "Sensor fresh: " + ",".join(sorted(fs.stale - stale)))
            fs.stale = stale

    def _lost_for(self, key: str, now_us: int) -> float:
        start = self._lost_since.setdefault(key, now_us)
        return (now_us - start) * 1e-6

    def _transition(self, name: str, active: bool, on_text: str, off_text: str, action) -> None:
        fs = self.failsafe
        if active and not getattr(fs, name):
            setattr(fs, name, True)
            self.say(Severity.CRITICAL, on_text)
            if action is not None:
                action()
        elif not active and getattr(fs, name):
            setattr(fs, name, False)
            self.say(Severity.INFO, off_text)

    @property
    def in_failsafe(self) -> bool:
        fs = self.failsafe
        return fs.rc_short or fs.rc_long or fs.gcs or fs.gps

