"""ArduPlane's mission commands in process: each uploaded, flown, and reported with
MISSION_ITEM_REACHED and MISSION_CURRENT, with the parameters ArduPlane reads; the NAV / DO /
CONDITION order of AP_Mission (DO items run once their NAV item starts, a CONDITION holds the
DO items after it, a DO the vehicle cannot run is skipped and said)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, Result
from autopilot.vehicle import Mode
from tests.fakes import HOME, Harness
from tests.unit.test_link_protocol import Gcs

M = mavlink
T = (1, 1)
LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}
REL = Frame.GLOBAL_RELATIVE_ALT_INT


def flying(seconds: float = 3.0) -> Harness:
    h = Harness({"path": LINE})
    h.run(seconds)
    return h


def at(h: Harness, seq: int, north_m: float, east_m: float, alt_m: float = 100.0, command: int = Cmd.NAV_WAYPOINT, **p):
    lat, lon = h.latlon(north_m, east_m)
    return MissionItem(seq, command, REL, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7), alt_m=alt_m, **p)


def do(seq: int, command: int, *params: float, x: int = 0) -> MissionItem:
    p = (*params, 0.0, 0.0, 0.0, 0.0)[:4]
    return MissionItem(seq, command, Frame.MISSION, *p, lat_e7=x)


def home_item() -> MissionItem:
    return MissionItem(
        0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, lat_e7=round(HOME[0] * 1e7), lon_e7=round(HOME[1] * 1e7), alt_m=HOME[2]
    )


def load(h: Harness, items: list[MissionItem]) -> None:
    h.vehicle.load_mission(Mission.from_items([home_item(), *items]))


def reached(h: Harness) -> list[int]:
    return list(h.vehicle.missions.history)


def here(h: Harness) -> tuple[float, float]:
    return h.world.north_m, h.world.east_m


# --- upload ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad,result",
    [
        (do(1, Cmd.DO_CHANGE_SPEED, 3.0, 15.0), Result.INVALID_PARAM1),  # speed type 3 is not a plane's
        (do(1, Cmd.DO_CHANGE_SPEED, 0.0, 15.0, 150.0), Result.INVALID_PARAM3),  # throttle over 100 %
        (do(1, Cmd.DO_SET_SERVO, 0.0, 1500.0), Result.INVALID_PARAM1),
        (do(1, Cmd.DO_SET_RELAY, 0.0, 5.0), Result.INVALID_PARAM2),
        (do(1, Cmd.DO_REPEAT_SERVO, 5.0, 1500.0, 0.0, 1.0), Result.INVALID_PARAM3),
        (do(1, Cmd.CONDITION_DELAY, -1.0), Result.INVALID_PARAM1),
        (do(1, Cmd.NAV_DELAY, -1.0), Result.INVALID_PARAM1),  # a time of day: no UTC clock
        (MissionItem(1, Cmd.NAV_CONTINUE_AND_CHANGE_ALT, REL, 3.0, alt_m=120.0), Result.INVALID_PARAM1),
        (do(1, Cmd.DO_FENCE_ENABLE, 4.0), Result.INVALID_PARAM1),
        (do(1, Cmd.DO_AUTOTUNE_ENABLE, 1.0), Result.UNSUPPORTED),  # no autotune
    ],
)
def test_a_parameter_arduplane_cannot_store_is_refused_at_upload(bad, result):
    with pytest.raises(MissionError) as err:
        Mission.from_items([home_item(), bad])
    assert err.value.result == result


def test_a_waypoints_acceptance_radius_and_pass_by_are_refused_past_255_m():
    h = Harness({"path": LINE})
    for field, result in (("param2", Result.INVALID_PARAM2), ("param3", Result.INVALID_PARAM3)):
        with pytest.raises(MissionError) as err:
            Mission.from_items([home_item(), at(h, 1, 500, 0, **{field: 300.0})])
        assert err.value.result == result


# --- NAV_WAYPOINT: acceptance radius p2, pass-by p3 --------------------------------------------
def _distance_when_reached(h: Harness, seq: int, point: tuple[float, float], seconds: float) -> float:
    assert h.run_until(lambda: seq in reached(h), seconds)
    return math.dist(here(h), point)


def test_a_waypoints_acceptance_radius_reaches_it_that_far_out():
    h = flying()
    n0 = h.world.north_m
    load(h, [at(h, 1, n0 + 600, 0, param2=150.0), at(h, 2, n0 + 600, 1500)])
    d = _distance_when_reached(h, 1, (n0 + 600, 0.0), 80)
    assert 120.0 <= d <= 155.0


def test_a_waypoints_pass_by_flies_past_it_before_it_is_reached():
    h = flying()
    h.world.east_m = 0.0
    n0 = h.world.north_m
    load(h, [at(h, 1, n0 + 500, 0, param3=120.0), at(h, 2, n0 + 500, 1500)])
    assert h.run_until(lambda: 1 in reached(h), 90)
    assert h.world.north_m >= n0 + 500 + 100.0  # on past the waypoint, along the leg
    assert h.run_until(lambda: 2 in reached(h), 200)


# --- loiters: direction, "here", heading exit ----------------------------------------------------
def _turn_sense(h: Harness, seconds: float) -> float:
    """The summed course change over ``seconds`` (positive clockwise)."""
    total, last = 0.0, h.vehicle.nav.course_rad
    for _ in range(int(seconds / 0.5)):
        h.run(0.5)
        c = h.vehicle.nav.course_rad
        total += (c - last + math.pi) % math.tau - math.pi
        last = c
    return total


@pytest.mark.parametrize("radius,sense", [(80.0, 1.0), (-80.0, -1.0)])
def test_a_loiters_radius_sign_is_its_direction(radius, sense):
    h = flying()
    load(h, [at(h, 1, h.world.north_m + 300, 0, command=Cmd.NAV_LOITER_UNLIM, param3=radius)])
    h.run(40.0)
    assert _turn_sense(h, 30.0) * sense > math.pi


def test_a_loiter_at_zero_zero_circles_where_the_aircraft_was_and_at_its_altitude():
    h = flying(seconds=20.0)
    start, alt = here(h), h.vehicle.nav.alt_rel_m
    item = MissionItem(1, Cmd.NAV_LOITER_UNLIM, REL, 0.0, 0.0, 80.0, 0.0, 0, 0, 0.0)
    load(h, [item])
    h.run(90.0)
    leg = h.vehicle.missions.leg
    assert leg is not None and leg.centre_ne is not None
    assert math.dist(leg.centre_ne, start) < 20.0
    assert leg.alt_rel_m == pytest.approx(alt, abs=3.0)
    assert math.dist(here(h), leg.centre_ne) < 130.0


def test_loiter_time_with_the_heading_exit_leaves_toward_the_next_waypoint():
    h = flying()
    n0 = h.world.north_m
    nxt = (n0 + 300, 2000.0)
    load(h, [at(h, 1, n0 + 300, 0, command=Cmd.NAV_LOITER_TIME, param1=5.0, param3=80.0, param4=1.0), at(h, 2, *nxt)])
    assert h.run_until(lambda: 1 in reached(h), 150)
    bearing = math.atan2(nxt[1] - h.world.east_m, nxt[0] - h.world.north_m)
    error = (bearing - h.vehicle.nav.course_rad + math.pi) % math.tau - math.pi
    assert abs(error) < math.radians(20.0)
    assert h.run_until(lambda: 2 in reached(h), 200)


def test_loiter_to_alt_circles_until_the_altitude_then_goes_on():
    h = flying()
    n0 = h.world.north_m
    load(
        h,
        [
            at(h, 1, n0 + 300, 0, 140.0, command=Cmd.NAV_LOITER_TO_ALT, param2=-80.0),
            at(h, 2, n0 + 300, 1500, 140.0),
        ],
    )
    h.run(20.0)
    assert 1 not in reached(h)
    assert h.run_until(lambda: 1 in reached(h), 300)
    assert h.vehicle.nav.alt_rel_m == pytest.approx(140.0, abs=6.0)


def test_loiter_to_alt_at_the_altitude_already_is_done_on_its_circle_not_on_the_way_there():
    """A landing pattern's loiter down to 40 m, its altitude held already 800 m out: as
    ArduPlane's, the item waits for the aircraft on its circle before the altitude counts."""
    h = flying()
    n0 = h.world.north_m
    centre = (n0 + 900.0, 0.0)
    load(
        h,
        [
            at(h, 1, *centre, 100.0, command=Cmd.NAV_LOITER_TO_ALT, param2=80.0),
            at(h, 2, n0 + 900, 1500, 100.0),
        ],
    )
    assert h.run_until(lambda: 1 in reached(h), 200)
    assert math.dist(here(h), centre) <= 80.0 + 35.0


