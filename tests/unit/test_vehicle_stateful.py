"""Hypothesis drives random sequences of ground-station commands, hostile mission uploads,
parameter sets, RC changes, sensor dropouts, barometer glitches, home moves, fence uploads
and enables, battery levels and daemon restarts (the wall clock stepped in between, the state
file sometimes corrupt) against the vehicle on the null board.

Invariants after every step: no fault was contained (hostile input is refused where it
enters, never reaches a task), every cycle finishes (an alarm guards each step), servo
outputs are finite and within their limits, throttle sits at its minimum while disarmed,
the mode is always a valid mode, the altitude estimate stays within ALT_BOUND_M of the
world's, home agrees everywhere it is read, after every fence check that found a breach the
vehicle flies the fence action's mode or returns (RTL, or the landing sequence a fence or
battery failsafe flies), unless the pilot took over in a stick mode, and a battery failsafe's
RTL is left only by a pilot or ground-station command. A restart from a sound state file
resumes armed as it was, in its mode; one from a corrupt file starts afresh. Takeoff and
landing: takeoff, go-around and landing-sequence commands, circuits uploaded (takeoff,
DO_LAND_START, NAV_LAND; some hostile), the world thrown well or badly or parked on the
ground; the throttle sits at idle while a takeoff waits for its launch and in a landing's
flare, and a landing's stages only move on (NORMAL, APPROACH, FINAL, ABORT)."""

from __future__ import annotations

import inspect
import json
import math
import shutil
import signal
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from unittest import mock

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from autopilot.estimation.geodesy import LocalFrame
from autopilot.link.streams import STREAM_BY_NAME
from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem
from autopilot.params import ParamError
from autopilot.vehicle import Mode, fence
from autopilot.vehicle.fence import FenceCmd
from autopilot.vehicle.landing import Stage
from autopilot.vehicle.modes import STICK_MODES, ModeReason
from autopilot.vehicle.persist import BootTime
from hal.atmosphere import isa_pressure_pa
from tests.fakes import HOME, Harness

LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}
STEP_WALL_LIMIT_S = 20
ALT_BOUND_M = 25.0  # the altitude estimate's largest distance from the world's
PLAUSIBLE_PA = (30000.0, 110000.0)  # a pressure outside is refused wherever it comes from

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e4, 1e4), st.sampled_from([0.0, -1.0, 1.0, 1e9])
)
offsets_m = st.one_of(st.floats(-3000, 3000), st.sampled_from([0.0, 0.3, 40.0]))
commands = st.sampled_from(
    [Cmd.NAV_WAYPOINT] * 6
    + [
        Cmd.NAV_LOITER_UNLIM,
        Cmd.NAV_LOITER_TURNS,
        Cmd.NAV_LOITER_TIME,
        Cmd.NAV_RETURN_TO_LAUNCH,
        Cmd.DO_JUMP,
        Cmd.DO_JUMP,
        Cmd.DO_CHANGE_SPEED,
        999,
    ]
)
pulses = st.one_of(st.integers(900, 2100), st.sampled_from([0, 800, 1000, 1500, 2000, 2200, 65535]))
STATE_CORRUPTIONS = [
    ("baro_offset_m", math.nan),
    ("armed", "false"),
    ("home_lat_deg", 400.0),
    ("mission_index", "1"),
    ("mode", 99),
    ("yaw_rad", None),
]


@st.composite
def items(draw, seq: int, count: int) -> MissionItem:
    command = draw(commands)
    hostile = draw(st.integers(0, 9)) == 0  # one item in ten is hostile in every field
    frame = (
        draw(st.sampled_from([Frame.GLOBAL_RELATIVE_ALT_INT, Frame.GLOBAL_INT, Frame.MISSION, 1]))
        if hostile
        else Frame.GLOBAL_RELATIVE_ALT_INT
    )
    sane = st.floats(0, 30)
    if command == Cmd.DO_JUMP:
        p1, p2 = float(draw(st.integers(-1, count))), float(draw(st.sampled_from([-1, 0, 1, 2, 1000, 1e6])))
    else:
        p1, p2 = (draw(floats), draw(floats)) if hostile else (draw(st.floats(1, 30)), draw(sane))
    if not hostile:
        lat = HOME[0] + draw(offsets_m) / 111_320.0
        lon = HOME[1] + draw(offsets_m) / 104_950.0
    else:
        lat, lon = draw(st.sampled_from([(0.0, 0.0), (95.0, 0.0), (HOME[0], 200.0), (HOME[0], HOME[1])]))
    radius = draw(floats) if hostile else draw(st.floats(-500, 500))
    alt = draw(floats) if hostile else draw(st.floats(-50, 300))
    return MissionItem(seq, command, frame, p1, p2, radius, 0.0, round(lat * 1e7), round(lon * 1e7), alt)


