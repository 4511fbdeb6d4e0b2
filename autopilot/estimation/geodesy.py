"""WGS-84 geodetic <-> local north/east/down about a home point (exact, via ECEF).

The local frame is the tangent plane at home: NED = R(lat0, lon0) (ECEF(p) - ECEF(home)).
Exact at any latitude (no flat-earth scale factors), so it is tested at several.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["WGS84_A", "WGS84_F", "lla_to_ecef", "ecef_to_lla", "LocalFrame"]

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)


def lla_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - _E2 * s * s)
    return ((n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon), (n * (1.0 - _E2) + alt_m) * s)


def ecef_to_lla(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Bowring's closed form (one step; sub-millimetre for heights below 10 km)."""
    b = WGS84_A * (1.0 - WGS84_F)
    ep2 = (WGS84_A * WGS84_A - b * b) / (b * b)
    p = math.hypot(x, y)
    theta = math.atan2(z * WGS84_A, p * b)
    st, ct = math.sin(theta), math.cos(theta)
    lat = math.atan2(z + ep2 * b * st * st * st, p - _E2 * WGS84_A * ct * ct * ct)
    s = math.sin(lat)
    n = WGS84_A / math.sqrt(1.0 - _E2 * s * s)
    c = math.cos(lat)
    alt = p / c - n if abs(c) > 1e-9 else abs(z) - b
    return math.degrees(lat), math.degrees(math.atan2(y, x)), alt


@dataclass(frozen=True)
class LocalFrame:
    """North/east/down metres about a home position."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float
    _ecef0: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _rot: tuple[tuple[float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lat, lon = math.radians(self.lat0_deg), math.radians(self.lon0_deg)
        object.__setattr__(self, "_ecef0", lla_to_ecef(self.lat0_deg, self.lon0_deg, self.alt0_m))
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        object.__setattr__(self, "_rot", ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl)))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        x, y, z = lla_to_ecef(lat_deg, lon_deg, alt_m)
        x0, y0, z0 = self._ecef0
        dx, dy, dz = x - x0, y - y0, z - z0
        r = self._rot
        return (
            r[0][0] * dx + r[0][1] * dy + r[0][2] * dz,
            r[1][0] * dx + r[1][1] * dy + r[1][2] * dz,
            r[2][0] * dx + r[2][1] * dy + r[2][2] * dz,
        )

    def to_lla(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        r = self._rot
        x0, y0, z0 = self._ecef0
        x = x0 + r[0][0] * north_m + r[1][0] * east_m + r[2][0] * down_m
        y = y0 + r[0][1] * north_m + r[1][1] * east_m + r[2][1] * down_m
        z = z0 + r[0][2] * north_m + r[1][2] * east_m + r[2][2] * down_m
        return ecef_to_lla(x, y, z)

    def to_ned_height(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """North and east on the tangent plane, down as the height below home (ArduPilot's
        ``Location::get_distance_NED``): the altitude above home reads the same at any range,
        where the tangent plane's own down leaves the ground by r^2 / 2R (25 m at 18 km)."""
        north_m, east_m, _ = self.to_ned(lat_deg, lon_deg, self.alt0_m)
        return north_m, east_m, self.alt0_m - alt_m

    def to_lla_height(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        """The inverse of ``to_ned_height`` (the horizontal within r^3 / 2R^2: 0.07 m at 18 km)."""
        lat_deg, lon_deg, _ = self.to_lla(north_m, east_m, 0.0)
        return lat_deg, lon_deg, self.alt0_m - down_m