def test_continue_and_change_alt_keeps_the_course_until_the_climb_is_done():
    h = flying()
    course = h.vehicle.nav.course_rad
    load(h, [_alt(1, 130.0), at(h, 2, 4000, 3000)])
    h.run(10.0)
    assert abs((h.vehicle.nav.course_rad - course + math.pi) % math.tau - math.pi) < math.radians(10.0)
    assert h.run_until(lambda: 1 in reached(h), 200)
    assert h.vehicle.nav.alt_rel_m >= 130.0


def _alt(seq: int, alt_m: float) -> MissionItem:
    return MissionItem(seq, Cmd.NAV_CONTINUE_AND_CHANGE_ALT, REL, 1.0, alt_m=alt_m)


# --- NAV_DELAY (only disarmed, as Plane) ---------------------------------------------------------
def test_nav_delay_is_passed_at_once_in_flight():
    h = flying()
    load(h, [do(1, Cmd.NAV_DELAY, 30.0), at(h, 2, h.world.north_m + 800, 0)])
    h.run(0.5)
    assert 1 in reached(h) and h.vehicle.missions.index == 2


# --- the DO list and the CONDITION gates -----------------------------------------------------------
def test_do_items_after_a_waypoint_run_once_it_is_reached_as_the_next_nav_item_starts():
    h = flying()
    n0 = h.world.north_m
    load(h, [at(h, 1, n0 + 800, 0), do(2, Cmd.DO_CHANGE_SPEED, 0.0, 14.0), at(h, 3, n0 + 800, 1500)])
    h.run(1.0)
    assert h.vehicle.airspeed_target != 14.0 and reached(h) == []
    assert h.run_until(lambda: 1 in reached(h), 100)
    h.run(0.1)
    assert h.vehicle.airspeed_target == 14.0 and reached(h) == [1, 2]
    assert h.run_until(lambda: 3 in reached(h), 300)
    assert reached(h) == [1, 2, 3]


