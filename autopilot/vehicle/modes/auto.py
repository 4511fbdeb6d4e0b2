"""AUTO (10): the mission (``mission_runner``) when there is one; without one the configured
scenario path (at its origin), else an orbit of home. The runner turns items into legs; this
mode turns legs into the path to follow and the altitude to hold, hands DO_SET_HOME to the
vehicle, asks for RTL at the mission's end, and reports each waypoint reached. A scenario
path flown to its end becomes LOITER there. A NAV_TAKEOFF leg is a takeoff
(``vehicle.takeoff``) to the item's altitude at a pitch of at least its param1; done, the
item is reached and the walk goes on from where the aircraft is (no cross-track to the
next leg, as ArduPlane clears it). A NAV_LAND leg is a landing (``vehicle.landing``) from the
previous waypoint (or from here). A go-around (MAV_CMD_DO_GO_AROUND, LAND_ABORT_THR) in a
mission with a DO_GO_AROUND item jumps to the nearest one at once, the planned abort sequence
("Landing abort sequence start", ArduPlane's ``trigger_land_abort``); without one the landing
climbs out (``Stage.ABORT``) and, the climb done, the mission goes on at the nearest
DO_LAND_START, else at the NAV item before the landing. The current NAV item's DO items run
each cycle (``MissionRunner.run_dos``) through ``mission_commands.run_do``; a NAV_DELAY leg
waits with the throttle shut. Left and entered again, the mission resumes rewound by its
DO_SET_RESUME_REPEAT_DIST (``MissionRunner.rewind``)."""

from __future__ import annotations

import math

from autopilot.guidance.common import GuidanceOutput
from autopilot.guidance.paths import Circle, Path, path_from_spec
from autopilot.mission import NAV_COMMANDS, Cmd, MissionItem, alt_above_home
from autopilot.vehicle import rc
from autopilot.vehicle.landing import (
    ABORT_THROTTLE_STICK,
    DEFAULT_ABORT_ALT_M,
    DEFAULT_ABORT_PITCH_DEG,
    Landing,
    Stage,
)
from autopilot.vehicle.mission_commands import run_do
from autopilot.vehicle.mission_runner import Flight, Leg
from autopilot.vehicle.modes.base import FlightMode, Mode, ModeReason, Severity
from autopilot.vehicle.takeoff import Takeoff

PATH_END_CAPTURE_M = 50.0  # the scenario path is done when its end is this near
MIN_APPROACH_M = 30.0  # an approach shorter than this starts where the aircraft is


