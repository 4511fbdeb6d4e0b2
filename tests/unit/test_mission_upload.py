"""Uploads as a ground station sees them: every refused item named in one STATUSTEXT (in
MAVLink 2 chunks when long), the store's limit in a NO_SPACE refusal, a mission of 1000
items, and the progress of a flight: MISSION_CURRENT at each change and never past the last
item, MISSION_ITEM_REACHED for every waypoint in order. In process, through the loopback
ground station."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.statustext import FIELD_BYTES, MAX_BYTES, StatusTextIds, chunks
from autopilot.mission import MAX_ITEMS, Cmd, MissionError, MissionItem
from autopilot.vehicle.modes import Severity
from tests.fakes import HOME

M = mavlink
T = (1, 1)


def joined(messages) -> list[str]:
    """The texts the STATUSTEXTs carry, chunks joined by their id as a ground station joins them."""
    texts: list[str] = []
    parts: dict[int, list] = {}
    for m in messages:
        if m.id == 0:
            texts.append(m.text)
            continue
        parts.setdefault(m.id, []).append(m)
        if len(m.text.encode()) < FIELD_BYTES:  # the last chunk
            chunk = parts.pop(m.id)
            assert [c.chunk_seq for c in chunk] == list(range(len(chunk)))
            texts.append("".join(c.text for c in chunk))
    assert not parts, f"unfinished chunked texts: {parts}"
    return texts


# --- STATUSTEXT chunks ----------------------------------------------------------------------
def test_a_short_text_is_one_message_with_id_0():
    assert chunks("Mission: 3 items accepted", StatusTextIds()) == [(b"Mission: 3 items accepted", 0, 0)]


def test_a_long_text_is_cut_in_chunks_sharing_one_id_counted_from_0():
    ids = StatusTextIds()
    parts = chunks("x" * 120, ids)
    assert [(len(p), i, s) for p, i, s in parts] == [(50, 1, 0), (50, 1, 1), (20, 1, 2)]
    assert {i for _, i, _ in chunks("y" * 60, ids)} == {2}  # the next text, the next id


def test_a_text_of_an_exact_multiple_of_50_bytes_ends_with_an_empty_chunk():
    parts = chunks("z" * 100, StatusTextIds())
    assert [len(p) for p, _, _ in parts] == [50, 50, 0]


def test_a_very_long_text_is_bounded_and_marked_cut():
    parts = chunks("w" * 5000, StatusTextIds())
    data = b"".join(p for p, _, _ in parts)
    assert len(data) == MAX_BYTES and data.endswith(b"...")


def test_the_vehicles_long_message_reaches_the_ground_station_whole(gcs):
    text = "Fence breach: polygon 2 of 3, 140 m outside; RTL to the fence return point at 80 m"
    gcs.station.take("STATUSTEXT")
    gcs.v.say(Severity.WARNING, text)
    gcs.h.run(0.1)
    assert text in joined(gcs.station.take("STATUSTEXT"))
    assert gcs.v.event_log[-1][2] == text


# --- upload refusals ------------------------------------------------------------------------
def _mixed(h) -> list[tuple]:
    wp = [(6, 16, 0, *h.latlon(400.0 * k, 0.0), 100.0) for k in range(1, 9)]
    home = (0, 16, 0, *HOME[:2], 0.0)
    wp[2] = (6, 84, 0, *h.latlon(800.0, 0.0), 100.0)  # #3 VTOL_TAKEOFF
    wp[6] = (6, 85, 0, *h.latlon(1200.0, 0.0), 0.0)  # #7 VTOL_LAND
    wp[7] = (2, 3000, 3, 0.0, 0.0, 0.0)  # #8 DO_VTOL_TRANSITION
    return [home, *wp[:4], (2, 9999, 0, 0.0, 0.0, 0.0), *wp[4:]]  # #5 an unknown command


def test_an_upload_with_other_vehicles_commands_names_every_refused_item_in_one_text(gcs):
    before = gcs.v.mission
    gcs.station.take("STATUSTEXT")
    ack = gcs.upload(0, _mixed(gcs.h))
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    gcs.h.run(0.1)
    texts = [t for t in joined(gcs.station.take("STATUSTEXT")) if t.startswith("Mission refused")]
    named = "#3 cmd 84 (VTOL_TAKEOFF), #5 cmd 9999, #8 cmd 85 (VTOL_LAND), #9 cmd 3000 (DO_VTOL_TRANSITION)"
    assert texts == [f"Mission refused: {named}"]
    assert gcs.v.mission == before


def test_a_refusal_of_a_refused_parameter_names_its_reason_beside_the_unsupported_ones(gcs):
    h = gcs.h
    items = [(0, 16, 0, *HOME[:2], 0.0), (6, 84, 0, *h.latlon(400.0, 0.0), 100.0), (6, 18, 0, *h.latlon(800, 0), 100.0)]
    gcs.station.take("STATUSTEXT")
    assert gcs.upload(0, items).type == M.MAV_MISSION_UNSUPPORTED  # the first refused one's result
    gcs.h.run(0.1)
    text = next(t for t in joined(gcs.station.take("STATUSTEXT")) if t.startswith("Mission refused"))
    assert text == "Mission refused: #1 cmd 84 (VTOL_TAKEOFF), #2 turns 0.0 outside 1..255"


def test_a_mission_over_the_store_is_no_space_and_says_the_limit(gcs):
    gcs.station.take("STATUSTEXT")
    gcs.send(M.MAVLink_mission_count_message(*T, MAX_ITEMS + 1, 0))
    assert gcs.expect("MISSION_ACK", 1.0).type == M.MAV_MISSION_NO_SPACE
    gcs.h.run(0.1)
    assert f"Mission refused: {MAX_ITEMS + 1} items exceed the store of {MAX_ITEMS}" in joined(
        gcs.station.take("STATUSTEXT")
    )


def test_a_1000_item_mission_is_held(gcs):
    h = gcs.h
    items = [(0, 16, 0, *HOME[:2], 0.0)] + [
        (6, 16, 0, *h.latlon(300.0 * (k // 30), 300.0 * (k % 30)), 100.0) for k in range(1, 1000)
    ]
    assert MAX_ITEMS >= 1000
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    assert len(gcs.v.mission) == 1000


# --- progress -------------------------------------------------------------------------------
def test_a_zigzag_of_40_m_legs_reports_every_item_current_and_reached_in_order(gcs):
    h = gcs.h
    h.world.north_m, h.world.east_m, h.world.heading_rad = -150.0, 0.0, 0.0
    legs = [(40.0 * k, 30.0 * (k % 2)) for k in range(1, 7)]  # six waypoints, 40 m north, 30 m across
    items = [(0, 16, 0, *HOME[:2], 0.0)] + [(6, 16, 0, *h.latlon(n, e), 100.0) for n, e in legs]
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    current: list[int] = []
    reached: list[int] = []
    for _ in range(600):  # 60 s
        h.run(0.1)
        for m in gcs.station.pump():
            if m.get_type() == "MISSION_CURRENT":
                current.append(m.seq)
            elif m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
        if reached[-1:] == [6]:
            break
    h.run(2.0)  # on to the end of the mission
    current += [m.seq for m in gcs.station.pump() if m.get_type() == "MISSION_CURRENT"]
    assert reached == [1, 2, 3, 4, 5, 6]
    assert set(current) >= {1, 2, 3, 4, 5, 6}
    assert max(current) == 6  # never past the last item
    assert current == sorted(current)


def test_a_waypoint_with_an_unset_yaw_as_qgc_sends_it_is_accepted_and_other_nans_refused():
    nan = float("nan")
    MissionItem(1, Cmd.NAV_WAYPOINT, 6, 0.0, 0.0, 0.0, nan, 473900000, 85400000, 100.0).validate(3)
    with pytest.raises(MissionError, match="param3 is not finite"):
        MissionItem(1, Cmd.NAV_WAYPOINT, 6, 0.0, 0.0, nan, 0.0, 473900000, 85400000, 100.0).validate(3)
    with pytest.raises(MissionError, match="param4 is not finite"):
        MissionItem(1, Cmd.NAV_LOITER_UNLIM, 6, 0.0, 0.0, 0.0, nan, 473900000, 85400000, 100.0).validate(3)


def test_a_hundred_waypoints_reached_in_one_step_are_all_reported_in_order(gcs):
    """Waypoints on one spot are reached together, in one navigation step: none is lost."""
    h = gcs.h
    h.world.north_m, h.world.east_m, h.world.heading_rad = -150.0, 0.0, 0.0
    spot = (6, 16, 0, *h.latlon(300.0, 0.0), 100.0)
    items = [(0, 16, 0, *HOME[:2], 0.0), *[spot] * 100, (6, 16, 0, *h.latlon(900.0, 0.0), 100.0)]
    assert gcs.upload(0, items).type == M.MAV_MISSION_ACCEPTED
    reached: list[int] = []
    for _ in range(400):  # 40 s
        h.run(0.1)
        reached += [m.seq for m in gcs.station.pump() if m.get_type() == "MISSION_ITEM_REACHED"]
        if 100 in reached:
            break
    assert reached == list(range(1, 101))
