"""Home and the mission as a ground station sees them: DO_SET_HOME moving home everywhere at
once, one uploader at a time, a re-upload keeping the current item, altitudes converted from
their frames, and what NAV_CONTROLLER_OUTPUT and MISSION_CURRENT report. In process, on the
null board, through the loopback ground station where the link is what is tested."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.estimation.estimator import Estimator
from autopilot.estimation.geodesy import LocalFrame
from autopilot.estimation.gps_checks import SETTLE_S
from autopilot.link.loopback import GroundStation
from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem
from autopilot.vehicle import Mode, all_params
from hal.contracts import GnssSample
from tests.fakes import HOME, Harness, World

M = mavlink
T = (1, 1)
LINE = {"type": "line", "bearing_deg": 0.0, "length_m": 20000.0}


def flying(seconds: float = 3.0, **kw) -> Harness:
    h = Harness({"path": LINE}, **kw)
    h.run(seconds)
    return h


def item(h: Harness, seq: int, north_m: float, east_m: float, alt_m: float = 100.0, frame: int = 6) -> MissionItem:
    lat, lon = h.latlon(north_m, east_m)
    return MissionItem(seq, Cmd.NAV_WAYPOINT, frame, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7), alt_m=alt_m)


def home_item() -> MissionItem:
    return MissionItem(0, Cmd.NAV_WAYPOINT, Frame.GLOBAL_INT, lat_e7=round(HOME[0] * 1e7), lon_e7=round(HOME[1] * 1e7))


def lla_of(h: Harness, north_m: float, east_m: float) -> tuple[float, float]:
    home = h.vehicle.nav.home
    assert home is not None
    lat, lon, _ = home.to_lla(north_m, east_m, 0.0)
    return lat, lon


def metres_between(a: tuple[float, float], b: tuple[float, float]) -> float:
    n, e, _ = LocalFrame(a[0], a[1], 0.0).to_ned(b[0], b[1], 0.0)
    return math.hypot(n, e)


def orbit_centre(h: Harness) -> tuple[float, float]:
    follower = h.vehicle.follower
    assert follower is not None
    path, (on, oe) = follower.path, h.vehicle.path_offset_ne
    return lla_of(h, path.cn + on, path.ce + oe)


# --- item 8: DO_SET_HOME moves home everywhere at once -------------------------------------------
def test_do_set_home_moves_home_position_the_altitude_above_home_and_the_fence_circle(gcs):
    v = gcs.v
    v.params.set("FENCE_TYPE", 2.0)  # the circle around home
    v.params.set("FENCE_ACTION", 0.0)  # report only: the aircraft keeps orbiting where it is
    v.params.set("FENCE_ENABLE", 1.0)
    gcs.h.run(1.0)
    assert not v.fence.breached
    alt_before, new_alt = v.nav.alt_rel_m, v.nav.home.alt0_m + 40.0
    lat, lon = gcs.h.latlon(2000.0, 0.0)
    ack = gcs.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, new_alt)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    sent = gcs.expect("HOME_POSITION", 0.5)  # unasked: home changed
    home = v.nav.home
    assert (sent.latitude, sent.longitude) == (int(home.lat0_deg * 1e7), int(home.lon0_deg * 1e7))
    assert metres_between((lat, lon), (home.lat0_deg, home.lon0_deg)) < 0.5  # COMMAND_LONG: float32
    assert sent.altitude == pytest.approx(new_alt * 1000, abs=1) and home.alt0_m == pytest.approx(new_alt)
    assert v.nav.alt_rel_m == pytest.approx(alt_before - 40.0, abs=1.0)
    gcs.h.run(1.0)
    assert v.fence.breached  # 2 km from the new home, outside its 300 m circle
    assert v.mission.items == () or v.mission.items[0].lat_e7 == round(lat * 1e7)


def test_an_rtl_in_progress_turns_to_orbit_the_new_home_at_the_rtl_altitude_above_it():
    h = flying()
    v = h.vehicle
    v.set_mode(Mode.RTL)
    h.run(1.0)
    assert metres_between(orbit_centre(h), HOME[:2]) < 1.0
    new_home = h.latlon(-1500.0, 800.0)
    ok, _ = v.set_home(*new_home, v.nav.home.alt0_m + 25.0)
    assert ok
    h.run(0.1)
    assert metres_between(orbit_centre(h), new_home) < 1.0
    assert v.rtl_target_ne == (0.0, 0.0)
    assert v.demands.alt_rel_m == v.params["ALT_HOLD_RTL"]


def test_moving_home_keeps_the_aircraft_where_it_is_on_the_estimator():
    h = flying(truth=False)
    v = h.vehicle
    before = (v.nav.lat_deg, v.nav.lon_deg, v.nav.alt_msl_m, v.nav.alt_rel_m)
    assert v.set_home(*h.latlon(900.0, -300.0), v.nav.home.alt0_m - 30.0)[0]
    h.run(0.02)
    assert metres_between(before[:2], (v.nav.lat_deg, v.nav.lon_deg)) < 2.0
    assert v.nav.alt_msl_m == pytest.approx(before[2], abs=1.0)
    assert v.nav.alt_rel_m == pytest.approx(before[3] + 30.0, abs=1.0)  # 30 m higher above the lower home


def test_set_home_with_param1_one_takes_the_current_position(gcs):
    gcs.h.run(2.0)
    ack = gcs.command(M.MAV_CMD_DO_SET_HOME, 1)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    home, nav = gcs.v.nav.home, gcs.v.nav
    assert metres_between((home.lat0_deg, home.lon0_deg), (nav.lat_deg, nav.lon_deg)) < 50.0  # it flew on since
    assert gcs.v.nav.alt_rel_m == pytest.approx(0.0, abs=1.0)


def test_the_mission_item_zero_write_sets_home_in_its_frame(gcs):
    lat, lon = gcs.h.latlon(300.0, 300.0)
    old_alt = gcs.v.nav.home.alt0_m
    gcs.send(
        M.MAVLink_mission_item_int_message(
            *T,
            0,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            16,
            0,
            1,
            0,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            10.0,
            0,
        )
    )
    assert gcs.expect("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert gcs.v.nav.home.alt0_m == pytest.approx(old_alt + 10.0)
    assert gcs.expect("HOME_POSITION", 0.5).altitude == pytest.approx((old_alt + 10.0) * 1000, abs=1)


def test_a_home_too_far_away_is_refused_and_home_kept():
    h = flying()
    before = h.vehicle.nav.home
    ok, text = h.vehicle.set_home(HOME[0] + 1.0, HOME[1], HOME[2])
    assert not ok and "km away" in text and h.vehicle.nav.home == before


# --- item 10: one ground station uploads a mission type at a time --------------------------------
def _count(station: GroundStation, n: int, kind: int = 0) -> None:
    station.send(M.MAVLink_mission_count_message(*T, n, kind))


def _item(station: GroundStation, h: Harness, seq: int, north_m: float) -> None:
    lat, lon = h.latlon(north_m, 0.0)
    station.send(
        M.MAVLink_mission_item_int_message(
            *T, seq, Frame.GLOBAL_RELATIVE_ALT_INT, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 100.0, 0
        )
    )


def _acks(station: GroundStation) -> list[int]:
    return [m.type for m in station.take("MISSION_ACK")]


@pytest.mark.parametrize("same_channel", [False, True], ids=["two-links", "one-link"])
def test_a_second_ground_station_is_denied_while_the_first_uploads(gcs, same_channel):
    h, a = gcs.h, gcs.station
    if same_channel:  # a second codec speaking on the first one's link, as two GCS behind one UDP port
        b = GroundStation(a.transport, system_id=254, component_id=190)
    else:
        b = GroundStation.attach(h.daemon.adapter, "second-gcs", system_id=254, component_id=190)
    _count(a, 3)
    h.run(0.05)
    _item(a, h, 0, 0.0)
    h.run(0.05)
    _count(b, 2)  # B wants to upload its own mission half-way through A's
    h.run(0.05)
    _item(b, h, 1, 9000.0)  # and sends an item
    h.run(0.05)
    _item(a, h, 1, 1000.0)
    h.run(0.05)
    _item(a, h, 2, 2000.0)
    h.run(0.1)
    got_b = _acks(b) if not same_channel else []
    got_a = _acks(a)
    if same_channel:  # one link: the acks come back on it, addressed to each sender
        everything = got_a
        assert everything.count(M.MAV_MISSION_DENIED) == 2 and M.MAV_MISSION_ACCEPTED in everything
    else:
        assert got_b == [M.MAV_MISSION_DENIED, M.MAV_MISSION_DENIED]
        assert got_a == [M.MAV_MISSION_ACCEPTED]
    mission = gcs.v.mission
    assert len(mission) == 3
    north = [LocalFrame(*HOME).to_ned(it.lat_deg, it.lon_deg, HOME[2])[0] for it in mission.items[1:]]
    assert north == pytest.approx([1000.0, 2000.0], abs=1.0)  # A's mission, none of B's


def test_the_second_ground_station_uploads_once_the_first_has_finished(gcs):
    h = gcs.h
    b = GroundStation.attach(h.daemon.adapter, "second-gcs", system_id=254, component_id=190)
    assert gcs.upload(0, [(0, 16, 0, *HOME[:2], 0.0), (6, 16, 0, *h.latlon(500.0, 0.0), 80.0)]).type == 0
    _count(b, 2)
    h.run(0.05)
    _item(b, h, 0, 0.0)
    h.run(0.05)
    _item(b, h, 1, 700.0)
    h.run(0.1)
    assert _acks(b) == [M.MAV_MISSION_ACCEPTED]


# --- item 11: a re-upload keeps the current item ---------------------------------------------------
def test_uploading_the_same_mission_again_in_auto_keeps_the_current_waypoint(gcs):
    h = gcs.h
    items = [(0, 16, 0, *HOME[:2], 0.0)] + [(6, 16, 0, *h.latlon(400.0 * k, 0.0), 100.0) for k in range(1, 5)]
    h.world.north_m, h.world.east_m, h.world.heading_rad = -100.0, 0.0, 0.0
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    assert h.run_until(lambda: gcs.v.mission_current == 2, 60.0)
    follower = gcs.v.follower
    gcs.station.take("MISSION_CURRENT")
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    h.run(1.5)
    assert gcs.v.mission_current == 2 and gcs.v.follower is follower
    assert {m.seq for m in gcs.station.take("MISSION_CURRENT")} == {2}


def test_a_changed_mission_keeps_the_current_index_while_it_exists():
    h = flying()
    v = h.vehicle
    v.load_mission(Mission.from_items([home_item()] + [item(h, k, 500.0 * k, 0.0) for k in range(1, 5)]))
    v.set_mission_current(3)
    v.load_mission(Mission.from_items([home_item()] + [item(h, k, 500.0 * k, 200.0) for k in range(1, 5)]))
    assert v.mission_current == 3
    v.load_mission(Mission.from_items([home_item(), item(h, 1, 300.0, 0.0)]))
    assert v.mission_current == 1  # item 3 is gone: from the start


# --- item 13: altitudes are converted from their frame where they enter -----------------------------
@pytest.mark.parametrize(
    ("frame", "alt", "above_home"),
    [(M.MAV_FRAME_GLOBAL, 50.0, 50.0), (M.MAV_FRAME_GLOBAL_INT, 60.0, 60.0), (3, 70.0, 70.0)],
    ids=["global", "global-int", "relative"],
)
def test_a_mission_waypoint_flies_at_its_altitude_above_home_whatever_its_frame(gcs, frame, alt, above_home):
    h = gcs.h
    if frame != 3:
        alt += gcs.v.nav.home.alt0_m  # AMSL: the waypoint 150.8 m AMSL with home at 100.8 m flies 50 m above it
    items = [(0, 16, 0, *HOME[:2], 0.0), (frame, 16, 0, *h.latlon(3000.0, 0.0), alt)]
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    h.run(1.0)
    assert gcs.v.demands.alt_rel_m == pytest.approx(above_home)
    assert gcs.v.mission.items[1].alt_m == pytest.approx(alt)  # stored as sent: a download gives back its frame


def test_an_amsl_waypoint_stays_where_it_is_when_home_moves_up():
    h = flying()
    v = h.vehicle
    home_alt = v.nav.home.alt0_m
    amsl = item(h, 1, 3000.0, 0.0, home_alt + 120.0, Frame.GLOBAL_INT)
    relative = item(h, 2, 6000.0, 0.0, 120.0, Frame.GLOBAL_RELATIVE_ALT_INT)
    v.load_mission(Mission.from_items([home_item(), amsl, relative]))
    h.run(0.5)
    assert v.demands.alt_rel_m == pytest.approx(120.0)
    assert v.set_home(HOME[0], HOME[1], home_alt + 20.0)[0]
    h.run(0.5)
    assert v.demands.alt_rel_m == pytest.approx(100.0)  # the same AMSL altitude, 20 m nearer the new home
    v.set_mission_current(2)
    h.run(0.5)
    assert v.demands.alt_rel_m == pytest.approx(120.0)  # relative: above the new home


def test_a_terrain_frame_is_refused_with_its_reason_everywhere(gcs):
    h = gcs.h
    before, home = gcs.v.mission, gcs.v.nav.home
    ack = gcs.upload(0, [(0, 16, 0, *HOME[:2], 0.0), (10, 16, 0, *h.latlon(500.0, 0.0), 50.0)])
    assert ack.type == M.MAV_MISSION_UNSUPPORTED_FRAME and gcs.v.mission == before
    assert any("no terrain data" in t for t in gcs.texts())
    lat, lon = h.latlon(500.0, 0.0)
    for command in (M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_SET_HOME):
        gcs.send(
            M.MAVLink_command_int_message(
                *T,
                M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
                command,
                0,
                0,
                -1,
                0,
                0,
                0,
                round(lat * 1e7),
                round(lon * 1e7),
                5,
            )
        )
        assert gcs.expect("COMMAND_ACK", command=command).result == M.MAV_RESULT_DENIED
        assert any("no terrain data" in t for t in gcs.texts())
    assert gcs.v.mode == Mode.AUTO and gcs.v.nav.home == home


def test_command_int_set_home_reads_a_relative_altitude_above_the_old_home(gcs):
    lat, lon = gcs.h.latlon(200.0, 0.0)
    old_alt = gcs.v.nav.home.alt0_m
    gcs.send(
        M.MAVLink_command_int_message(
            *T,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_SET_HOME,
            0,
            0,
            0,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            -15.0,
        )
    )
    assert gcs.expect("COMMAND_ACK", command=M.MAV_CMD_DO_SET_HOME).result == M.MAV_RESULT_ACCEPTED
    assert gcs.v.nav.home.alt0_m == pytest.approx(old_alt - 15.0)


# --- item 14: what NAV_CONTROLLER_OUTPUT and MISSION_CURRENT say ------------------------------------
def test_wp_dist_is_the_distance_to_the_active_waypoint(gcs):
    h = gcs.h
    h.world.north_m, h.world.east_m, h.world.heading_rad = 0.0, 0.0, 0.0
    items = [(0, 16, 0, *HOME[:2], 0.0), (6, 16, 0, *h.latlon(2500.0, 0.0), 100.0)]
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    h.run(2.0)
    out = gcs.station.take("NAV_CONTROLLER_OUTPUT")[-1]
    nav = gcs.v.nav
    assert out.wp_dist == pytest.approx(math.hypot(2500.0 - nav.north_m, nav.east_m), abs=15.0)
    gcs.v.set_mode(Mode.RTL)
    h.run(1.0)
    out = gcs.station.take("NAV_CONTROLLER_OUTPUT")[-1]
    assert out.wp_dist == pytest.approx(math.hypot(gcs.v.nav.north_m, gcs.v.nav.east_m), abs=15.0)


def test_mission_current_carries_the_total_and_the_mission_state(gcs):
    h = gcs.h
    last = gcs.expect("MISSION_CURRENT", 1.5)
    assert (last.total, last.mission_state) == (0xFFFF, M.MISSION_STATE_NO_MISSION)
    items = [(0, 16, 0, *HOME[:2], 0.0)] + [(6, 16, 0, *h.latlon(1000.0 * k, 0.0), 100.0) for k in (1, 2, 3)]
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    gcs.station.take("MISSION_CURRENT")  # each change is sent at once: wait for the flight's
    msg = gcs.expect("MISSION_CURRENT", 1.5, mission_state=M.MISSION_STATE_ACTIVE)
    assert (msg.seq, msg.total, msg.mission_mode) == (1, 3, 1)
    gcs.v.set_mode(Mode.LOITER)
    gcs.station.take("MISSION_CURRENT")
    msg = gcs.expect("MISSION_CURRENT", 1.5)
    assert (msg.mission_state, msg.mission_mode) == (M.MISSION_STATE_PAUSED, 2)


# --- item 12: home waits for a fix that passes the GPS checks ---------------------------------------
def test_a_poor_first_fix_never_becomes_home_and_pre_arm_names_why():
    h = Harness({"path": LINE, "vehicle": {"auto_arm": False}}, World(gps_sats=4, gps_h_acc_m=80.0))
    h.run(3.0)
    v = h.vehicle
    assert v.nav.home is None and v.mode == Mode.INITIALISING
    ok, text = v.arm()
    assert not ok and "4 satellites (need 6)" in text
    h.world.gps_sats = 12
    h.run(1.0)
    ok, text = v.arm()
    assert v.nav.home is None and not ok and "accuracy 80.0 m (need 5.0)" in text
    h.world.gps_h_acc_m = 1.2
    h.run(1.0)
    assert v.nav.home is not None and v.arm()[0]


def test_a_parked_fix_becomes_home_only_after_it_has_settled():
    est = Estimator(all_params())
    t, fixes = 0, 0
    while est.state.home is None and t < 30_000_000:
        sats = 4 if fixes == 8 else 9  # one poor fix two seconds in starts the settling again
        est.on_gnss(GnssSample(t, HOME[0], HOME[1], HOME[2], (0.0, 0.0, 0.0), 3, sats, h_acc_m=2.0))
        if t == 5_000_000:
            assert "settling (3 of 10 s)" in est.state.gps_problem
        t += 250_000
        fixes += 1
    assert est.state.home is not None and t - 250_000 == pytest.approx(2_250_000 + SETTLE_S * 1e6)
    assert est.state.gps_problem == ""


def test_a_do_set_home_mission_item_moves_home_and_the_mission_flies_on():
    h = flying()
    v = h.vehicle
    h.world.north_m, h.world.east_m, h.world.heading_rad = 0.0, 0.0, 0.0
    new_home = h.latlon(1200.0, 300.0)
    set_home = MissionItem(
        2,
        Cmd.DO_SET_HOME,
        Frame.GLOBAL_RELATIVE_ALT_INT,
        0.0,
        lat_e7=round(new_home[0] * 1e7),
        lon_e7=round(new_home[1] * 1e7),
        alt_m=-10.0,
    )
    old_alt = v.nav.home.alt0_m
    v.load_mission(Mission.from_items([home_item(), item(h, 1, 600.0, 0.0), set_home, item(h, 3, 2400.0, 0.0)]))
    assert h.run_until(lambda: v.mission_current == 3, 120.0)
    assert metres_between((v.nav.home.lat0_deg, v.nav.home.lon0_deg), new_home) < 0.1
    assert v.nav.home.alt0_m == pytest.approx(old_alt - 10.0)
    assert 2 in v.missions.history
    h.run(2.0)
    n, e, _ = v.nav.home.to_ned(*h.latlon(2400.0, 0.0), v.nav.home.alt0_m)
    assert v.telemetry.wp_dist_m == pytest.approx(math.hypot(n - v.nav.north_m, e - v.nav.east_m), abs=1.0)
    assert v.faults_total == 0


@pytest.mark.parametrize(
    ("param1", "lat_e7", "result"),
    [(2.0, 195_000_000, 6), (0.0, 0, 10), (1.0, 0, 0)],
    ids=["param1", "no-position", "here"],
)
def test_a_do_set_home_item_is_checked_where_it_enters(param1, lat_e7, result):
    it = MissionItem(1, Cmd.DO_SET_HOME, Frame.GLOBAL_INT, param1, lat_e7=lat_e7, lon_e7=0, alt_m=2000.0)
    try:
        Mission.from_items([home_item(), it])
        got = 0
    except MissionError as err:
        got = err.result
    assert got == result


@pytest.mark.parametrize("mission_type", [1, 2], ids=["fence", "rally"])
def test_a_fence_or_rally_item_in_a_terrain_frame_is_refused_with_its_reason(gcs, mission_type):
    command = 5001 if mission_type == 1 else 5100
    items = [(11, command, 4.0, *gcs.h.latlon(300.0 * k, 300.0 * (k % 2)), 50.0) for k in range(4)]
    ack = gcs.upload(mission_type, items)
    assert ack.type == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert any("no terrain data" in t for t in gcs.texts())


def test_a_loiter_keeps_its_orbit_and_its_altitude_when_home_moves():
    h = flying()
    v = h.vehicle
    v.set_mode(Mode.LOITER)
    h.run(1.0)
    centre, alt_amsl = orbit_centre(h), v.demands.alt_rel_m + v.nav.home.alt0_m
    assert v.set_home(*h.latlon(-700.0, 400.0), v.nav.home.alt0_m + 35.0)[0]
    h.run(0.5)
    assert metres_between(orbit_centre(h), centre) < 0.5
    assert v.demands.alt_rel_m + v.nav.home.alt0_m == pytest.approx(alt_amsl, abs=0.5)
