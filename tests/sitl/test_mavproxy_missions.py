"""MAVProxy's ``wp load`` of a .waypoints file with every command the vehicle flies, then its
``wp save`` (a ``wp list`` download) gives the file back unchanged; a file with commands the
vehicle does not fly is refused naming each of them. Against the daemon flying SITL."""

from __future__ import annotations

import pytest
from pymavlink import mavwp

from tests.conftest import start_session, stop_session
from tests.sitl.test_gcs_clients import Console

pytestmark = pytest.mark.realtime  # against the wall clock (minave check)

SITL_HOME = (19.51, -99.13)  # the session's


def every_command_file(path) -> int:
    """Home and one item of every command the vehicle flies (the table of ArduPlane's
    commands the file tests use, each with the parameters ArduPlane reads), moved to the
    session's home; the number of items."""
    from dataclasses import replace

    from autopilot.mission import SUPPORTED, write_wpl
    from tests.unit.test_mission_files import every_command_items

    def moved(it):
        if not (it.seq == 0 or it.has_position):
            return it  # a command whose x/y are plain parameters (DO_DIGICAM_CONTROL's shoot)
        lat = SITL_HOME[0] + (it.lat_e7 - 473850000) * 1e-7
        lon = SITL_HOME[1] + (it.lon_e7 - 85410000) * 1e-7
        return replace(it, lat_e7=round(lat * 1e7), lon_e7=round(lon * 1e7))

    items = [moved(it) for it in every_command_items() if it.seq == 0 or it.command in SUPPORTED]
    items = [replace(it, seq=k) for k, it in enumerate(items)]
    commands = {it.command for it in items[1:]}
    assert commands == set(SUPPORTED), sorted(set(SUPPORTED) - commands)  # every one, none left out
    write_wpl(path, items)
    return len(items)


SAME_FRAME = {5: 0, 6: 3}  # the _INT frames the vehicle returns, as their float ones


@pytest.fixture
def session(tmp_path):
    s = start_session(tmp_path)
    yield s
    stop_session(s)


def _fields(w) -> tuple:
    return (w.seq, SAME_FRAME.get(w.frame, w.frame), w.command, w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z)


def test_mavproxy_wp_load_then_wp_save_gives_every_accepted_command_back(session, tmp_path):
    src, back = tmp_path / "every.waypoints", tmp_path / "back.waypoints"
    n = every_command_file(src)
    console = Console(session.gcs_port, tmp_path, modules="wp")
    try:
        console.expect("online system", 30)  # MAVProxy sends to a vehicle it has seen
        console.send(f"wp load {src}")
        console.expect("ACCEPTED", 30)
        console.send(f"wp save {back}")
        console.expect(f"Saved {n}", 30)
    finally:
        console.close()
    sent, got = mavwp.MAVWPLoader(), mavwp.MAVWPLoader()
    sent.load(str(src))
    got.load(str(back))
    assert got.count() == sent.count() == n
    assert got.wp(0).command == 16  # home: the vehicle's own position
    assert [_fields(got.wp(i)) for i in range(1, n)] == [_fields(sent.wp(i)) for i in range(1, n)]


def test_mavproxy_wp_load_of_other_vehicles_commands_is_refused_naming_each(session, tmp_path):
    src = tmp_path / "vtol.waypoints"
    src.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t19.510000\t-99.130000\t0\t1\n"
        "1\t0\t3\t84\t0\t0\t0\t0\t19.516000\t-99.130000\t100\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t19.516000\t-99.124000\t100\t1\n"
        "3\t0\t2\t3000\t4\t0\t0\t0\t0\t0\t0\t1\n"
        "4\t0\t3\t85\t0\t0\t0\t0\t19.510000\t-99.124000\t0\t1\n"
    )
    console = Console(session.gcs_port, tmp_path, modules="wp")
    try:
        console.expect("online system", 30)  # MAVProxy sends to a vehicle it has seen
        console.send(f"wp load {src}")
        line = console.expect("Mission refused", 30)
        assert "#1 cmd 84 (VTOL_TAKEOFF), #3 cmd 3000 (DO_VTOL_TRANSITION), #4 cmd 85 (VTOL_LAND)" in line
    finally:
        console.close()
