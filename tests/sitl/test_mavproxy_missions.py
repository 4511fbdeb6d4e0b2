"""MAVProxy's ``wp load`` of a .waypoints file with every command the vehicle flies, then its
``wp save`` (a ``wp list`` download) gives the file back unchanged; a file with commands the
vehicle does not fly is refused naming each of them. Against the daemon flying SITL."""

from __future__ import annotations

import pytest
from pymavlink import mavwp

from tests.conftest import start_session, stop_session
from tests.sitl.test_gcs_clients import Console

pytestmark = pytest.mark.realtime  # against the wall clock: run alone (minave check)

# home, then each command the vehicle accepts today with the parameters ArduPlane reads
# (frame 3 = relative, 2 = mission); 6 decimals, as MAVProxy writes them
ACCEPTED = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t19.510000\t-99.130000\t2240.000000\t1
1\t0\t3\t16\t0\t30\t10\t0\t19.516000\t-99.130000\t100.000000\t1
2\t0\t2\t178\t0\t17\t-1\t0\t0\t0\t0\t1
3\t0\t3\t18\t2\t0\t-150\t1\t19.516000\t-99.124000\t110.000000\t1
4\t0\t3\t19\t20\t0\t140\t1\t19.510000\t-99.124000\t120.000000\t1
5\t0\t2\t177\t1\t1\t0\t0\t0\t0\t0\t1
6\t0\t3\t179\t0\t0\t0\t0\t19.511000\t-99.131000\t0.000000\t1
7\t0\t3\t17\t0\t0\t-120\t0\t19.512000\t-99.126000\t100.000000\t1
8\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""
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
    src.write_text(ACCEPTED)
    console = Console(session.gcs_port, tmp_path, modules="wp")
    try:
        console.expect("online system", 30)  # MAVProxy sends to a vehicle it has seen
        console.send(f"wp load {src}")
        console.expect("ACCEPTED", 30)
        console.send(f"wp save {back}")
        console.expect("Saved 9", 30)
    finally:
        console.close()
    sent, got = mavwp.MAVWPLoader(), mavwp.MAVWPLoader()
    sent.load(str(src))
    got.load(str(back))
    assert got.count() == sent.count() == 9
    assert got.wp(0).command == 16  # home: the vehicle's own position
    assert [_fields(got.wp(i)) for i in range(1, 9)] == [_fields(sent.wp(i)) for i in range(1, 9)]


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