class AutoMode(FlightMode):
    number = Mode.AUTO
    needs_position = True
    autonomous = True
    path_done = False
    takeoff: Takeoff | None = None
    takeoff_leg: Leg | None = None
    landing: Landing | None = None
    landing_leg: Leg | None = None
    last_takeoff: tuple[float, float] | None = None  # (altitude above home, pitch deg) flown last
    paused_at: tuple[float, float] | None = None  # DO_PAUSE_CONTINUE: loitering here, the mission held

    def enter(self, old: Mode) -> None:
        self.path_done = False
        self.takeoff = self.takeoff_leg = self.landing = self.landing_leg = self.paused_at = None
        if self.v.nav.home is not None:
            self.v.missions.rewind(self.v.here_ne(), self.item_ne)  # DO_SET_RESUME_REPEAT_DIST

    def exit(self, new: Mode) -> None:
        self.takeoff = self.takeoff_leg = self.landing = self.landing_leg = self.paused_at = None
        if self.v.nav.home is not None:
            self.v.missions.left_at(self.v.here_ne())

    def pause(self, on: bool) -> tuple[bool, str]:
        """DO_PAUSE_CONTINUE: loiter where the aircraft is, at its altitude, the mission held
        at its item; continue flies the item again. Not during a takeoff or a landing."""
        v = self.v
        if on:
            if self.taking_off or self.landing is not None:
                return False, "pause: taking off or landing"
            if self.paused_at is None:
                self.paused_at = v.here_ne()
                v.demands.alt_rel_m = v.nav.alt_rel_m
                v.drop_path()
            return True, "mission paused"
        if self.paused_at is not None:
            self.paused_at = None
            v.drop_path()
        return True, "mission continues"

    @property
    def control(self) -> str:
        flare = self.landing is not None and self.landing.attitude_control
        return "attitude" if self.waiting_for_launch or flare else "tecs"

    def current_landing(self) -> Landing | None:
        return self.landing

    @property
    def taking_off(self) -> bool:
        return self.takeoff is not None

    def go_around(self, alt_rel_m: float | None) -> tuple[bool, str]:
        v, landing = self.v, self.landing
        if landing is None:
            return False, "not landing"
        if landing.stage != Stage.ABORT and v.is_flying():
            seq = v.missions.landing_start(v.here_ne(), self.item_ne, Cmd.DO_GO_AROUND)
            if seq is not None:
                self.landing = self.landing_leg = None
                v.demands.throttle = v.demands.pitch_min_rad = None
                v.missions.set_current(seq)
                v.drop_path()
                v.say(Severity.INFO, "Landing abort sequence start")
                return True, "abort sequence"
        return landing.go_around(alt_rel_m)

    def start_landing_sequence(self, text: str, reason: ModeReason) -> tuple[bool, str]:
        """AUTO from the nearest DO_LAND_START ("Landing sequence start"); a landing flown
        already goes on."""
        v = self.v
        current = v.modes.current
        if current is not None and current.current_landing() is not None:
            return True, "already landing"
        seq = v.missions.landing_start(v.here_ne(), self.item_ne) if v.nav.home is not None else None
        if seq is None:
            v.say(Severity.WARNING, "Unable to start landing sequence")
            return False, "no landing sequence (DO_LAND_START)"
        v.missions.set_current(seq)
        ok, why = v.set_mode(Mode.AUTO, text, reason)
        if ok:
            v.drop_path()
            v.say(Severity.INFO, "Landing sequence start")
        return ok, why

    def _fly_landing(self, now_us: int, dt: float) -> None:
        v, landing = self.v, self.landing
        assert landing is not None
        ch = v.rc.channels(now_us)
        if (
            v.params["LAND_ABORT_THR"]
            and ch is not None
            and landing.stage != Stage.ABORT
            and rc.stick_value(ch, v.params, "THROTTLE") > ABORT_THROTTLE_STICK
        ):
            self.go_around(None)
            if self.landing is None:
                return  # the abort sequence flies from the next cycle
        landing.update(now_us, dt)
        if landing.aborted:
            self.landing = self.landing_leg = None
            runner = v.missions
            resume = runner.landing_start(v.here_ne(), self.item_ne)
            if resume is None:
                resume = runner.previous_nav_index()
            runner.set_current(resume if resume is not None else 1)
            v.drop_path()

    @property
    def waiting_for_launch(self) -> bool:
        return self.takeoff is not None and not self.takeoff.launched

    def update(self, now_us: int, dt: float) -> None:
        v = self.v
        if self.takeoff is not None and v.missions.leg is not self.takeoff_leg:
            self.takeoff = self.takeoff_leg = None  # the leg was dropped (a new mission, a jump)
        if self.landing is not None and v.missions.leg is not self.landing_leg:
            self.landing = self.landing_leg = None
        if self.landing is not None:
            self._fly_landing(now_us, dt)
            return
        if self.takeoff is None:
            leg = v.missions.leg
            if leg is not None and leg.kind == "delay":
                self._delay(now_us)
                return
            v.fly_path(now_us, dt)  # may walk onto a NAV_TAKEOFF (it flies from this cycle on) or a NAV_LAND
            while v.missions.notices:
                v.say(Severity.WARNING, v.missions.notices.popleft())
            if self.paused_at is not None:
                return
            self._run_dos(now_us)
            if self.takeoff is None:
                return
        takeoff = self.takeoff
        takeoff.update(now_us, dt)
        if takeoff.failed:
            self.takeoff = self.takeoff_leg = None
            v.missions.set_current(1)  # as ArduPlane's mission.reset()
            v.drop_path()
        elif takeoff.done:
            self.takeoff = self.takeoff_leg = None
            d = v.demands
            d.pitch_min_rad, d.throttle = None, None
            v.missions.item_done()
            v.drop_path()

    def _delay(self, now_us: int) -> None:
        """NAV_DELAY: on the ground, disarmed, wings level and the throttle shut until it ends."""
        v = self.v
        d = v.demands
        d.roll_rad, d.throttle = 0.0, 0.0
        if v.missions.delay_done(now_us, v.armed):
            v.drop_path()

    def _run_dos(self, now_us: int) -> None:
        v = self.v
        runner = v.missions
        if not runner.active or runner.nav_index is None or v.nav.home is None:
            return
        target = runner.mission.items[runner.nav_index]
        distance = math.dist(v.here_ne(), self.item_ne(target)) if target.has_position else None
        runner.run_dos(now_us, distance, self._execute)

    def _execute(self, item: MissionItem) -> None:
        """One DO item; one the vehicle cannot run is skipped, said as ArduPlane says it."""
        why = run_do(self.v, item)
        if why is not None:
            self.v.say(Severity.WARNING, f"Skipping invalid cmd #{item.seq}: {why}")

    def flight(self) -> Flight:
        v = self.v
        return Flight(v.here_ne(), v.nav.alt_rel_m, v.nav.course_rad, v.nav.ground_speed_mps, v.armed)

    # --- the path ---------------------------------------------------------------------------
    def path(self) -> Path | None:
        v = self.v
        home = v.nav.home
        assert home is not None
        if self.takeoff is not None:
            return self.takeoff.path
        if self.landing is not None:
            return self.landing.path
        if self.paused_at is not None:
            return Circle(*self.paused_at, v.params["LOITER_RAD"], True)
        if v.missions.active:
            return self._mission_path()
        if v.path_spec is not None:
            origin = v.path_origin or (home.lat0_deg, home.lon0_deg)
            v.path_offset_ne = home.to_ned(origin[0], origin[1], home.alt0_m)[:2]
            return path_from_spec(v.path_spec)
        return Circle(*v.home_ne, v.params["LOITER_RAD"], True)

    def _mission_path(self) -> Path | None:
        v, p = self.v, self.v.params
        leg = v.missions.next_leg(
            self.flight(), self.item_ne, p["WP_RADIUS"], p["LOITER_RAD"], self._execute, self.item_alt_rel
        )
        if leg.kind == "delay":
            return None  # update waits it out
        if leg.kind == "rtl":
            v.modes.request(Mode.RTL, leg.reason, v.position_ok, ModeReason.MISSION_END)
            return None
        if leg.kind == "home" and leg.item is not None:
            self._execute(leg.item)
            return None  # the next cycle walks on in the moved frame
        if leg.kind == "takeoff" and leg.item is not None and leg.alt_rel_m is not None:
            self.takeoff, self.takeoff_leg = Takeoff(v, leg.alt_rel_m, leg.item.param1), leg
            self.last_takeoff = (leg.alt_rel_m, leg.item.param1)
            v.demands.alt_rel_m = leg.alt_rel_m
            return None  # the takeoff flies (update): wings level until it holds a course
        if leg.kind == "land" and leg.item is not None and leg.alt_rel_m is not None:
            self.landing, self.landing_leg = self._landing(leg.item, leg.alt_rel_m), leg
            return self.landing.path
        if leg.alt_rel_m is not None:
            v.demands.alt_rel_m = leg.alt_rel_m
        return leg.path

    def _landing(self, item: MissionItem, land_alt_m: float) -> Landing:
        v = self.v
        land_ne = self.item_ne(item)
        prev = v.missions.previous_nav()
        start_ne, start_alt = v.here_ne(), v.nav.alt_rel_m
        if prev is not None and math.dist(self.item_ne(prev), land_ne) >= MIN_APPROACH_M:
            start_ne, start_alt = self.item_ne(prev), self.item_alt_rel(prev)
        if math.dist(start_ne, land_ne) < MIN_APPROACH_M:  # over the land point: approach on the course flown
            course = v.nav.course_rad
            start_ne = (land_ne[0] - MIN_APPROACH_M * math.cos(course), land_ne[1] - MIN_APPROACH_M * math.sin(course))
        takeoff_alt, takeoff_pitch = self.last_takeoff or (DEFAULT_ABORT_ALT_M, DEFAULT_ABORT_PITCH_DEG)
        abort_alt = item.param1 if item.param1 > 0.0 else takeoff_alt
        return Landing(v, land_ne, land_alt_m, start_ne, start_alt, abort_alt, takeoff_pitch or DEFAULT_ABORT_PITCH_DEG)

    def item_ne(self, item: MissionItem) -> tuple[float, float]:
        home = self.v.nav.home
        assert home is not None
        n, e, _ = home.to_ned(item.lat_deg, item.lon_deg, home.alt0_m)
        return n, e

    def item_alt_rel(self, item: MissionItem) -> float:
        home = self.v.nav.home
        assert home is not None
        return alt_above_home(item.frame, item.alt_m, home.alt0_m)

    # --- the flight along it ----------------------------------------------------------------
    def progress(self, out: GuidanceOutput, now_us: int) -> None:
        v = self.v
        follower = v.follower
        assert follower is not None
        if self.paused_at is not None:
            return
        if v.missions.active:
            leg = v.missions.leg
            alt_before = leg.alt_rel_m if leg is not None else None
            following = v.missions.next_nav_item()
            next_ne = self.item_ne(following) if following is not None else None
            if v.missions.progress(out.reference_t, out.track_error_m, now_us, self.flight(), next_ne):
                v.reset_follower()
            elif leg is not None and leg.alt_rel_m is not None and leg.alt_rel_m != alt_before:
                v.demands.alt_rel_m = leg.alt_rel_m  # a waypoint of the run was reached: the next one's
            return
        path = follower.path
        if not self.path_done and path.at_end(out.reference_t):
            p = path.at(out.reference_t)
            on, oe = v.path_offset_ne
            if math.dist((v.nav.north_m - on, v.nav.east_m - oe), (p.north_m, p.east_m)) < PATH_END_CAPTURE_M:
                self.path_done = True
                v.set_mode(Mode.LOITER, "path end", ModeReason.MISSION_END)

    def shown_target(self) -> tuple[float, float] | None:
        runner = self.v.missions
        if runner.active and runner.index < len(runner):
            item = runner.mission.items[runner.index]
            if item.command in NAV_COMMANDS and item.command != Cmd.NAV_RETURN_TO_LAUNCH:
                return self.item_ne(item)
        return None

    def home_moved(self, dn: float, de: float, dd: float) -> None:
        if self.v.missions.active:
            self.v.drop_path()  # rebuilt on the new home
        else:
            super().home_moved(dn, de, dd)
