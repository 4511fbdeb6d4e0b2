"""WGS-84 <-> local NED."""

import math

import pytest

from autopilot.estimation.geodesy import LocalFrame, ecef_to_lla, lla_to_ecef


@pytest.mark.parametrize("lat", [-64.0, -33.9, 0.0, 19.51, 48.86, 78.2])
def test_round_trip_and_metres_per_degree_at_several_latitudes(lat):
    frame = LocalFrame(lat, 10.0, 100.0)
    for n, e, d in ((1000.0, 0.0, 0.0), (0.0, 1000.0, -50.0), (-3000.0, 2500.0, 20.0)):
        assert frame.to_ned(*frame.to_lla(n, e, d)) == pytest.approx((n, e, d), abs=1e-6)
    # one arc-minute of latitude north: (meridian radius of curvature + height) x angle
    phi = math.radians(lat)
    a, e2 = 6378137.0, 0.00669437999014
    m = a * (1 - e2) / (1 - e2 * math.sin(phi) ** 2) ** 1.5
    n, e, d = frame.to_ned(lat + 1 / 60, 10.0, 100.0)
    assert n == pytest.approx((m + 100.0) * math.radians(1 / 60), rel=2e-6) and abs(e) < 1e-6


def test_ecef_round_trip():
    for lla in ((19.51, -99.13, 2240.0), (-33.87, 151.21, 10.0), (89.0, 0.0, 0.0)):
        assert ecef_to_lla(*lla_to_ecef(*lla)) == pytest.approx(lla, abs=1e-7)


def test_the_height_above_home_reads_the_same_at_any_range_as_ardupilots_distance_ned():
    """The tangent plane's down leaves the ground by r^2 / 2R: 25 m at 18 km, which flown as the
    altitude above home put the aircraft 25 m off its height; the height frame keeps it."""
    home = LocalFrame(19.5, -99.1, 2240.0)
    far_lat = 19.5 + 18_000.0 / 111_320.0
    assert home.to_ned(far_lat, -99.1, 2240.0 + 100.0)[2] == pytest.approx(-100.0 + 25.4, abs=0.5)
    north_m, east_m, down_m = home.to_ned_height(far_lat, -99.1, 2240.0 + 100.0)
    assert down_m == pytest.approx(-100.0, abs=1e-9) and north_m == pytest.approx(18_000.0, rel=0.01)
    lat, lon, alt = home.to_lla_height(north_m, east_m, down_m)
    assert alt == pytest.approx(2340.0, abs=1e-9)
    back = home.to_ned_height(lat, lon, alt)
    assert math.dist(back[:2], (north_m, east_m)) < 0.1
