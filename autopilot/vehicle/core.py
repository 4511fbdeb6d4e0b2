"""The vehicle: the wiring of estimation -> navigation -> control -> servos and its rooms.

Theory of operation
-------------------
The scheduler calls three flight tasks. ``estimate`` drains the board's sensors into the
estimator (a frozen IMU is withheld; with the SITL truth switch the simulator's truth is
taken). ``navigate`` (50 Hz) runs the failsafe table (``failsafes``), the geofence
(``fence``, 3 Hz), the battery monitor (``battery``), the RC mode switch (``rc``), and then
the current mode object's ``update`` (``modes``, one file per mode): what it flies, the path
it hands the guidance law through :meth:`Vehicle.fly_path` or the sticks' demands. Its
outputs are bank, airspeed and altitude demands (and a throttle or a pitch floor where the
mode sets them). ``control`` (100 Hz) closes the roll, TECS, pitch and rudder loops as the
mode's ``control`` kind says and mixes (``mixer``) to the servos. Every mode change goes
through the mode machine; the failsafes, the fence, the battery and the mission act through
it and through the mode objects (GUIDED's ``go_to``, RTL's target).

Faults are contained: a flight task that raises, or produces a non-finite demand or surface
command, is caught by the scheduler and handed to :meth:`Vehicle.on_task_fault`: counted per
kind, reported once per kind (STATUSTEXT CRITICAL, SYS_STATUS errors and health), and the
aircraft goes to its safe state — wings level at the cruise airspeed holding the altitude
demand for SAFE_HOLD_S (a control fault writes trim surfaces at once), then RTL through the
``internal_fault`` failsafe row once navigation is healthy. The loop keeps its rate.

Commands that arrive from outside (``set_mode``, ``arm``, ``reposition``, ``set_home``,
``terminate``, ``load_mission``...) validate their input and answer (accepted, reason);
a refusal changes nothing. Home is the estimator's frame origin (``nav.home``, at HOME_NE):
``set_home`` moves the frame, so HOME_POSITION, the fence circle, every altitude above home
and the RTL target move with it at once. ``flight_state`` is what the daemon persists for an in-flight
restart (``persist``); ``resume`` takes it back.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot import guidance, logger
from autopilot.control import loops
from autopilot.estimation.estimator import PARAMS as EST_PARAMS
from autopilot.estimation.estimator import Estimator, TruthEstimator
from autopilot.estimation.geodesy import LocalFrame
from autopilot.estimation.state import NavState
from autopilot.guidance.common import GuidanceOutput, GuidanceState
from autopilot.guidance.paths import Circle
from autopilot.mission import (
    ALT_RANGE_M,
    AMSL_FRAMES,
    Cmd,
    Frame,
    Mission,
    MissionItem,
    frame_problem,
    position_problem,
)
from autopilot.params import ParamError, ParamRegistry, ParamSpec
from autopilot.vehicle import (
    arming,
    battery,
    camera,
    fence,
    landing,
    mixer,
    modes,
    rally,
    rc,
    stats,
    takeoff,
    termination,
)
from autopilot.vehicle.battery import BatteryReading
from autopilot.vehicle.failsafes import FailsafeInputs, FailsafeMonitor
from autopilot.vehicle.flying import FlyingDetector
from autopilot.vehicle.mission_runner import MissionRunner
from autopilot.vehicle.modes import FlightMode, Mode, ModeMachine, ModeReason, Severity
from autopilot.vehicle.modes.auto import AutoMode
from autopilot.vehicle.modes.guided import GuidedMode
from autopilot.vehicle.modes.rtl import RtlMode
from autopilot.vehicle.modes.takeoff import TakeoffMode
from autopilot.vehicle.outputs import AuxOutputs
from autopilot.vehicle.persist import BootTime, FlightState
from hal.atmosphere import eas_to_tas
from hal.contracts import Board

__all__ = ["Vehicle", "VEHICLE_PARAMS", "all_params", "NonFiniteOutput"]

SAFE_HOLD_S = 1.0  # wings level after a contained fault before anything else flies
FAULT_LATCH_S = 5.0  # a fault this recent keeps the internal_fault failsafe entered
RESUME_GPS_WAIT_S = 3.0  # a resumed daemon waits this long for a fix before deciding
HOME_NE = (0.0, 0.0)  # home in the estimator's frame: its origin
HOME_MAX_MOVE_M = 50_000.0  # DO_SET_HOME farther than this is refused (ArduPilot's EKF origin limit)

VEHICLE_PARAMS = (
    ParamSpec("LOITER_RAD", 120.0, 50.0, 2000.0, "m", "loiter and RTL radius"),
    ParamSpec("WP_RADIUS", 120.0, 50.0, 1000.0, "m", "turn radius joining waypoint legs"),
    ParamSpec("ALT_HOLD_RTL", 100.0, -1.0, 1000.0, "m", "RTL altitude above home (-1: hold current)"),
    ParamSpec("FS_SHORT_TMO", 1.5, 0.5, 10.0, "s", "RC loss before the short failsafe"),
    ParamSpec("FS_LONG_TMO", 5.0, 1.0, 300.0, "s", "RC or GCS loss before the long failsafe"),
    ParamSpec("FS_GCS_ENABL", 1, 0, 1, "", "RTL on GCS heartbeat loss (after one was seen)", integer=True),
    ParamSpec("FS_GPS_DR_S", 20.0, 1.0, 600.0, "s", "dead reckoning in AUTO before loitering on GPS loss"),
    ParamSpec("FS_STALE_S", 0.5, 0.05, 5.0, "s", "sensor silence or freeze counted as stale"),
)


def all_params() -> ParamRegistry:
    """Every parameter of the daemon, declared by the modules that own them."""
    return ParamRegistry(
        guidance.PARAMS
        + loops.PARAMS
        + EST_PARAMS
        + VEHICLE_PARAMS
        + rc.PARAMS
        + mixer.PARAMS
        + arming.PARAMS
        + fence.PARAMS
        + rally.PARAMS
        + stats.PARAMS
        + battery.PARAMS
        + modes.PARAMS
        + takeoff.PARAMS
        + landing.PARAMS
        + logger.PARAMS
        + termination.PARAMS
        + camera.PARAMS,
        loops.PAIRS + mixer.PAIRS + rc.PAIRS + battery.PAIRS,
    )


MOTOR_TEST_MAX_S = 30.0  # a motor test's longest run
PATH_SAMPLES = 400  # points of the followed path served to a map (@MINAVE/path.json)


class NonFiniteOutput(ArithmeticError):
    """Guidance or control produced a value that is not a finite number."""


@dataclass
class Demands:
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    airspeed_mps: float = 17.0
    alt_rel_m: float = 100.0
    throttle: float | None = None  # None: TECS decides
    pitch_min_rad: float | None = None  # a floor under TECS's pitch demand (a takeoff's climb)
    speed_first: bool = False  # TECS's pitch holds the speed, the height let go (a law's curve airspeed)


@dataclass
class Telemetry:
    """What the link layer reports; filled by the vehicle each cycle."""

    guidance: GuidanceOutput | None = None
    surfaces: loops.Surfaces = field(default_factory=lambda: loops.Surfaces(0.0, 0.0, 0.0, 0.0))
    pulses_us: tuple[float, ...] = (1500.0, 1500.0, 1000.0, 1500.0)
    wp_dist_m: float = 0.0
    target_bearing_rad: float = 0.0


class Vehicle:
    def __init__(
        self,
        board: Board,
        params: ParamRegistry,
        path_spec: dict | None = None,
        path_origin: tuple[float, float] | None = None,
        use_truth: bool = False,
        auto_arm: bool = False,
        initial_mode: Mode = Mode.AUTO,
    ) -> None:
        self.board = board
        self.params = params
        self.estimator = TruthEstimator(params) if use_truth else Estimator(params)
        self.gains = loops.ControlGains.from_params(params)
        self.memory = loops.ControlMemory()
        self.servo_channels = mixer.channels_from_params(params)
        self.outputs = AuxOutputs(board.servo_count, board.relays)
        self.camera = camera.Camera(params, self.outputs)
        self.terminated = False  # MAV_CMD_DO_FLIGHTTERMINATION (termination.py)
        self.motor_test: tuple[float, int] | None = None  # (throttle 0..1, until) on the ground, disarmed
        params.subscribe(self._on_param)
        self.path_spec = path_spec
        self.path_origin = path_origin
        self.flight_modes = modes.build(self)
        self.modes = ModeMachine(initial_mode, self._on_enter, self.flight_modes)
        self.armed = False
        self.auto_arm = auto_arm
        self.demands = Demands(airspeed_mps=params["TRIM_ARSPD"])
        self.telemetry = Telemetry()
        self.messages: deque[tuple[int, str]] = deque(maxlen=64)
        self.event_log: deque[tuple[int, int, str]] = deque(maxlen=10_000)
        self.on_event: Callable[[int, Severity, str], None] | None = None  # e.g. the daemon's console
        self.missions = MissionRunner()
        self.on_mission_loaded: Callable[[Mission], None] | None = None  # e.g. the daemon saves it
        self.failsafes = FailsafeMonitor()
        self.stale: frozenset[str] = frozenset()
        self.rc = rc.RcInputs()
        self.mode_switch = rc.ModeSwitch()
        self.follower: guidance.PathFollower | None = None
        self.path_offset_ne = (0.0, 0.0)
        self.airspeed_target = params["TRIM_ARSPD"]
        self.min_groundspeed_mps = 0.0  # DO_CHANGE_SPEED's ground speed (ArduPlane's MIN_GNDSPD)
        self.last_gcs_heartbeat_us: int | None = None
        self.nav: NavState = self.estimator.state
        self.last_imu: tuple | None = None
        self.imu_same_since_us: int | None = None
        self.nav_t_us = 0
        self.control_t_us: int | None = None
        self.fence = fence.FenceMonitor(enabled=bool(params["FENCE_ENABLE"]))
        self.rally = rally.RallyPoints()
        self.flight_timer = stats.FlightTimer()
        self.flying = FlyingDetector()
        self.throttle_release = arming.ThrottleRelease()
        self.battery = battery.BatteryMonitor()
        self.on_fence_loaded: Callable[[tuple[MissionItem, ...]], None] | None = None
        self.on_rally_loaded: Callable[[tuple[MissionItem, ...]], None] | None = None
        self.fault_counts: Counter[str] = Counter()
        self.nonfinite_servo_commands = 0
        self._faults_reported: set[str] = set()
        self._fault_tasks_recent: dict[str, int] = {}  # task -> time of its last fault
        self.safe_until_us = -1
        self.fault_latched_until_us = -1
        self.resume_state: FlightState | None = None
        self._resume_wait_since_us: int | None = None

    # --- parameters ------------------------------------------------------------------------
    def _on_param(self, name: str, value: float) -> None:
        if name == "STAT_FLTTIME":
            return  # a statistic: nothing to rebuild
        if name == "FENCE_ENABLE":
            self._fence_switched(bool(value))
        self.servo_channels = mixer.channels_from_params(self.params)
        self.gains = loops.ControlGains.from_params(self.params)
        if name == "TRIM_ARSPD":
            self.airspeed_target = value
        if self.follower is not None:
            self.follower.set_gains_from(self.params)
        if (
            name in ("NAV_LAW", "LOITER_RAD", "WP_RADIUS")
            and self.nav.home is not None
            and self.mode != Mode.INITIALISING
        ):
            self.drop_path()

    @property
    def law(self) -> str:
        return guidance.LAW_BY_CODE[int(self.params["NAV_LAW"])].name

    @property
    def mode(self) -> Mode:
        return self.modes.mode

    @property
    def flight_mode(self) -> FlightMode:
        """The object of the mode flown (INITIALISING: none, the vehicle waits)."""
        obj = self.modes.current
        assert obj is not None, "no mode object while initialising"
        return obj

    @property
    def guided(self) -> GuidedMode:
        obj = self.flight_modes[Mode.GUIDED]
        assert isinstance(obj, GuidedMode)
        return obj

    @property
    def guided_target(self) -> tuple[float, float] | None:
        return self.guided.target

    @property
    def rtl_target_ne(self) -> tuple[float, float]:
        obj = self.flight_modes[Mode.RTL]
        assert isinstance(obj, RtlMode)
        return obj.target

    def say(self, severity: Severity, text: str) -> None:
        self.messages.append((int(severity), text))
        self.event_log.append((self.nav_t_us, int(severity), text))
        if self.on_event is not None:
            self.on_event(self.nav_t_us, severity, text)

    # --- tasks -------------------------------------------------------------------------------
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
            if not self._imu_frozen(imu.t_us):
                est.on_imu(imu)
        if baro is not None:
            est.on_baro(baro)
        if air is not None:
            est.on_airspeed(air)
        if isinstance(est, TruthEstimator) and b.truth is not None:
            truth = b.truth.read()
            if truth is not None:
                est.on_truth(truth)
        sample = b.rc.read()
        if sample is not None:
            self.rc.on_sample(sample.channels_us, sample.t_us, sample.signal)
        if b.battery is not None:
            power = b.battery.read()
            if power is not None:
                self.battery.on_sample(power, self.params)
        self.nav = est.finish(now_us)

    def navigate(self, now_us: int) -> None:
        dt = (now_us - self.nav_t_us) * 1e-6 if self.nav_t_us else 0.02
        self.nav_t_us = now_us
        if self.mode == Mode.INITIALISING and not self._initialise(now_us):
            return
        self._check_failsafes(now_us)
        self._check_fence(now_us)
        self._check_battery(now_us)
        current_landing = self.flight_mode.current_landing()
        self.flying.update(
            now_us, self.nav, self.params, self.armed, current_landing is not None and current_landing.impact
        )
        self.flight_timer.update(now_us, self.armed and self.flying.flying, self.params)
        if self.armed:
            self.throttle_release.update(self.nav)
        self._disarm_if_landed(now_us)
        self._read_mode_switch(now_us)
        self.camera.update(self.nav, now_us)
        self.demands.speed_first = False  # until a law asks for a curve's airspeed this cycle
        if now_us < self.safe_until_us:
            self._safe_demands()
            return
        self.flight_mode.update(now_us, dt)

    def fly_path(self, now_us: int, dt: float, speed: bool = True) -> None:
        """Follow the mode's path (built when there is none): the law's bank, and with
        ``speed`` the cruise airspeed or what the law asks within the envelope."""
        if self.follower is None:
            self.reset_follower()
        if self.follower is None:
            self._safe_demands()
            return
        out = self.follower.step(self._guidance_state(), max(dt, 1e-3))
        if not (
            math.isfinite(out.bank_rad)
            and math.isfinite(out.reference_t)
            and (math.isnan(out.airspeed_ref_mps) or math.isfinite(out.airspeed_ref_mps))
        ):
            raise NonFiniteOutput(f"{self.law} guidance: bank {out.bank_rad}, particle {out.reference_t}")
        self.telemetry.guidance = out
        d = self.demands
        d.roll_rad = out.bank_rad
        if speed:
            d.throttle = None
            d.airspeed_mps = self.airspeed_target
            if not math.isnan(out.airspeed_ref_mps):
                least, most = self._airspeed_limits()
                d.airspeed_mps = min(max(out.airspeed_ref_mps, least), most)
                d.speed_first = self.flying.flying and d.airspeed_mps < self.airspeed_target
            if self.min_groundspeed_mps > 0.0:  # fly faster through the air to keep the ground speed
                short = self.min_groundspeed_mps - self.nav.ground_speed_mps
                d.airspeed_mps = min(max(d.airspeed_mps, self.nav.airspeed_mps + short), self._airspeed_limits()[1])
        self._progress(out, now_us)

    def control(self, now_us: int) -> None:
        dt = (now_us - self.control_t_us) * 1e-6 if self.control_t_us is not None else 0.01
        self.control_t_us = now_us
        dt = min(max(dt, 1e-3), 0.1)
        g, m, nav, d = self.gains, self.memory, self.nav, self.demands
        p, q, r = nav.rates_rads
        kind = self.modes.current.control if self.modes.current is not None else "tecs"
        if kind == "manual":
            ch = self.rc.channels(now_us)
            surfaces = rc.manual_surfaces(ch, self.params) if ch is not None else self._trim_surfaces(0.0)
        elif "imu" in self.stale:
            # No attitude to fly on: trim surfaces and cruise throttle until the IMU is fresh.
            surfaces = self._trim_surfaces(self.params["TRIM_THR"])
            m.h_dem = None
        else:
            aileron = loops.roll_to_aileron(g, m, d.roll_rad, nav.roll_rad, p, dt)
            if kind == "attitude":
                throttle, pitch_dem = (d.throttle or 0.0), d.pitch_rad
                m.h_dem = None
            else:
                throttle, pitch_dem = loops.tecs(
                    g,
                    m,
                    d.alt_rel_m,
                    d.airspeed_mps,
                    nav.alt_rel_m,
                    -nav.vel_ned_mps[2],
                    nav.airspeed_mps,
                    nav.accel_mps2[0],
                    nav.pitch_rad,
                    dt,
                    eas_to_tas(nav.pressure_pa, nav.temp_c),
                    loops.SPEED_FIRST_WEIGHT if d.speed_first else 1.0,
                )
                if d.pitch_min_rad is not None:
                    pitch_dem = max(pitch_dem, d.pitch_min_rad)
                if d.throttle is not None:
                    throttle = d.throttle
            d.pitch_rad = pitch_dem
            elevator = loops.pitch_to_elevator(g, m, pitch_dem, nav.pitch_rad, nav.roll_rad, q, nav.airspeed_mps, dt)
            rudder = loops.coordinate_rudder(g, nav.roll_rad, r, nav.airspeed_mps)
            surfaces = loops.Surfaces(aileron, elevator, throttle, rudder)
        if not self.armed or self.throttle_suppressed():
            test = self.motor_test
            spin = test[0] if test is not None and now_us < test[1] and not self.armed else 0.0
            surfaces = loops.Surfaces(surfaces.aileron, surfaces.elevator, spin, surfaces.rudder)
        if not (
            math.isfinite(surfaces.aileron)
            and math.isfinite(surfaces.elevator)
            and math.isfinite(surfaces.throttle)
            and math.isfinite(surfaces.rudder)
        ):
            raise NonFiniteOutput(f"control output {surfaces}")
        self._write(surfaces)

    def _write(self, surfaces: loops.Surfaces) -> None:
        self.telemetry.surfaces = surfaces
        pulses, bad = mixer.mix(surfaces, self.servo_channels)
        self.nonfinite_servo_commands += bad
        if self.terminated:
            pulses = termination.termination_pulses(self.servo_channels)
        self.outputs.update(self.control_t_us or 0)
        pulses += self.outputs.pulses
        self.telemetry.pulses_us = pulses
        self.board.servos.write(pulses)

    def _trim_surfaces(self, throttle: float) -> loops.Surfaces:
        p = self.params  # not the gains: this is also the fallback when control itself fails
        return loops.Surfaces(p["TRIM_AIL"], p["TRIM_ELEV"], throttle if self.armed else 0.0, p["TRIM_RUD"])

    # --- fault containment --------------------------------------------------------------------
    def on_task_fault(self, task: str, err: BaseException, now_us: int, critical: bool) -> None:
        """A task raised (the scheduler caught it): count, report once per kind, act."""
        kind = f"{task}: {type(err).__name__}"
        self.fault_counts[kind] += 1
        self._fault_tasks_recent[task] = now_us
        if kind not in self._faults_reported:
            self._faults_reported.add(kind)
            self.say(Severity.CRITICAL, f"Fault {kind}")
            self.event_log.append((now_us, int(Severity.CRITICAL), f"Fault {kind}: {err}"))
        if not critical:
            return
        self.fault_latched_until_us = now_us + int(FAULT_LATCH_S * 1e6)
        self.safe_until_us = now_us + int(SAFE_HOLD_S * 1e6)
        self._safe_demands()
        if task in ("control", "output"):
            self._write(self._trim_surfaces(self.params["TRIM_THR"]))

    @property
    def faults_total(self) -> int:
        return sum(self.fault_counts.values())

    def recent_fault_tasks(self, now_us: int, window_s: float = FAULT_LATCH_S) -> set[str]:
        return {t for t, at in self._fault_tasks_recent.items() if now_us - at < window_s * 1e6}

    def _safe_demands(self) -> None:
        d = self.demands
        d.roll_rad, d.throttle = 0.0, None
        d.airspeed_mps = self.params["TRIM_ARSPD"]
        obj = self.modes.current
        if obj is not None and obj.control == "attitude":
            d.pitch_rad, d.throttle = 0.0, self.params["TRIM_THR"]

    # --- start and resume ---------------------------------------------------------------------
    def resume(self, state: FlightState) -> None:
        """An in-flight restart: restore home, baro and heading now; decide, once the sensors
        are in, whether the aircraft is flying (then resume armed, in the saved mode)."""
        self.resume_state = state
        self.estimator.restore(
            LocalFrame(state.home_lat_deg, state.home_lon_deg, state.home_alt_m), state.baro_offset_m, state.yaw_rad
        )

    def _initialise(self, now_us: int) -> bool:
        nav = self.nav
        if nav.home is None or not nav.attitude_ok:
            return False
        state = self.resume_state
        if state is not None:
            if self._resume_wait_since_us is None:
                self._resume_wait_since_us = now_us
            if not nav.gps_ok and now_us - self._resume_wait_since_us < RESUME_GPS_WAIT_S * 1e6:
                return False
            self.resume_state = None
            if arming.is_flying(nav, self.params):
                self.flying.start_flying(now_us)
                self.throttle_release.released = True
                self._resume_in_flight(state)
                return True
            self.say(Severity.INFO, "Restart state ignored: not flying")
        self.say(Severity.INFO, f"Home {nav.home.lat0_deg:.6f} {nav.home.lon0_deg:.6f}")
        self._rebase_mission_home()
        self.demands.alt_rel_m = nav.alt_rel_m  # altitude hold where the autopilot took over
        self.modes.start(self.modes.queued, "start")
        if self.auto_arm:
            self.arm(force=True)
        elif not self.params["ARMING_REQUIRE"]:
            self.arm()
        return True

    def _resume_in_flight(self, state: FlightState) -> None:
        mode = Mode(state.mode)  # persist checked it is a flight mode
        self.armed = state.armed
        home = self.nav.home
        if state.guided_lat_deg is not None and state.guided_lon_deg is not None and home is not None:
            self.guided.target = home.to_ned(state.guided_lat_deg, state.guided_lon_deg, home.alt0_m)[:2]
        self.demands.alt_rel_m = state.alt_demand_m
        self._rebase_mission_home()
        if len(self.missions) > 1:
            self.missions.set_current(state.mission_index)
        self.mode_switch.take_baseline(self.rc.channels(self.nav_t_us), self.params)
        self.say(
            Severity.CRITICAL,
            f"WDG: resumed {'armed' if state.armed else 'disarmed'} {mode.name} WP {self.missions.index}",
        )
        self.modes.start(mode, "watchdog resume")

    def flight_state(self, saved: BootTime) -> FlightState | None:
        """What an in-flight restart needs (None before there is a home)."""
        home = self.nav.home
        if home is None or self.mode == Mode.INITIALISING:
            return None
        guided = home.to_lla(*self.guided_target, 0.0)[:2] if self.guided_target is not None else (None, None)
        return FlightState(
            saved.boot_id,
            saved.seconds,
            self.armed,
            int(self.mode),
            home.lat0_deg,
            home.lon0_deg,
            home.alt0_m,
            self.missions.index,
            self.demands.alt_rel_m,
            self.estimator.baro_offset_m,
            self.nav.yaw_rad,
            *guided,
        )

    # --- modes -------------------------------------------------------------------------------
    @property
    def position_ok(self) -> bool:
        return self.nav.home is not None

    home_ne = HOME_NE

    def set_mode(self, mode: int, text: str = "GCS", reason: ModeReason = ModeReason.GCS_COMMAND) -> tuple[bool, str]:
        return self.modes.request(mode, text, self.position_ok, reason)

    def _on_enter(self, mode: Mode, old: Mode, reason: str) -> None:
        """The mode machine changed mode (before the new mode's ``enter``)."""
        self.say(Severity.INFO, f"Mode {mode.name} ({reason})")
        new_obj, old_obj = self.flight_modes.get(mode), self.flight_modes.get(old)
        if new_obj is not None and new_obj.control == "tecs" and old_obj is not None and old_obj.control != "tecs":
            self.demands.alt_rel_m = self.nav.alt_rel_m  # hold the altitude the pilot left it at
        self.demands.pitch_min_rad = None
        self.telemetry.guidance = None
        self.drop_path()

    def drop_path(self) -> None:
        """Drop the current path: the next navigate builds the mode's path (inside the
        contained task, so a command never runs path building in the link's context)."""
        self.follower = None
        self.missions.leg = None

    def drop_follower(self) -> None:
        """Rebuild the follower on the mode's path of the moment (the mission's leg stays)."""
        self.follower = None

    def reset_follower(self) -> None:
        """Build the follower on the current mode's path (none: no follower)."""
        self.follower = None
        obj = self.modes.current
        if obj is None or self.nav.home is None:
            return
        self.path_offset_ne = (0.0, 0.0)
        path = obj.path()
        if path is None:
            return
        self.follower = guidance.PathFollower(self.law, path)
        self.follower.set_gains_from(self.params)

    def is_flying(self) -> bool:
        return self.flying.flying

    def throttle_suppressed(self) -> bool:
        """Idle throttle on the ground (``arming.ThrottleRelease``) in an automatic mode; the
        pilot's modes, a takeoff and a landing give their own."""
        obj = self.modes.current
        if self.throttle_release.released or obj is None or obj.control != "tecs" or obj.taking_off:
            return False
        return obj.current_landing() is None

    def _disarm_if_landed(self, now_us: int) -> None:
        obj = self.modes.current
        current = obj.current_landing() if obj is not None else None
        if self.armed and current is not None and current.disarm_due(now_us, self.flying):
            self.say(Severity.INFO, "Auto disarmed")
            self.disarm(force=True)

    def go_around(self, alt_rel_m: float | None) -> tuple[bool, str]:
        """MAV_CMD_DO_GO_AROUND: abort the landing flown, climbing to ``alt_rel_m`` (None: the
        landing's abort altitude)."""
        if alt_rel_m is not None and not (math.isfinite(alt_rel_m) and 0.0 <= alt_rel_m <= ALT_RANGE_M[1]):
            return False, f"go-around altitude {alt_rel_m:g} m invalid"
        obj = self.modes.current
        if obj is None or obj.current_landing() is None:
            return False, "not landing"
        auto = self.flight_modes[Mode.AUTO]
        assert isinstance(auto, AutoMode)
        return auto.go_around(alt_rel_m)

    def start_landing_sequence(self, text: str, reason: ModeReason) -> tuple[bool, str]:
        """Fly the mission from the nearest DO_LAND_START in AUTO (an RTL with RTL_AUTOLAND,
        MAV_CMD_DO_LAND_START, a failsafe or the fence that lands)."""
        auto = self.flight_modes[Mode.AUTO]
        assert isinstance(auto, AutoMode)
        return auto.start_landing_sequence(text, reason)

    def here_ne(self) -> tuple[float, float]:
        return self.nav.north_m, self.nav.east_m

    def _target_ne(self) -> tuple[float, float] | None:
        """The waypoint a ground station shows: the mode's target (the current mission item,
        the RTL or guided target), else the orbit's centre; None on a scenario path (its
        reference point is shown)."""
        obj = self.modes.current
        target = obj.shown_target() if obj is not None else None
        if target is not None:
            return target
        path = self.follower.path if self.follower is not None else None
        if isinstance(path, Circle):
            return path.cn + self.path_offset_ne[0], path.ce + self.path_offset_ne[1]
        return None

    def _guidance_state(self) -> GuidanceState:
        nav = self.nav
        vn, ve, _ = nav.vel_ned_mps
        on, oe = self.path_offset_ne
        return GuidanceState(
            nav.north_m - on,
            nav.east_m - oe,
            math.atan2(ve, vn),
            math.hypot(vn, ve),
            nav.yaw_rad,
            max(nav.airspeed_mps, 1.0),
            *nav.wind_ne_mps,
            self.airspeed_target,
            self._airspeed_limits()[0],
            loops.slowing_per_m(self.gains, eas_to_tas(nav.pressure_pa, nav.temp_c)),
        )

    def _airspeed_limits(self) -> tuple[float, float]:
        """ARSPD_MIN and ARSPD_MAX, equivalent airspeeds, as true airspeeds in today's air."""
        ratio = eas_to_tas(self.nav.pressure_pa, self.nav.temp_c)
        return self.params["ARSPD_MIN"] * ratio, self.params["ARSPD_MAX"] * ratio

    def _progress(self, out: GuidanceOutput, now_us: int) -> None:
        self.flight_mode.progress(out, now_us)
        follower = self.follower
        if follower is None:
            return
        target = self._target_ne()
        if target is None:
            p = follower.path.at(out.reference_t)
            target = (p.north_m + self.path_offset_ne[0], p.east_m + self.path_offset_ne[1])
        dn, de = target[0] - self.nav.north_m, target[1] - self.nav.east_m
        self.telemetry.wp_dist_m = math.hypot(dn, de)
        self.telemetry.target_bearing_rad = math.atan2(de, dn)

    # --- missions --------------------------------------------------------------------------
    def load_mission(self, mission: Mission) -> None:
        home = self.nav.home
        if home is not None and len(mission):
            mission = mission.with_home(home.lat0_deg, home.lon0_deg, home.alt0_m)
        changed = self.missions.load(mission)
        if self.on_mission_loaded is not None:
            self.on_mission_loaded(mission)
        if self.mode == Mode.AUTO and changed:
            self.drop_path()

    @property
    def mission(self) -> Mission:
        return self.missions.mission

    def _rebase_mission_home(self) -> None:
        home = self.nav.home
        if home is not None and len(self.missions.mission):
            self.missions.mission = self.missions.mission.with_home(home.lat0_deg, home.lon0_deg, home.alt0_m)

    def set_mission_current(self, seq: int) -> bool:
        if not self.missions.set_current(seq):
            return False
        if self.mode == Mode.AUTO:
            self.drop_path()
        return True

    def start_mission(self, first: int) -> tuple[bool, str]:
        if not self.missions.active:
            return False, "no mission"
        self.set_mission_current(first if first >= 1 else 1)
        return self.set_mode(Mode.AUTO, "mission start")

    def path_samples(self, count: int = PATH_SAMPLES) -> list[tuple[float, float]]:
        """The followed path as ``count`` (lat, lon) points; [] without a path or a home."""
        home, follower = self.nav.home, self.follower
        if home is None or follower is None:
            return []
        path, (on, oe) = follower.path, self.path_offset_ne
        points = []
        for i in range(count):
            p = path.at(path.t_start + (path.t_end - path.t_start) * i / (count - 1))
            lat, lon, _ = home.to_lla(p.north_m + on, p.east_m + oe, 0.0)
            points.append((round(lat, 7), round(lon, 7)))
        return points

    def particle_lla(self) -> tuple[float, float] | None:
        """Where the law's reference point (the virtual particle) is, or None."""
        home, follower, g = self.nav.home, self.follower, self.telemetry.guidance
        if home is None or follower is None or g is None:
            return None
        p = follower.path.at(g.reference_t)
        on, oe = self.path_offset_ne
        lat, lon, _ = home.to_lla(p.north_m + on, p.east_m + oe, 0.0)
        return lat, lon

    # --- commands from outside ------------------------------------------------------------------
    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float, relative_alt: bool) -> tuple[bool, str]:
        """GUIDED to a point (DO_REPOSITION). ``alt_m`` is relative to home or AMSL; NaN keeps
        the current altitude demand."""
        home = self.nav.home
        if home is None:
            return False, "no position estimate"
        if math.isnan(alt_m):
            alt_rel = self.demands.alt_rel_m
        else:
            alt_rel = alt_m if relative_alt else alt_m - home.alt0_m
        problem = position_problem(lat_deg, lon_deg, alt_rel)
        if problem:
            return False, f"reposition: {problem}"
        n, e, _ = home.to_ned(lat_deg, lon_deg, home.alt0_m)
        ok, text = self.guided.go_to((n, e), alt_rel, "reposition", ModeReason.GCS_COMMAND)
        if not ok:
            return False, text
        return True, "reposition accepted"

    def takeoff(self, alt_rel_m: float | None) -> tuple[bool, str]:
        """MAV_CMD_NAV_TAKEOFF: TAKEOFF mode to ``alt_rel_m`` above home (None: TKOFF_ALT)."""
        if alt_rel_m is not None and not (math.isfinite(alt_rel_m) and 0.0 < alt_rel_m <= ALT_RANGE_M[1]):
            return False, f"takeoff altitude {alt_rel_m:g} m outside 0..{ALT_RANGE_M[1]:g}"
        obj = self.flight_modes[Mode.TAKEOFF]
        assert isinstance(obj, TakeoffMode)
        return obj.start(alt_rel_m, "takeoff command")

    def set_home(self, lat_deg: float, lon_deg: float, alt_m: float, frame: int = Frame.GLOBAL) -> tuple[bool, str]:
        """DO_SET_HOME (``alt_m`` in ``frame``: AMSL, or above the old home): the estimator's frame
        moves to the new home and everything measured from home with it. RTL and the mission are
        rebuilt on the new home (RTL at ALT_HOLD_RTL above it, relative items above it); any
        other path in flight, and its altitude, stay where they are."""
        home = self.nav.home
        if home is None:
            return False, "no position estimate yet"
        problem = frame_problem(frame)
        if problem:
            return False, f"home {problem}"
        alt_amsl = alt_m if frame in AMSL_FRAMES else alt_m + home.alt0_m
        problem = arming.home_problem(lat_deg, lon_deg, alt_amsl)
        if problem:
            return False, problem
        n, e, _ = home.to_ned(lat_deg, lon_deg, home.alt0_m)
        if math.hypot(n, e) > HOME_MAX_MOVE_M:
            return False, f"home {math.hypot(n, e) / 1000:.0f} km away (limit {HOME_MAX_MOVE_M / 1000:.0f})"
        dn, de, dd = self.estimator.move_home(LocalFrame(lat_deg, lon_deg, alt_amsl))
        for obj in self.flight_modes.values():
            obj.frame_moved(dn, de)
        self._rebase_mission_home()
        self.say(Severity.INFO, f"Home set {lat_deg:.6f} {lon_deg:.6f} {alt_amsl:.1f} m")
        current = self.modes.current
        if current is not None:
            current.home_moved(dn, de, dd)
        else:
            self.demands.alt_rel_m -= dd
        return True, "home set"

    def set_home_here(self) -> tuple[bool, str]:
        nav = self.nav
        return self.set_home(nav.lat_deg, nav.lon_deg, nav.alt_msl_m)

    def terminate(self, on: bool) -> tuple[bool, str]:
        """MAV_CMD_DO_FLIGHTTERMINATION: only armed and with AFS_ENABLE; 0 clears it."""
        if not on:
            self.terminated = False
            return True, "termination cleared"
        if not self.params["AFS_ENABLE"]:
            return False, "flight termination disabled (AFS_ENABLE 0)"
        if not self.armed:
            return False, "flight termination: disarmed"
        self.terminated = True
        self.say(Severity.CRITICAL, "Flight terminated")
        return True, "terminated"

    def start_motor_test(self, throttle: float, seconds: float, now_us: int) -> tuple[bool, str]:
        """MAV_CMD_DO_MOTOR_TEST: the throttle at ``throttle`` (0..1) for ``seconds``, on the
        ground and disarmed only."""
        if self.armed:
            return False, "motor test: armed"
        if self.is_flying():
            return False, "motor test: flying"
        if not (0.0 <= throttle <= 1.0 and 0.0 < seconds <= MOTOR_TEST_MAX_S):
            return False, f"motor test: throttle 0..100 %, 0..{MOTOR_TEST_MAX_S:g} s"
        self.motor_test = (throttle, now_us + int(seconds * 1e6))
        self.say(Severity.INFO, f"Motor test {throttle * 100:.0f}% for {seconds:g} s")
        return True, "motor test"

    def rc_override(self, channels_us: tuple[int, ...], now_us: int) -> bool:
        return self.rc.set_override(channels_us, now_us)

    def gcs_heartbeat(self, now_us: int) -> None:
        self.last_gcs_heartbeat_us = now_us

    # --- sticks and the mode switch ---------------------------------------------------------------
    def stick_demands(self, now_us: int) -> None:
        """The sticks' bank, pitch and throttle (no sticks: wings level at trim throttle)."""
        ch = self.rc.channels(now_us)
        d = self.demands
        if ch is None:
            d.roll_rad, d.pitch_rad, d.throttle = 0.0, 0.0, self.params["TRIM_THR"]
            return
        d.roll_rad, d.pitch_rad, d.throttle = rc.stick_demands(ch, self.params)

    def _read_mode_switch(self, now_us: int) -> None:
        in_failsafe = self.failsafes.is_active("rc_short") or self.failsafes.is_active("rc_long")
        target = self.mode_switch.update(self.rc.channels(now_us), now_us, self.params, in_failsafe)
        if target is not None:
            ok, text = self.set_mode(target, "RC switch", ModeReason.RC_COMMAND)
            if not ok:
                self.say(Severity.WARNING, f"RC switch: {text}")

    # --- arming ---------------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        problems = arming.prearm_failures(self.nav, self.stale, len(self.recent_fault_tasks(self.nav_t_us)))
        if self.fence.enabled and self.fence.breached:
            problems.append("vehicle outside fence")
        problems += self.battery.arming_failures(self.nav_t_us, self.params)
        obj = self.modes.current
        if obj is not None and not obj.allows_arming:
            problems.append(f"mode {obj.name} not armable")
        if not self.params["RTL_AUTOLAND"] and any(it.command == Cmd.DO_LAND_START for it in self.mission.items):
            problems.append("DO_LAND_START set and RTL_AUTOLAND disabled")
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
        self.throttle_release.rearm()
        self.motor_test = None
        self.say(Severity.INFO, "Throttle armed")
        return True, "armed"

    def disarm(self, force: bool = False) -> tuple[bool, str]:
        if not self.armed:
            return True, "already disarmed"
        if not force and self.flying.flying:
            return False, "refusing to disarm in flight (use force)"
        self.armed = False
        self.fence.rearm()
        self.say(Severity.INFO, "Throttle disarmed")
        return True, "disarmed"

    def calibrate_imu(self, gyro: bool, level: bool) -> tuple[bool, str]:
        """The ground calibrations (``estimation.calibration``), disarmed only: whether all took,
        and the refusals' reasons (the link reports those; what took is said here)."""
        if self.armed:
            return False, "Calibration refused: armed"
        done = self.estimator.calibrate(gyro, level)
        for ok, text in done:
            if ok:
                self.say(Severity.INFO, text)
        refused = [text for ok, text in done if not ok]
        return not refused, "; ".join(refused)

    # --- failsafes --------------------------------------------------------------------------------
    def _stale_sensors(self, now_us: int) -> frozenset[str]:
        nav = self.nav
        tmo_us = self.params["FS_STALE_S"] * 1e6
        stale = {
            name
            for name, last in (("imu", nav.last_imu_us), ("baro", nav.last_baro_us), ("airspeed", nav.last_airspeed_us))
            if now_us - last > tmo_us
        }
        if self._imu_frozen(now_us):
            stale.add("imu")
        return frozenset(stale)

    def _imu_frozen(self, t_us: int) -> bool:
        """The IMU has repeated the same sample for longer than FS_STALE_S."""
        since = self.imu_same_since_us
        return since is not None and t_us - since > self.params["FS_STALE_S"] * 1e6

    def _check_failsafes(self, now_us: int) -> None:
        p, nav = self.params, self.nav
        self.stale = self._stale_sensors(now_us)
        gcs_lost = bool(
            p["FS_GCS_ENABL"]
            and self.last_gcs_heartbeat_us is not None
            and (now_us - self.last_gcs_heartbeat_us) * 1e-6 > p["FS_LONG_TMO"]
        )
        inputs = FailsafeInputs(
            rc_lost=self.rc.lost(now_us),
            gcs_lost=gcs_lost,
            gps_lost=nav.home is not None and not nav.gps_ok,
            gps_glitch=nav.gps_glitch,
            airspeed_failed=not nav.airspeed_ok,
            baro_failed=not nav.baro_ok,
            baro_glitch=nav.baro_glitch,
            stale=self.stale,
            internal_fault=now_us < self.fault_latched_until_us,
        )
        obj = self.modes.current
        defer = not self.flying.flying or (obj is not None and obj.defers_failsafes)
        for t in self.failsafes.update(inputs, now_us, p, self.modes, self.position_ok, defer):
            row = t.row  # each transition is applied before the next row is decided
            if t.act and row.action is not None:
                self.set_mode(row.action, row.name.replace("_", " ") + " failsafe", row.reason)
            elif t.entered:
                self.say(Severity.CRITICAL, row.message)
            else:
                self.say(Severity.INFO, row.recovery_message)
                if t.restore is not None:
                    self.set_mode(t.restore, f"{row.name.replace('_', ' ')} cleared", row.recovery_reason)

    @property
    def in_failsafe(self) -> bool:
        return bool(self.failsafes.active & {"rc_short", "rc_long", "gcs", "gps", "internal_fault"})

    @property
    def mission_current(self) -> int:
        return self.missions.index

    # --- geofence and rally points ------------------------------------------------------------
    def fence_items(self) -> tuple[MissionItem, ...]:
        return self.fence.fence.items

    def check_fence_item(self, item: MissionItem, count: int) -> None:
        err = fence.fence_item_problem(item)
        if err:
            raise err

    def load_fence(self, items: list[MissionItem]) -> str:
        """Install a fence (raises MissionError and keeps the old one if it is not valid)."""
        self.fence.fence = fence.Fence.from_items(items)  # a breach in progress stays: the next check judges it
        if self.on_fence_loaded is not None:
            self.on_fence_loaded(self.fence.fence.items)
        return f"Fence: {len(items)} items, {len(self.fence.fence.zones)} zones accepted"

    def rally_items(self) -> tuple[MissionItem, ...]:
        return self.rally.items

    def check_rally_item(self, item: MissionItem, count: int) -> None:
        err = rally.rally_item_problem(item)
        if err:
            raise err

    def load_rally(self, items: list[MissionItem]) -> str:
        self.rally = rally.RallyPoints.from_items(items)
        if self.on_rally_loaded is not None:
            self.on_rally_loaded(self.rally.items)
        return f"Rally: {len(items)} points accepted"

    def fence_configured(self) -> bool:
        """A limit FENCE_TYPE selects exists (altitudes and the circle always; polygons once loaded)."""
        kinds = int(self.params["FENCE_TYPE"])
        return bool(kinds & (fence.TYPE_ALT_MAX | fence.TYPE_ALT_MIN | fence.TYPE_CIRCLE)) or bool(
            kinds & fence.TYPE_POLYGON and self.fence.fence.zones
        )

    def enable_fence(self, on: bool) -> tuple[bool, str]:
        """DO_FENCE_ENABLE: sets FENCE_ENABLE (its listeners act, as for a PARAM_SET)."""
        try:
            self.params.set("FENCE_ENABLE", 1.0 if on else 0.0)
        except ParamError as err:
            return False, str(err)
        return True, "fence enabled" if on else "fence disabled"

    def _fence_switched(self, on: bool) -> None:
        f = self.fence
        if on == f.enabled:
            return
        f.enabled = on
        if not on:
            f.rearm()
            modes = self.modes
            if modes.reason == ModeReason.FENCE_BREACHED and modes.previous != Mode.INITIALISING:
                self.set_mode(modes.previous, "fence disabled", ModeReason.FENCE_RETURN_PREVIOUS_MODE)
        self.say(Severity.INFO, "Fence enabled" if on else "Fence disabled")

    def _check_fence(self, now_us: int) -> None:
        f, nav, p = self.fence, self.nav, self.params
        event = f.update(now_us, nav.lat_deg, nav.lon_deg, nav.alt_rel_m, nav.home, p)
        if event is None:
            return
        if event.text:
            self.say(Severity.INFO if event.kind == "cleared" else Severity.CRITICAL, event.text)
        action = int(p["FENCE_ACTION"])
        if not self.armed or not fence.takes_action(event.kind, action, self.mode, self.modes.reason):
            return
        obj = self.modes.current
        if self.mode == Mode.AUTO and self.modes.reason in (ModeReason.FENCE_BREACHED, ModeReason.BATTERY_FAILSAFE):
            return  # a failsafe's landing sequence: returning already, as an RTL
        if action == fence.ACTION_GUIDED:
            self._fence_return(event.kind == "backup")
        elif action == fence.ACTION_AUTOLAND_OR_RTL and (
            (obj is not None and obj.current_landing() is not None)
            or self.start_landing_sequence("fence breach", ModeReason.FENCE_BREACHED)[0]
        ):
            return
        else:
            self.set_mode(
                Mode.RTL, "fence backup breach" if event.kind == "backup" else "fence breach", ModeReason.FENCE_BREACHED
            )

    def _fence_return(self, backup: bool) -> None:
        """GUIDED to the fence's return point (or a rally point, FENCE_RET_RALLY)."""
        p, home = self.params, self.nav.home
        assert home is not None
        alt = p["FENCE_RET_ALT"] or (max(p["FENCE_ALT_MIN"], 0.0) + p["FENCE_ALT_MAX"]) / 2.0
        target_ne = None
        if p["FENCE_RET_RALLY"]:
            chosen = self.rally.rtl_target(home, HOME_NE, self.here_ne(), p)
            if chosen is not None:
                target_ne, alt = (chosen[0], chosen[1]), chosen[2]
        if target_ne is None:
            ret = self.fence.fence.default_return()
            if ret is not None:
                n, e, _ = home.to_ned(ret[0], ret[1], home.alt0_m)
                target_ne = (n, e)
            else:
                target_ne = HOME_NE
        self.guided.go_to(
            target_ne, alt, "fence backup breach" if backup else "fence breach", ModeReason.FENCE_BREACHED
        )

    # --- battery --------------------------------------------------------------------------------
    def battery_reading(self) -> BatteryReading:
        return self.battery.reading(self.nav_t_us, self.params)

    def _check_battery(self, now_us: int) -> None:
        health = self.battery.health_change(now_us, self.params)
        if health is not None:
            self.say(Severity.INFO if health[0] else Severity.CRITICAL, health[1])
        event = self.battery.check(now_us, self.armed, self.params)
        if event is None:
            return
        self.say(Severity.CRITICAL, event.text)
        text = f"battery {battery.Level.NAMES[event.level]} failsafe"
        if event.action != battery.ACTION_NONE and not self.flying.flying:
            if self.armed:  # no climb on the ground, and no launch on a flat battery
                self.say(Severity.CRITICAL, "Battery failsafe on the ground: disarmed")
                self.disarm(force=True)
            return
        obj = self.modes.current
        if event.action == battery.ACTION_LAND and obj is not None and obj.current_landing() is not None:
            return  # never stop a landing already flown
        if event.action == battery.ACTION_LAND and self.start_landing_sequence(text, ModeReason.BATTERY_FAILSAFE)[0]:
            return
        if event.action in (battery.ACTION_RTL, battery.ACTION_LAND):  # an RTL already flown becomes the failsafe's
            self.set_mode(Mode.RTL, text, ModeReason.BATTERY_FAILSAFE)