HOME_ITEM = MissionItem(
    0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, lat_e7=round(HOME[0] * 1e7), lon_e7=round(HOME[1] * 1e7), alt_m=HOME[2]
)


def _wp(seq: int, north_m: float, east_m: float, **kw) -> MissionItem:
    return MissionItem(
        seq,
        Cmd.NAV_WAYPOINT,
        Frame.GLOBAL_RELATIVE_ALT_INT,
        lat_e7=round((HOME[0] + north_m / 111_320.0) * 1e7),
        lon_e7=round((HOME[1] + east_m / 104_950.0) * 1e7),
        alt_m=100.0,
        **kw,
    )


def _jump(seq: int, target: int, repeat: float = -1.0) -> MissionItem:
    return MissionItem(seq, Cmd.DO_JUMP, Frame.MISSION, float(target), repeat)


# The hostile shapes the issue names, beside random items.
TEMPLATES = [
    [HOME_ITEM, _wp(1, 300, 0), _jump(2, 3), _jump(3, 2)],  # a jump cycle
    [HOME_ITEM, _jump(1, 2), _jump(2, 1), _wp(3, 300, 0)],  # ... at once
    [HOME_ITEM, _wp(1, 300, 0), _jump(2, 2)],  # a jump to itself
    [HOME_ITEM, _wp(1, 200, 0), _wp(2, 200, 0), _wp(3, 200, 0.2), _wp(4, 400, 0)],  # zero-length legs
    [HOME_ITEM, _wp(1, 300, 0), _wp(2, 0, 0), _wp(3, 300, 0)],  # reversals
    [HOME_ITEM] + [_wp(i, 40 * i, 40 * (i % 2)) for i in range(1, 9)],  # a 40 m zig-zag
    [HOME_ITEM, _wp(1, 300, 0, param1=math.nan)],  # a NaN field
    [
        HOME_ITEM,
        MissionItem(1, Cmd.NAV_WAYPOINT, Frame.GLOBAL_RELATIVE_ALT_INT, lat_e7=91 * 10**7, lon_e7=0, alt_m=100.0),
    ],  # out of range
    [HOME_ITEM, _wp(1, 300, 0), _wp(2, 600, 0), _jump(3, 1, 2.0), _wp(4, 900, 0)],  # a loop that ends
]


@st.composite
def missions(draw) -> list[MissionItem]:
    if draw(st.booleans()):
        return draw(st.sampled_from(TEMPLATES))
    count = draw(st.integers(1, 12))
    return [HOME_ITEM] + [draw(items(i, count)) for i in range(1, count)]


