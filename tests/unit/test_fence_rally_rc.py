"""Geofence geometry and files, rally points, RC calibration and the flight statistics, in
process."""

from __future__ import annotations

import math

import pytest

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Frame, MissionError, MissionItem, read_wpl, write_wpl
from autopilot.params import ParamError
from autopilot.vehicle import Mode, all_params
from autopilot.vehicle.fence import Fence, FenceCmd, read_fence_file
from autopilot.vehicle.rally import RALLY_POINT, RallyPoints, read_rally_file
from autopilot.vehicle.rc import manual_surfaces, stick_demands
from tests.fakes import HOME, Harness

FRAME = LocalFrame(*HOME)


def latlon(n: float, e: float) -> tuple[int, int]:
    lat, lon, _ = FRAME.to_lla(n, e, 0.0)
    return round(lat * 1e7), round(lon * 1e7)


def vertex(seq: int, n: float, e: float, count: int = 4, command: int = FenceCmd.POLYGON_INCLUSION) -> MissionItem:
    lat, lon = latlon(n, e)
    return MissionItem(seq, command, Frame.GLOBAL_INT, float(count), lat_e7=lat, lon_e7=lon)


def square(half: float, first_seq: int = 0, command: int = FenceCmd.POLYGON_INCLUSION) -> list[MissionItem]:
    corners = [(half, -half), (half, half), (-half, half), (-half, -half)]
    return [vertex(first_seq + i, n, e, 4, command) for i, (n, e) in enumerate(corners)]


@pytest.mark.parametrize(
    ("north", "east", "inside"),
    [(0.0, 0.0, True), (290.0, 0.0, True), (310.0, 0.0, False), (0.0, -400.0, False), (299.0, 299.0, True)],
)
def test_a_point_is_inside_an_inclusion_square_by_its_signed_clearance(north, east, inside):
    (zone,) = Fence.from_items(square(300.0)).zones
    lat, lon, _ = FRAME.to_lla(north, east, 0.0)
    clearance = zone.clearance(lat, lon)
    assert (clearance > 0) == inside
    assert abs(clearance) == pytest.approx(min(abs(300 - abs(north)), abs(300 - abs(east))), abs=1.0)


def test_an_exclusion_circle_inside_an_inclusion_square():
    lat, lon = latlon(0.0, 0.0)
    hole = MissionItem(4, FenceCmd.CIRCLE_EXCLUSION, Frame.GLOBAL_INT, 50.0, lat_e7=lat, lon_e7=lon)
    fence = Fence.from_items([*square(300.0), hole])
    at = [FRAME.to_lla(n, 0.0, 0.0)[:2] for n in (0.0, 100.0)]
    assert [min(z.clearance(*p) for z in fence.zones) > 0 for p in at] == [False, True]


def test_without_a_return_point_the_first_polygons_box_centre_is_the_return():
    fence = Fence.from_items(square(300.0))
    lat, lon = fence.default_return()
    n, e, _ = FRAME.to_ned(lat, lon, HOME[2])
    assert math.hypot(n, e) < 1.0


def test_fence_files_load_in_mavproxys_formats_and_save_as_wpl(tmp_path):
    legacy = tmp_path / "legacy.fen"
    points = [(19.5, -99.1), (19.51, -99.11), (19.51, -99.09), (19.49, -99.09), (19.49, -99.11), (19.51, -99.11)]
    legacy.write_text("# MAVProxy's old point list\n" + "".join(f"{a} {b}\n" for a, b in points))
    items = read_fence_file(legacy)
    assert [i.command for i in items] == [FenceCmd.RETURN_POINT] + [FenceCmd.POLYGON_INCLUSION] * 4
    fence = Fence.from_items(items)
    assert fence.return_point == pytest.approx((19.5, -99.1))
    saved = tmp_path / "fence.waypoints"
    write_wpl(saved, fence.items)
    assert read_fence_file(saved) == list(fence.items) == read_wpl(saved)


def test_a_legacy_rally_file_and_a_wpl_rally_file_read_alike(tmp_path):
    legacy = tmp_path / "r.txt"
    legacy.write_text("RALLY 19.515 -99.13 90 0 0 0\n")
    (point,) = read_rally_file(legacy)
    assert (point.command, point.alt_m, point.frame) == (RALLY_POINT, 90.0, Frame.GLOBAL_RELATIVE_ALT_INT)
    wpl = tmp_path / "r.waypoints"
    write_wpl(wpl, [point])
    assert read_rally_file(wpl) == [point]
    (tmp_path / "bad.txt").write_text("RALLY 19.5 x 90 0 0 0\n")
    with pytest.raises(MissionError, match="bad.txt:1"):
        read_rally_file(tmp_path / "bad.txt")