def test_condition_delay_holds_the_do_items_after_it():
    h = flying()
    n0 = h.world.north_m
    load(
        h,
        [
            do(1, Cmd.CONDITION_DELAY, 10.0),
            do(2, Cmd.DO_CHANGE_SPEED, 0.0, 14.0),
            at(h, 3, n0 + 3000, 0),
        ],
    )
    h.run(8.0)
    assert h.vehicle.airspeed_target != 14.0 and 2 not in reached(h)
    h.run(3.0)
    assert h.vehicle.airspeed_target == 14.0 and reached(h) == [1, 2]


def test_condition_distance_holds_the_do_items_until_the_target_is_that_near():
    h = flying()
    n0 = h.world.north_m
    load(
        h,
        [
            do(1, Cmd.CONDITION_DISTANCE, 300.0),
            do(2, Cmd.DO_CHANGE_SPEED, 0.0, 14.0),
            at(h, 3, n0 + 900, 0),
            at(h, 4, n0 + 900, 1500),
        ],
    )
    assert h.run_until(lambda: h.vehicle.airspeed_target == 14.0, 120)
    assert 250.0 <= math.dist(here(h), (n0 + 900, 0.0)) <= 305.0
    assert reached(h) == [1, 2]


def test_do_items_a_condition_still_holds_are_skipped_when_the_next_nav_item_loads():
    h = flying()
    n0 = h.world.north_m
    load(
        h,
        [
            do(1, Cmd.CONDITION_DELAY, 600.0),
            do(2, Cmd.DO_CHANGE_SPEED, 0.0, 14.0),
            at(h, 3, n0 + 400, 0),
            at(h, 4, n0 + 400, 1500),
        ],
    )
    assert h.run_until(lambda: 3 in reached(h), 120)
    h.run(1.0)
    assert 2 not in reached(h) and h.vehicle.airspeed_target != 14.0