class VehicleUnderFire(RuleBasedStateMachine):
    @initialize()
    def start(self) -> None:
        self.folder = Path(tempfile.mkdtemp())
        self.cfg = {
            "path": LINE,
            "params": {"set": {"FLTMODE_CH": 5, "FLTMODE1": 10, "FLTMODE6": 0}},
            "vehicle": {"state_file": str(self.folder / "state.json")},
        }
        self.h = Harness(self.cfg, battery=True)
        self.h.run(1.0)

    def teardown(self) -> None:
        self.h.close()
        shutil.rmtree(self.folder, ignore_errors=True)

    def _guarded(self, action) -> None:
        def expired(signum, frame):
            raise AssertionError(f"a step did not finish within {STEP_WALL_LIMIT_S} s")

        previous = signal.signal(signal.SIGALRM, expired)
        signal.alarm(STEP_WALL_LIMIT_S)
        try:
            action()
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)

    @rule(seconds=st.one_of(st.floats(0.02, 3.0), st.floats(3.0, 30.0)))
    def fly(self, seconds: float) -> None:
        self._guarded(lambda: self.h.run(seconds))
        self._servos_are_finite_within_limits_and_throttle_idle_when_disarmed()
        self._throttle_idle_while_a_takeoff_waits_and_in_a_flare()

    @rule(mode=st.one_of(st.sampled_from([int(m) for m in Mode]), st.integers(-5, 40)))
    def gcs_sets_mode(self, mode: int) -> None:
        before = self.h.vehicle.mode
        ok, text = self.h.vehicle.set_mode(mode)
        assert ok or self.h.vehicle.mode == before, text

    @rule(arm=st.booleans(), force=st.booleans())
    def gcs_arms(self, arm: bool, force: bool) -> None:
        v = self.h.vehicle
        ok, _ = v.arm(force) if arm else v.disarm(force)
        if ok:
            assert v.armed == arm

    @rule(mission=missions())
    def gcs_uploads(self, mission: list[MissionItem]) -> None:
        v = self.h.vehicle
        before = v.mission
        try:
            accepted = Mission.from_items(mission)
        except MissionError as err:
            assert str(err) and v.mission is before
            return
        v.load_mission(accepted)

    @rule(seq=st.integers(-3, 15))
    def gcs_sets_current(self, seq: int) -> None:
        self.h.vehicle.set_mission_current(seq)

    @rule(data=st.data())
    def gcs_sets_a_parameter(self, data) -> None:
        params = self.h.vehicle.params
        name = data.draw(st.sampled_from(params.names()))
        spec = params.spec(name)
        value = data.draw(st.one_of(floats, st.floats(spec.min, spec.max), st.sampled_from([spec.min, spec.max])))
        old = params[name]
        try:
            params.set(name, value)
        except ParamError as err:
            assert str(err) and params[name] == old

    @rule(dn=offsets_m, de=offsets_m, alt=floats, relative=st.booleans())
    def gcs_repositions(self, dn: float, de: float, alt: float, relative: bool) -> None:
        lat, lon = self.h.latlon(dn, de)
        before = self.h.vehicle.mode
        ok, text = self.h.vehicle.reposition(lat, lon, alt, relative)
        assert ok or self.h.vehicle.mode == before, text

    @rule(lat=st.one_of(floats, st.just(HOME[0])), lon=st.one_of(floats, st.just(HOME[1])), alt=floats)
    def gcs_sets_home(self, lat: float, lon: float, alt: float) -> None:
        self.h.vehicle.set_home(lat, lon, alt)

    @rule(speed=floats)
    def gcs_changes_speed(self, speed: float) -> None:
        self.h.vehicle.change_speed(speed)

    @rule(channels=st.lists(pulses, min_size=0, max_size=10), signal_ok=st.booleans(), present=st.booleans())
    def rc_changes(self, channels: list[int], signal_ok: bool, present: bool) -> None:
        self.h.world.rc = (tuple(channels), signal_ok) if present else None

    @rule(channels=st.lists(pulses, min_size=0, max_size=10))
    def gcs_overrides_rc(self, channels: list[int]) -> None:
        self.h.vehicle.rc_override(tuple(channels), self.h.now_us)

    @rule(sensor=st.sampled_from(["imu", "gps", "baro", "pitot", "freeze_imu"]), on=st.booleans())
    def sensor_drops_out(self, sensor: str, on: bool) -> None:
        setattr(self.h.world, sensor, on if sensor != "freeze_imu" else not on)

    @rule(
        pressure_pa=st.one_of(
            st.sampled_from([0.0, -1.0, 256808.0, math.nan, math.inf]),  # 256 808 Pa: a BMP085 read of zeros
            st.floats(0.0, 2e5),
            st.floats(-200.0, 200.0).map(lambda dz: isa_pressure_pa(HOME[2] + 100.0 + dz)),  # a spike near the air's
        ),
        seconds=st.sampled_from([0.01, 0.05, 0.3, 1.0, 3.0]),
    )
    def baro_glitches(self, pressure_pa: float, seconds: float) -> None:
        world, est = self.h.world, self.h.vehicle.estimator
        refused = est.rejected_samples
        world.baro_glitch_pa = pressure_pa
        try:
            self._guarded(lambda: self.h.run(seconds))
        finally:
            world.baro_glitch_pa = None
        if world.baro and not PLAUSIBLE_PA[0] <= pressure_pa <= PLAUSIBLE_PA[1]:
            assert est.rejected_samples > refused, f"{pressure_pa} Pa was taken"

    @invariant()
    def altitude_estimate_stays_near_the_world(self) -> None:
        v = self.h.vehicle
        if v.nav.home is not None:
            true_rel_m = HOME[2] + self.h.world.alt_m - v.nav.home.alt0_m
            assert abs(v.nav.alt_rel_m - true_rel_m) <= ALT_BOUND_M, (v.nav.alt_rel_m, true_rel_m)

    # --- home moves (DO_SET_HOME): one home, read by everyone -----------------------------------
    @rule(
        dn=offsets_m,
        de=offsets_m,
        dalt=st.floats(-60.0, 60.0),
        frame=st.sampled_from([Frame.GLOBAL, Frame.GLOBAL_INT, Frame.GLOBAL_RELATIVE_ALT_INT]),
    )
    def gcs_moves_home(self, dn: float, de: float, dalt: float, frame: int) -> None:
        v = self.h.vehicle
        if v.nav.home is None or v.mode == Mode.INITIALISING:
            return  # no home yet, or a daemon waiting for its sensors checks no fence
        lat, lon = self.h.latlon(dn, de)
        alt = dalt if frame == Frame.GLOBAL_RELATIVE_ALT_INT else v.nav.home.alt0_m + dalt
        fence_saw: list[LocalFrame | None] = []
        check = v.fence.update

        def watched(*args, **kwargs):  # the home each fence check is given
            fence_saw.append(inspect.signature(check).bind(*args, **kwargs).arguments["home"])
            return check(*args, **kwargs)

        v.fence.update = watched
        try:
            ok, text = v.set_home(lat, lon, alt, frame)
            assert ok, text
            self._guarded(lambda: self.h.run(0.1))
        finally:
            del v.fence.update
        assert fence_saw and fence_saw[-1] == v.nav.home  # the fence's circle is about the new home
        self.home_agrees_everywhere()

    @invariant()
    def home_agrees_everywhere(self) -> None:
        """HOME_POSITION, what a restart restores and mission item 0 are the vehicle's home; RTL
        (no rally points here) goes to it."""
        v = self.h.vehicle
        home = v.nav.home
        if home is None:
            return
        sent = STREAM_BY_NAME["HOME_POSITION"].build(self.h.daemon.adapter.core, self.h.now_us)
        assert (sent.latitude, sent.longitude) == (int(home.lat0_deg * 1e7), int(home.lon0_deg * 1e7))
        assert sent.altitude == int(home.alt0_m * 1000)
        state = v.flight_state(BootTime.now())
        assert state is None or (state.home_lat_deg, state.home_lon_deg, state.home_alt_m) == (
            home.lat0_deg,
            home.lon0_deg,
            home.alt0_m,
        )
        if len(v.mission):
            assert (v.mission.items[0].lat_e7, v.mission.items[0].lon_e7) == (
                round(home.lat0_deg * 1e7),
                round(home.lon0_deg * 1e7),
            )
        if v.mode == Mode.RTL:
            assert v.rtl_target_ne == (0.0, 0.0)
            if v.follower is not None:
                path, (on, oe) = v.follower.path, v.path_offset_ne
                assert math.hypot(path.cn + on, path.ce + oe) < 1e-6  # orbiting home

    # --- fence and battery: rules, and the spies their invariants read -------------------------
    @rule(
        half_m=st.floats(30.0, 3000.0),
        north_m=offsets_m,
        kind=st.sampled_from([FenceCmd.POLYGON_INCLUSION, FenceCmd.POLYGON_EXCLUSION, FenceCmd.CIRCLE_INCLUSION]),
        hostile=st.booleans(),
    )
    def gcs_uploads_a_fence(self, half_m: float, north_m: float, kind: int, hostile: bool) -> None:
        v = self.h.vehicle
        corners = [(half_m, -half_m), (half_m, half_m), (-half_m, half_m), (-half_m, -half_m)]
        if kind == FenceCmd.CIRCLE_INCLUSION:
            corners = corners[:1]
        items = []
        for seq, (n, e) in enumerate(corners):
            lat, lon = self.h.latlon(north_m + n, e)
            count = 4.0 if kind != FenceCmd.CIRCLE_INCLUSION else half_m
            items.append(
                MissionItem(seq, kind, Frame.GLOBAL_INT, count, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7))
            )
        if hostile:
            items = items[:-1] if len(items) > 1 else [MissionItem(0, kind, Frame.GLOBAL_INT, math.nan)]
        before = v.fence_items()
        try:
            v.load_fence(items)
        except MissionError as err:
            assert str(err) and v.fence_items() == before

    @rule(on=st.booleans(), action=st.sampled_from([0, 1, 6, 8]), kinds=st.integers(0, 15))
    def gcs_enables_the_fence(self, on: bool, action: int, kinds: int) -> None:
        v = self.h.vehicle
        v.params.update({"FENCE_ACTION": action, "FENCE_TYPE": kinds})
        ok, text = v.enable_fence(on)
        assert ok and v.fence.enabled == on, text

    @precondition(lambda self: self.h.vehicle.fence.enabled)
    @rule(
        mode=st.sampled_from([Mode.AUTO, Mode.LOITER, Mode.CIRCLE, Mode.GUIDED, Mode.FBWA, Mode.MANUAL]),
        out_m=st.floats(4000.0, 8000.0),
    )
    def gcs_changes_mode_outside_the_fence(self, mode: Mode, out_m: float) -> None:
        """Carried beyond every fence drawn here, the breach acted on, then a ground station's mode."""
        self.h.world.north_m += out_m
        self._guarded(lambda: self.h.run(0.4))
        self.h.vehicle.set_mode(mode)

    @rule(dn=offsets_m, de=offsets_m)
    def the_aircraft_is_carried_off(self, dn: float, de: float) -> None:
        """A gust, or a position fix that jumps: the aircraft is elsewhere, perhaps outside."""
        self.h.world.north_m += dn
        self.h.world.east_m += de

    @rule(
        volts=st.one_of(st.floats(9.0, 12.6), st.sampled_from([0.0, math.nan, 100.0])),
        amps=st.floats(0.0, 40.0),
        present=st.booleans(),
    )
    def battery_level(self, volts: float, amps: float, present: bool) -> None:
        self.h.world.battery = (volts, amps) if present else None

    @rule(low=st.floats(0.0, 12.0), critical=st.floats(0.0, 12.0), low_act=st.integers(0, 2), crt_act=st.integers(0, 2))
    def gcs_sets_battery_failsafes(self, low: float, critical: float, low_act: int, crt_act: int) -> None:
        p = self.h.vehicle.params
        values = {"BATT_MONITOR": 4, "BATT_LOW_VOLT": low, "BATT_CRT_VOLT": critical, "BATT_LOW_TIMER": 1.0}
        values |= {"BATT_FS_LOW_ACT": low_act, "BATT_FS_CRT_ACT": crt_act}
        before = p.values()
        try:
            p.update(values)
        except ParamError as err:
            assert "must stay below" in str(err) and p.values() == before

    @rule(action=st.sampled_from([1, 2]))
    def the_battery_runs_flat(self, action: int) -> None:
        """Below a critical threshold whose action returns, for longer than BATT_LOW_TIMER."""
        p = self.h.vehicle.params
        p.update({"BATT_MONITOR": 4, "BATT_LOW_VOLT": 0.0, "BATT_LOW_TIMER": 1.0})
        p.update({"BATT_CRT_VOLT": 10.5, "BATT_FS_CRT_ACT": action})
        self.h.world.battery = (9.9, 20.0)
        self._guarded(lambda: self.h.run(1.5))

    def _watch(self) -> None:
        """Spy on the fence checks and the mode changes of the vehicle flown now (once per vehicle)."""
        v = self.h.vehicle
        if getattr(v, "watched_by_the_stateful_test", False):
            return
        v.watched_by_the_stateful_test = True
        self.fence_ignored: list[str] = []
        self.battery_undone: list[str] = []
        pilot = (ModeReason.RC_COMMAND, ModeReason.GCS_COMMAND)
        check_fence, enter = v._check_fence, v.modes._enter

        def checked(now_us: int) -> None:
            check_fence(now_us)
            f = v.fence
            if f.last_check_us != now_us or not (f.enabled and f.breached and v.armed):
                return
            wanted = fence.action_mode(int(v.params["FENCE_ACTION"]))
            pilot_flies = v.mode in STICK_MODES and v.modes.reason in pilot
            fence_lands = v.mode == Mode.AUTO and v.modes.reason in (
                ModeReason.FENCE_BREACHED,
                ModeReason.BATTERY_FAILSAFE,
            )  # a failsafe's landing sequence: returning already
            if wanted is not None and v.mode not in (wanted, Mode.RTL) and not pilot_flies and not fence_lands:
                self.fence_ignored.append(f"{v.mode.name} ({v.modes.reason.name}) outside the fence at {now_us}")

        def entered(new: Mode, old: Mode, text: str) -> None:
            m = v.modes
            # still returning: the failsafe's landing sequence (its land action, RTL_AUTOLAND), or
            # an RTL at the end of that mission
            battery_lands = (m.reason == ModeReason.BATTERY_FAILSAFE and new == Mode.AUTO) or new == Mode.RTL
            if m.previous_reason == ModeReason.BATTERY_FAILSAFE and m.reason not in pilot and not battery_lands:
                self.battery_undone.append(f"{old.name} -> {new.name} ({m.reason.name}: {text})")
            enter(new, old, text)

        v._check_fence = checked
        v.modes._enter = entered

    @invariant()
    def a_fence_breach_is_acted_on(self) -> None:
        self._watch()
        assert not self.fence_ignored, self.fence_ignored

    @invariant()
    def a_battery_failsafe_is_never_undone_by_another_row(self) -> None:
        self._watch()
        assert not self.battery_undone, self.battery_undone

    @rule(step_s=st.sampled_from([0.0, 3600.0, -120.0]), corrupt=st.none() | st.sampled_from(STATE_CORRUPTIONS))
    def daemon_restarts(self, step_s: float, corrupt: tuple[str, object] | None) -> None:
        """kill -9 and systemd's restart: the wall clock stepped by ``step_s`` in between, and
        one field of the state file sometimes made hostile."""
        old, path = self.h, self.folder / "state.json"
        path.unlink(missing_ok=True)
        old.daemon._save_state(old.now_us)
        assert old.daemon.io.drain(5.0)
        saved = json.loads(path.read_text()) if path.exists() else None
        if saved is not None and corrupt is not None:
            path.write_text(json.dumps(saved | dict([corrupt])))
        wall = time.time
        with mock.patch.object(time, "time", lambda: wall() + step_s):
            self.h = Harness(self.cfg, old.world, battery=True)
        old.close()
        self._guarded(lambda: self.h.run(1.0))
        resumed = [e for e in self.h.events if e.startswith("WDG: resumed")]
        if saved is None or corrupt is not None:
            assert not resumed, resumed
        elif self.h.vehicle.mode == Mode.INITIALISING:
            assert not resumed, resumed  # its sensors are not in (a dead IMU): it waits for them
        elif self.h.world.on_ground:
            assert not resumed, resumed  # a restart on the ground starts afresh (not flying)
        else:
            expected = f"WDG: resumed {'armed' if saved['armed'] else 'disarmed'} {Mode(saved['mode']).name}"
            assert resumed and resumed[0].startswith(expected), (expected, resumed)

    # --- takeoff and landing: commands, circuits, throws and parkings --------------------------
    @rule(alt=st.one_of(st.none(), floats))
    def gcs_commands_takeoff(self, alt: float | None) -> None:
        v = self.h.vehicle
        ok, text = v.takeoff(alt)
        assert not ok or v.mode in (Mode.TAKEOFF, Mode.INITIALISING), text  # or queued until initialised

    @rule(alt=st.one_of(st.none(), floats))
    def gcs_commands_go_around(self, alt: float | None) -> None:
        v = self.h.vehicle
        ok, text = v.go_around(alt)
        landing = v.flight_mode.current_landing() if v.modes.current is not None else None
        assert not ok or (landing is not None and landing.stage == Stage.ABORT), text

    @rule()
    def gcs_commands_the_landing_sequence(self) -> None:
        v = self.h.vehicle
        ok, text = v.start_landing_sequence("GCS", ModeReason.GCS_COMMAND)
        assert not ok or v.mode in (Mode.AUTO, Mode.INITIALISING), text  # or queued until initialised

    @rule(land_n=offsets_m, approach_m=st.floats(100.0, 1500.0), abort=floats, pitch=floats, autoland=st.integers(0, 2))
    def gcs_uploads_a_circuit(
        self, land_n: float, approach_m: float, abort: float, pitch: float, autoland: int
    ) -> None:
        """Takeoff, a waypoint, DO_LAND_START, the approach's waypoint and NAV_LAND (hostile
        parameters refused at upload, the old mission kept)."""
        v = self.h.vehicle
        before = v.mission
        land = replace(_wp(5, land_n, 0.0), command=Cmd.NAV_LAND, alt_m=0.0, param1=abort)
        circuit = [
            HOME_ITEM,
            MissionItem(1, Cmd.NAV_TAKEOFF, Frame.GLOBAL_RELATIVE_ALT_INT, param1=pitch, alt_m=40.0),
            _wp(2, 600.0, 0.0),
            MissionItem(3, Cmd.DO_LAND_START, Frame.MISSION),
            replace(_wp(4, land_n - approach_m, 0.0), alt_m=30.0),
            land,
        ]
        v.params.set("RTL_AUTOLAND", float(autoland))
        try:
            accepted = Mission.from_items(circuit)
        except MissionError:
            assert v.mission == before
            return
        v.load_mission(accepted)
        self._guarded(lambda: self.h.run(0.5))

    @rule(kind=st.sampled_from(["thrown", "bad", "parked"]))
    def the_world_is_thrown_or_parked(self, kind: str) -> None:
        w = self.h.world
        w.ground = True
        if kind == "parked":
            w.north_m, w.east_m, w.alt_m, w.on_ground, w.sliding = w.north_m, w.east_m, 0.0, True, False
        else:
            w.launch(pitch_deg=5.0 if kind == "thrown" else -40.0)
        self._guarded(lambda: self.h.run(1.0))
        self._throttle_idle_while_a_takeoff_waits_and_in_a_flare()

    def _throttle_idle_while_a_takeoff_waits_and_in_a_flare(self) -> None:
        """Checked after flying (a command changes the mode before the next control write)."""
        v = self.h.vehicle
        obj = v.modes.current
        pulses_us = self.h.null.servos.pulses_us
        if obj is None or pulses_us is None:
            return
        idle = v.servo_channels[2].max_us if v.servo_channels[2].reversed else v.servo_channels[2].min_us
        waiting = getattr(obj, "waiting_for_launch", False)
        landing = obj.current_landing()
        if waiting or (landing is not None and landing.stage == Stage.FINAL):
            assert pulses_us[2] == idle, f"throttle {pulses_us[2]} {'waiting' if waiting else 'in the flare'}"

    @invariant()
    def a_landing_only_moves_on(self) -> None:
        v = self.h.vehicle
        obj = v.modes.current
        landing = obj.current_landing() if obj is not None else None
        seen = getattr(self, "landing_stages", {})
        self.landing_stages = seen
        if landing is not None:
            last = seen.get(id(landing), Stage.NORMAL)
            assert landing.stage >= last, f"landing stage {landing.stage.name} after {last.name}"
            seen[id(landing)] = landing.stage

    # --- invariants of the whole vehicle -----------------------------------------------------
    @invariant()
    def nothing_was_contained(self) -> None:
        v = self.h.vehicle
        assert v.faults_total == 0, dict(v.fault_counts)

    @invariant()
    def mode_is_valid(self) -> None:
        assert isinstance(self.h.vehicle.mode, Mode)

    def _servos_are_finite_within_limits_and_throttle_idle_when_disarmed(self) -> None:
        """Checked after flying (a parameter set changes the limits of the next write)."""
        v = self.h.vehicle
        pulses_us = self.h.null.servos.pulses_us
        assert pulses_us is not None
        for ch, pulse in zip(v.servo_channels, pulses_us, strict=True):
            assert math.isfinite(pulse) and ch.min_us <= pulse <= ch.max_us
        if not v.armed:
            throttle = v.servo_channels[2]
            assert pulses_us[2] == (throttle.max_us if throttle.reversed else throttle.min_us)


VehicleUnderFire.TestCase.settings = settings(
    max_examples=100,
    stateful_step_count=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
test_vehicle_under_random_hostile_sequences = VehicleUnderFire.TestCase