def test_rally_points_farther_than_the_limit_are_ignored():
    p = all_params()
    lat, lon = latlon(8000.0, 0.0)
    far = RallyPoints.from_items(
        [MissionItem(0, RALLY_POINT, Frame.GLOBAL_RELATIVE_ALT_INT, lat_e7=lat, lon_e7=lon, alt_m=90)]
    )
    assert far.rtl_target(FRAME, (0.0, 0.0), (7900.0, 0.0), p) is None  # 8 km > RALLY_LIMIT_KM
    p.set("RALLY_LIMIT_KM", 10.0)
    assert far.rtl_target(FRAME, (0.0, 0.0), (7900.0, 0.0), p)[:2] == pytest.approx((8000.0, 0.0), abs=0.5)
    p.set("RALLY_INCL_HOME", 0)
    assert far.rtl_target(FRAME, (0.0, 0.0), (10.0, 0.0), p) is not None  # home no longer competes


def test_a_fence_and_rally_file_are_loaded_at_start_and_saved_on_upload(tmp_path):
    write_wpl(tmp_path / "fence.waypoints", square(500.0))
    cfg = {
        "vehicle": {"fence_file": str(tmp_path / "fence.waypoints"), "rally_file": str(tmp_path / "rally.waypoints")}
    }
    h = Harness(cfg)
    try:
        assert len(h.vehicle.fence.fence.zones) == 1
        lat, lon = latlon(100.0, 0.0)
        h.vehicle.load_rally(
            [MissionItem(0, RALLY_POINT, Frame.GLOBAL_RELATIVE_ALT_INT, lat_e7=lat, lon_e7=lon, alt_m=70)]
        )
        assert h.daemon.io.drain(5.0)  # the IO worker writes the file
        assert read_wpl(tmp_path / "rally.waypoints")[0].alt_m == 70.0
    finally:
        h.close()


# --- RC calibration ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("pulse", "expected"),
    [(1100, -1.0), (1300, -0.5), (1500, 0.0), (1700, 0.5), (1900, 1.0), (2100, 1.0)],
)
def test_a_stick_is_calibrated_by_its_channels_min_trim_and_max(pulse, expected):
    p = all_params()
    s = manual_surfaces((pulse, 1500, 1100, 1500), p)
    assert s.aileron == pytest.approx(expected)


def test_rcmap_and_reversed_move_and_flip_a_stick():
    p = all_params()
    p.update({"RCMAP_ROLL": 4, "RCMAP_YAW": 1, "RC4_REVERSED": 1})
    s = manual_surfaces((1500, 1500, 1500, 1900), p)
    assert s.aileron == pytest.approx(-1.0) and s.rudder == 0.0 and s.throttle == pytest.approx(0.5)
    bank, _, _ = stick_demands((1500, 1500, 1500, 1700), p)
    assert bank == pytest.approx(-0.5 * math.radians(p["NAV_BANK_MAX"]))


def test_an_rc_calibration_that_crosses_its_trim_is_refused():
    p = all_params()
    with pytest.raises(ParamError, match="RC1_MIN"):
        p.set("RC1_MIN", 1600.0)
    assert p["RC1_MIN"] == 1100.0


# --- statistics and arming ------------------------------------------------------------------------
def test_flight_time_counts_the_seconds_armed_and_flying():
    h = Harness()
    try:
        h.run(12.0)
        assert 10 <= h.vehicle.params["STAT_FLTTIME"] <= 12
        h.vehicle.disarm(force=True)
        before = h.vehicle.params["STAT_FLTTIME"]
        h.run(3.0)
        assert h.vehicle.params["STAT_FLTTIME"] == before
    finally:
        h.close()


def test_arming_require_zero_arms_once_initialised_and_one_waits_for_a_command():
    for require, armed in ((0, True), (1, False)):
        h = Harness({"vehicle": {"auto_arm": False}, "params": {"set": {"ARMING_REQUIRE": require}}})
        try:
            h.run(3.0)
            assert h.vehicle.armed is armed and h.vehicle.mode == Mode.AUTO
        finally:
            h.close()


def test_an_enumerated_parameter_refuses_values_outside_its_choices():
    p = all_params()
    with pytest.raises(ParamError, match="FENCE_ACTION: 7 is not one of 0, 1, 6, 8"):
        p.set("FENCE_ACTION", 7)
    p.set("FENCE_ACTION", 6)
    assert p["FENCE_ACTION"] == 6
