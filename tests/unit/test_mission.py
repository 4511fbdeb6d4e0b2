"""Mission items, validation and QGC WPL 110 files."""

import pytest

from autopilot.mission import Cmd, Frame, Mission, MissionError, MissionItem, Result

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t19.510000\t-99.130000\t0.000000\t1
1\t0\t3\t16\t0\t0\t0\t0\t19.515000\t-99.130000\t100.000000\t1
2\t0\t3\t178\t0\t18\t-1\t0\t0\t0\t0\t1
3\t0\t3\t16\t0\t0\t0\t0\t19.515000\t-99.120000\t100.000000\t1
4\t0\t3\t177\t1\t2\t0\t0\t0\t0\t0\t1
5\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def test_qgc_wpl_loads_and_saves_identically(tmp_path):
    src = tmp_path / "m.txt"
    src.write_text(WPL)
    mission = Mission.load_wpl(src)
    assert [i.command for i in mission.items] == [16, 16, 178, 16, 177, 20]
    assert mission.items[1].frame == Frame.GLOBAL_RELATIVE_ALT_INT
    out = tmp_path / "out.txt"
    mission.save_wpl(out)
    assert Mission.load_wpl(out) == mission


@pytest.mark.parametrize(
    "item, result",
    [
        (MissionItem(1, 999), Result.UNSUPPORTED),
        (MissionItem(1, Cmd.NAV_WAYPOINT, frame=Frame.MISSION, lat_e7=1, lon_e7=1), Result.UNSUPPORTED_FRAME),
        (MissionItem(1, Cmd.NAV_WAYPOINT, lat_e7=int(95e7), lon_e7=1), Result.INVALID_PARAM5_X),
        (MissionItem(1, Cmd.NAV_WAYPOINT, lat_e7=1, lon_e7=1, alt_m=9000), Result.INVALID_PARAM7),
        (MissionItem(1, Cmd.NAV_LOITER_TURNS, param1=0, lat_e7=1, lon_e7=1), Result.INVALID_PARAM1),
        (MissionItem(1, Cmd.DO_JUMP, param1=7), Result.INVALID_PARAM1),
        (MissionItem(1, Cmd.NAV_WAYPOINT, lat_e7=1, lon_e7=1, param1=float("inf")), Result.INVALID),
    ],
)
def test_bad_item_is_refused_with_the_right_mission_result(item, result):
    with pytest.raises(MissionError) as err:
        Mission.from_items([MissionItem(0, 16), item])
    assert err.value.result == result


def test_out_of_sequence_items_are_refused():
    with pytest.raises(MissionError) as err:
        Mission.from_items([MissionItem(0, 16), MissionItem(2, 16, lat_e7=1, lon_e7=1)])
    assert err.value.result == Result.INVALID_SEQUENCE


def test_malformed_wpl_line_names_the_line(tmp_path):
    src = tmp_path / "m.txt"
    src.write_text("QGC WPL 110\n0\t1\t0\t16\n")
    with pytest.raises(MissionError, match="m.txt:2"):
        Mission.load_wpl(src)