def test_a_do_the_vehicle_cannot_run_is_skipped_and_said():
    h = flying()
    load(h, [do(1, Cmd.DO_CHANGE_SPEED, 0.0, 40.0), at(h, 2, h.world.north_m + 900, 0)])
    h.run(0.5)
    assert any(t.startswith("Skipping invalid cmd #1") for t in h.events)
    assert h.vehicle.airspeed_target != 40.0 and h.vehicle.missions.do_index == 2


# --- DO_CHANGE_SPEED's three parameters --------------------------------------------------------------
def test_change_speed_airspeed_groundspeed_throttle_and_default():
    h = flying()
    v = h.vehicle
    trim = v.params["TRIM_ARSPD"]
    load(
        h,
        [
            do(1, Cmd.DO_CHANGE_SPEED, 0.0, 15.0),
            do(2, Cmd.DO_CHANGE_SPEED, 1.0, 12.0),
            do(3, Cmd.DO_CHANGE_SPEED, 0.0, -1.0, 55.0),
            at(h, 4, h.world.north_m + 5000, 0),
        ],
    )
    h.run(0.5)
    assert v.airspeed_target == 15.0 and v.min_groundspeed_mps == 12.0
    assert v.params["TRIM_THR"] == pytest.approx(0.55)
    load(h, [do(1, Cmd.DO_CHANGE_SPEED, 0.0, -2.0), at(h, 2, h.world.north_m + 5000, 0)])
    h.run(0.5)
    assert v.airspeed_target == trim


def test_a_minimum_ground_speed_raises_the_airspeed_demand_into_a_headwind():
    h = flying()
    v = h.vehicle
    load(h, [do(1, Cmd.DO_CHANGE_SPEED, 1.0, v.nav.ground_speed_mps + 4.0), at(h, 2, h.world.north_m + 5000, 0)])
    h.run(1.0)
    assert v.demands.airspeed_mps >= v.airspeed_target + 2.0


# --- jumps to tags, markers, the fence ----------------------------------------------------------------
def test_do_jump_tag_jumps_to_its_tag_its_repeat_count():
    h = flying()
    n0 = h.world.north_m
    load(
        h,
        [
            do(1, Cmd.JUMP_TAG, 7.0),
            at(h, 2, n0 + 400, 0),
            at(h, 3, n0 + 400, 400),
            do(4, Cmd.DO_JUMP_TAG, 7.0, 1.0),
            at(h, 5, n0 + 800, 400),
        ],
    )
    assert h.run_until(lambda: 5 in reached(h), 400)
    assert reached(h) == [1, 2, 3, 1, 2, 3, 5]


def test_do_fence_enable_switches_the_fence():
    h = flying()
    assert not h.vehicle.fence.enabled
    load(h, [do(1, Cmd.DO_FENCE_ENABLE, 1.0), at(h, 2, h.world.north_m + 900, 0)])
    h.run(0.5)
    assert h.vehicle.fence.enabled and h.vehicle.params["FENCE_ENABLE"] == 1.0


# --- through the link: upload, MISSION_ITEM_REACHED and MISSION_CURRENT in order -------------------
def _upload(g: Gcs, items: list[MissionItem]) -> object:
    g.send(M.MAVLink_mission_count_message(*T, len(items), 0))
    for _ in items:
        req = g.peer.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"), 2.0)
        assert req is not None
        if req.get_type() == "MISSION_ACK":
            return req
        it = items[req.seq]
        g.send(
            M.MAVLink_mission_item_int_message(
                *T, it.seq, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3, it.param4,
                it.lat_e7, it.lon_e7, it.alt_m, 0,
            )
        )  # fmt: skip
    return g.expect("MISSION_ACK", 2.0)


