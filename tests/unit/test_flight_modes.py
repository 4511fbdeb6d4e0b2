"""The flight modes as objects: what each allows, and FBWB, CRUISE and TAKEOFF flown."""

from __future__ import annotations

import math

from autopilot.vehicle import Mode
from autopilot.vehicle.modes import MODE_CLASSES, POSITION_MODES, STICK_MODES
from tests.fakes import Harness, World

NO_SWITCH = {"params": {"set": {"FLTMODE_CH": 0}}}
CENTRED = (1500, 1500, 1500, 1500, 1500, 1500, 1500, 1500)


def sticks(roll: int = 1500, pitch: int = 1500, throttle: int = 1500) -> tuple[tuple[int, ...], bool]:
    return (roll, pitch, throttle, 1500, 1500, 1500, 1500, 1500), True


def flying_in(mode: Mode, world: World | None = None, cfg: dict | None = None) -> Harness:
    h = Harness(cfg or NO_SWITCH, world or World(alt_m=100.0, rc=sticks()))
    h.run(3.0)
    ok, text = h.vehicle.set_mode(mode)
    assert ok, text
    return h


def test_mode_numbers_are_arduplanes_and_each_mode_says_what_it_allows():
    numbers = {c.number: c for c in MODE_CLASSES}
    assert (Mode.FBWB, Mode.CRUISE, Mode.TAKEOFF) == (6, 7, 13)
    assert set(numbers) == set(Mode) - {Mode.INITIALISING}
    assert STICK_MODES == {Mode.MANUAL, Mode.STABILIZE, Mode.FBWA, Mode.FBWB, Mode.CRUISE}
    assert POSITION_MODES == {Mode.CIRCLE, Mode.AUTO, Mode.RTL, Mode.LOITER, Mode.GUIDED, Mode.TAKEOFF}
    assert numbers[Mode.MANUAL].kind == "manual" and numbers[Mode.FBWA].kind == "attitude"
    assert numbers[Mode.FBWB].kind == "tecs" and numbers[Mode.CRUISE].kind == "tecs"


def test_fbwb_holds_the_altitude_with_the_stick_centred_and_climbs_with_it_pulled():
    h = flying_in(Mode.FBWB)
    start = h.world.alt_m
    h.run(10.0)
    assert abs(h.world.alt_m - start) < 3.0
    h.world.rc = sticks(pitch=1100)  # pulled full back: climb at FBWB_CLIMB_RATE
    h.run(10.0)
    assert h.world.alt_m > start + 12.0
    h.world.rc = sticks()
    held = h.world.alt_m
    h.run(10.0)
    assert abs(h.world.alt_m - held) < 5.0


def test_fbwb_throttle_stick_sets_the_airspeed_and_roll_stick_banks():
    h = flying_in(Mode.FBWB)
    h.world.rc = sticks(throttle=1900, roll=1900)
    h.run(2.0)
    v = h.vehicle
    assert v.demands.airspeed_mps == v.params["ARSPD_MAX"]
    assert math.degrees(v.demands.roll_rad) == v.params["NAV_BANK_MAX"]
    h.run(8.0)
    assert h.world.airspeed_mps > 20.0 and math.degrees(h.world.bank_rad) > 12.0


def test_cruise_locks_the_course_with_the_roll_stick_centred_and_a_new_one_after_a_turn():
    h = flying_in(Mode.CRUISE)  # entered turning round home: the course of the moment is locked
    h.run(1.0)
    first = h.world.heading_rad
    h.run(15.0)
    assert abs(math.remainder(h.world.heading_rad - first, math.tau)) < math.radians(5)
    assert abs(h.world.bank_rad) < math.radians(5)
    h.world.rc = sticks(roll=1900)
    h.run(3.0)
    h.world.rc = sticks()
    h.run(1.5)
    locked = h.world.heading_rad
    assert abs(math.remainder(locked - first, math.tau)) > math.radians(20)
    h.run(20.0)
    assert abs(math.remainder(h.world.heading_rad - locked, math.tau)) < math.radians(8)
    assert abs(h.world.bank_rad) < math.radians(5)


def test_takeoff_entered_in_flight_low_climbs_to_tkoff_alt_and_orbits():
    h = flying_in(Mode.TAKEOFF, World(alt_m=20.0))  # home is taken there: 0 m above home
    v = h.vehicle
    assert v.demands.alt_rel_m == v.params["TKOFF_ALT"]
    h.run(40.0)
    assert abs(h.world.alt_m - 20.0 - v.params["TKOFF_ALT"]) < 5.0
    assert v.mode == Mode.TAKEOFF and v.follower is not None and v.follower.path.__class__.__name__ == "Circle"
