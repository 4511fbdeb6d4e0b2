"""Hypothesis drives random sequences of ground-station commands, hostile mission uploads,
parameter sets, RC changes, sensor dropouts and daemon restarts (the wall clock stepped in
between, the state file sometimes corrupt) against the vehicle on the null board.

Invariants after every step: no fault was contained (hostile input is refused where it
enters, never reaches a task), every cycle finishes (an alarm guards each step), servo
outputs are finite and within their limits, throttle sits at its minimum while disarmed,
and the mode is always a valid mode. A restart from a sound state file resumes armed as it was, in
its mode; one from a corrupt file starts afresh."""

from __future__ import annotations

import json
import math
import shutil
import signal
import tempfile
import time
from pathlib import Path
from unittest import mock

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem
from autopilot.params import ParamError
from autopilot.vehicle import Mode
from tests.fakes import HOME, Harness, World

LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}
STEP_WALL_LIMIT_S = 20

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
        self.h = Harness(self.cfg)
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

    @rule(step_s=st.sampled_from([0.0, 3600.0, -120.0]), corrupt=st.none() | st.sampled_from(STATE_CORRUPTIONS))
    def daemon_restarts(self, step_s: float, corrupt: tuple[str, object] | None) -> None:
        """kill -9 and systemd's restart: the wall clock stepped by ``step_s`` in between, and
        one field of the state file sometimes made hostile."""
        old, path = self.h, self.folder / "state.json"
        path.unlink(missing_ok=True)
        old.daemon._save_state(old.now_us)
        saved = json.loads(path.read_text()) if path.exists() else None
        if saved is not None and corrupt is not None:
            path.write_text(json.dumps(saved | dict([corrupt])))
        w = old.world
        world = World(north_m=w.north_m, east_m=w.east_m, alt_m=w.alt_m, heading_rad=w.heading_rad, rc=w.rc)
        wall = time.time
        with mock.patch.object(time, "time", lambda: wall() + step_s):
            self.h = Harness(self.cfg, world)
        old.close()
        self._guarded(lambda: self.h.run(1.0))
        resumed = [e for e in self.h.events if e.startswith("WDG: resumed")]
        if saved is None or corrupt is not None:
            assert not resumed, resumed
        else:
            expected = f"WDG: resumed {'armed' if saved['armed'] else 'disarmed'} {Mode(saved['mode']).name}"
            assert resumed and resumed[0].startswith(expected), (expected, resumed)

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