def test_a_mixed_mission_reports_every_item_reached_in_the_order_it_ran(tmp_path):
    g = Gcs(tmp_path)
    try:
        h = g.h
        n0 = h.world.north_m
        items = [
            home_item(),
            at(h, 1, n0 + 500, 0, param2=60.0),
            do(2, Cmd.CONDITION_DISTANCE, 200.0),
            do(3, Cmd.DO_CHANGE_SPEED, 0.0, 15.0),
            at(h, 4, n0 + 500, 600, command=Cmd.NAV_LOITER_TIME, param1=3.0, param3=80.0),
            do(5, Cmd.CONDITION_DELAY, 1.0),
            do(6, Cmd.DO_LAND_START),
            at(h, 7, n0 + 1200, 600),
            do(8, Cmd.NAV_RETURN_TO_LAUNCH),
        ]
        assert _upload(g, items).type == M.MAV_MISSION_ACCEPTED
        got: list[int] = []
        currents: list[int] = []
        for _ in range(400):
            h.run(1.0)
            got += [m.seq for m in g.station.take("MISSION_ITEM_REACHED")]
            currents += [m.seq for m in g.station.take("MISSION_CURRENT")]
            if h.vehicle.mode == Mode.RTL:
                break
        assert got == [1, 2, 3, 4, 5, 6, 7, 8]  # each NAV item's DO items as it starts, past their gates; the RTL
        assert [s for s in dict.fromkeys(currents) if s in (1, 4, 7)] == [1, 4, 7]
        assert h.vehicle.airspeed_target == 15.0
    finally:
        g.close()


# --- DO_GO_AROUND: the planned abort sequence ----------------------------------------------------------
def test_a_go_around_jumps_at_once_to_the_missions_do_go_around_before_its_do_land_start():
    """ArduPlane's trigger_land_abort: a mission item DO_GO_AROUND (accepted at upload) is where
    the abort sequence starts; the go-around flies it at once, not the landing's own climb."""
    from autopilot.vehicle.landing import Stage
    from tests.unit.test_landing import in_the_air, landing_of, run_to_stage
    from tests.unit.test_vehicle import wp

    h = in_the_air()
    v = h.vehicle
    items = [
        home_item(),
        MissionItem(1, Cmd.DO_LAND_START, Frame.MISSION),
        wp(h, 2, -900.0, 0.0, 30.0),
        wp(h, 3, 0.0, 0.0, 0.0, Cmd.NAV_LAND, param1=40.0),
        MissionItem(4, Cmd.DO_GO_AROUND, Frame.MISSION),
        wp(h, 5, 800.0, 0.0, 50.0),  # the planned climb-out, on past the strip
    ]
    v.load_mission(Mission.from_items(items))
    run_to_stage(h, Stage.APPROACH, 200.0)
    assert v.go_around(None) == (True, "abort sequence")
    assert landing_of(h) is None and v.missions.index == 4 and "Landing abort sequence start" in h.events
    h.run(0.5)
    assert v.missions.index == 5 and landing_of(h) is None and v.demands.alt_rel_m == pytest.approx(50.0)
    assert v.go_around(None) == (False, "not landing")


# --- servo and relay items on the board's outputs -------------------------------------------------------
def test_do_set_servo_and_do_set_relay_act_on_the_board():
    h = flying()
    load(
        h,
        [
            do(1, Cmd.DO_SET_SERVO, 6.0, 1900.0),
            do(2, Cmd.DO_SET_RELAY, 1.0, 1.0),
            at(h, 3, h.world.north_m + 3000, 0),
        ],
    )
    h.run(0.5)
    assert h.null.servos.pulses_us is not None and h.null.servos.pulses_us[5] == 1900.0
    assert h.null.relays.states[1] is True
    assert reached(h) == [1, 2]


def test_do_repeat_servo_and_relay_toggle_their_count_at_half_the_period():
    h = flying()
    load(
        h,
        [
            do(1, Cmd.DO_REPEAT_SERVO, 5.0, 2000.0, 3.0, 2.0),
            do(2, Cmd.DO_REPEAT_RELAY, 0.0, 2.0, 1.0),
            at(h, 3, h.world.north_m + 3000, 0),
        ],
    )
    seen = []
    for _ in range(80):
        h.run(0.1)
        seen.append(h.null.servos.pulses_us[4])
    highs = sum(1 for a, b in zip(seen, seen[1:], strict=False) if b == 2000.0 and a != 2000.0) + (seen[0] == 2000.0)
    assert highs == 3 and seen[-1] == 1500.0
    assert h.null.relays.changes == [(0, True), (0, False), (0, True), (0, False)]


@pytest.mark.parametrize(
    "item,why",
    [
        (do(1, Cmd.DO_SET_SERVO, 2.0, 1900.0), "flies the aircraft"),
        (do(1, Cmd.DO_SET_SERVO, 12.0, 1900.0), "no servo output 12"),
        (do(1, Cmd.DO_SET_RELAY, 9.0, 1.0), "no relay 9"),
    ],
)
def test_a_servo_or_relay_the_board_lacks_is_skipped(item, why):
    h = flying()
    load(h, [item, at(h, 2, h.world.north_m + 3000, 0)])
    h.run(0.5)
    assert any(t.startswith("Skipping invalid cmd #1") and why in t for t in h.events)


def test_nav_delay_waits_its_seconds_on_the_ground_disarmed():
    from tests.fakes import World
    from tests.unit.test_takeoff import SETTLE_S

    h = Harness({"path": LINE, "vehicle": {"auto_arm": False}}, World(on_ground=True))
    h.run(SETTLE_S)
    assert not h.vehicle.armed and h.vehicle.mode == Mode.AUTO
    load(h, [do(1, Cmd.NAV_DELAY, 5.0), at(h, 2, 800, 0)])
    h.run(3.0)
    assert 1 not in reached(h) and h.vehicle.missions.index == 1
    h.run(3.0)
    assert 1 in reached(h) and h.vehicle.missions.index == 2


def test_a_waypoint_is_reached_at_its_finish_line_not_where_the_laws_reference_point_is():
    """ArduPlane's test: the aircraft itself past the line through the waypoint square to the
    leg. A reference point already at the leg's end while the aircraft, turning round at a
    reversal, is still 200 m short of that line reaches nothing."""
    from autopilot.vehicle.mission_runner import Flight, MissionRunner

    h = flying()
    wp = at(h, 1, 500.0, 0.0)
    runner = MissionRunner()
    runner.load(Mission.from_items([home_item(), wp, at(h, 2, 500.0, 800.0)]))

    def item_ne(it: MissionItem) -> tuple[float, float]:
        n, e, _ = h.vehicle.nav.home.to_ned(it.lat_deg, it.lon_deg, h.vehicle.nav.home.alt0_m)
        return n, e

    def flight(n: float, e: float) -> Flight:
        return Flight((n, e), 100.0, 0.0, 17.0, True)

    leg = runner.next_leg(flight(0.0, 0.0), item_ne, 120.0, 120.0, lambda it: None, lambda it: 100.0)
    assert leg.seqs == [1, 2]
    mark = leg.marks[0]
    assert not runner.progress(mark, 0.0, 0, flight(300.0, 150.0), None)  # the reference there, not the aircraft
    assert list(runner.history) == []
    p = leg.path.at(mark)
    assert not runner.progress(mark, 0.0, 0, flight(p.north_m - 200.0 * math.cos(p.tangent_rad), 0.0), None)
    ahead = (p.north_m + 2.0 * math.cos(p.tangent_rad), p.east_m + 2.0 * math.sin(p.tangent_rad) + 60.0)
    runner.progress(mark, 0.0, 0, flight(*ahead), None)  # past the line, 60 m aside: reached
    assert list(runner.history) == [1]


# --- DO_SET_RESUME_REPEAT_DIST: a resumed mission rewinds along the route flown ----------------------
def _leave_and_resume(h: Harness, north_m: float) -> tuple[float, float]:
    """Fly AUTO past ``north_m``, loiter a while, come back to AUTO; where AUTO was left."""
    assert h.run_until(lambda: h.world.north_m >= north_m, 120)
    left = h.vehicle.here_ne()
    assert h.vehicle.set_mode(Mode.LOITER)[0]
    h.run(20.0)
    assert h.vehicle.set_mode(Mode.AUTO)[0]
    return left


def test_a_resume_repeat_distance_rewinds_the_mission_that_far_back_along_the_route():
    """As AP_Mission's: resumed, the mission goes back 150 m along the legs flown from where
    AUTO was left (here on the leg after waypoint 1), flies to that point, reports waypoint 1
    there, and flies the rest of the leg again."""
    h = flying()
    n0 = h.world.north_m
    h.world.east_m = 0.0
    load(
        h,
        [
            at(h, 1, n0 + 300, 0),
            do(2, Cmd.DO_SET_RESUME_REPEAT_DIST, 150.0),
            at(h, 3, n0 + 1500, 0),
            at(h, 4, n0 + 1500, 1500),
        ],
    )
    left = _leave_and_resume(h, n0 + 700)
    runner = h.vehicle.missions
    assert runner.resume is not None and runner.resume[0] == 1 and h.vehicle.missions.index == 1
    point = runner.resume[1]
    assert math.dist(point, (left[0] - 150.0, left[1])) < 3.0  # 150 m back along the leg, on it
    assert h.run_until(lambda: list(runner.history).count(1) == 2, 120)
    assert math.dist(here(h), point) < 30.0  # reached there: at the rewound point, not at waypoint 1
    assert runner.index == 3 and runner.resume is None


def test_a_rewind_longer_than_the_legs_remembered_resumes_at_the_oldest_waypoint_passed():
    h = flying()
    n0 = h.world.north_m
    h.world.east_m = 0.0
    load(h, [do(1, Cmd.DO_SET_RESUME_REPEAT_DIST, 5000.0), at(h, 2, n0 + 300, 0), at(h, 3, n0 + 1500, 0)])
    _leave_and_resume(h, n0 + 700)
    runner = h.vehicle.missions
    assert runner.resume is not None and runner.resume[0] == 2
    assert math.dist(runner.resume[1], (n0 + 300, 0.0)) < 1.0


def test_without_a_repeat_distance_a_resumed_mission_flies_on_to_its_current_waypoint():
    h = flying()
    n0 = h.world.north_m
    h.world.east_m = 0.0
    load(h, [at(h, 1, n0 + 300, 0), at(h, 2, n0 + 1500, 0)])
    _leave_and_resume(h, n0 + 700)
    assert h.vehicle.missions.resume is None and h.vehicle.missions.index == 2


def test_loiter_to_an_altitude_the_aircraft_cannot_reach_ends_stuck_and_goes_on():
    """THR_MAX at 0.65, about what level flight at ARSPD_MIN takes: no climb to 400 m. As
    ArduPlane's, every 3 turns the height gained is checked; under 5 m the item ends ("Loiter
    to alt was stuck") and the mission goes on."""
    h = flying()
    v = h.vehicle
    v.params.set("TRIM_THR", 0.5)
    v.params.set("THR_MAX", 0.65)
    n0 = h.world.north_m
    load(
        h,
        [
            at(h, 1, n0 + 300, 0, 400.0, command=Cmd.NAV_LOITER_TO_ALT, param2=80.0),
            at(h, 2, n0 + 300, 1500, 100.0),
        ],
    )
    assert h.run_until(lambda: 1 in reached(h), 600)
    assert v.nav.alt_rel_m < 390.0 and v.missions.index == 2
    assert any(e.startswith("Loiter to alt was stuck at") for e in h.events)
