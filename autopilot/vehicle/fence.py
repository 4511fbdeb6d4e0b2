"""The geofence, as ArduPlane has it (``AC_Fence``, ``ArduPlane/fence.cpp``).

Theory of operation
-------------------
The fence is data plus a monitor. Its items arrive as mission type 1: a return point
(5000), inclusion and exclusion polygons given vertex by vertex (5001/5002, param1 = the
polygon's vertex count, >= 3) and circles (5003/5004, param1 = radius). Each zone keeps its
geometry in metres on a local plane around its own first point, so it needs no home. The
parameters choose which limits act (FENCE_TYPE bits: 1 maximum altitude, 2 circle around
home, 4 polygons and circles, 8 minimum altitude) and what a breach does (FENCE_ACTION: 0
report only, 1 RTL, 6 GUIDED to the return point, 8 RTL, as ArduPlane falls back when it
cannot land).

The monitor checks at 3 Hz while the fence is enabled (FENCE_ENABLE or DO_FENCE_ENABLE) and
a position exists; each check while breached is an event the vehicle acts on, as ArduPlane's
``fence_check``. A new breach takes the action from any mode but RTL (a return already under
way, a battery failsafe's among them, is never replaced). While the breach lasts the action is
re-applied at every check unless the vehicle already flies the action's mode or RTL, or the
fence only reports, so a mode change alone never leaves the aircraft flying on outside. The
one exception is the pilot taking over (ArduPilot's manual recovery): a stick mode chosen by
the RC switch or a ground station is left to fly. The backup fence catches a recovery that is
failing, the pilot's included: per limit kind (the boundary of the circle and the polygons,
the maximum and the minimum altitude) it lies FENCE_BACKUP_M (FENCE_BACKUP_ALT_M) beyond the
depth of the breach, and when the aircraft gets there the action is taken again from any mode
but RTL and the backup moves out by as much again, as AC_Fence does.

A breach clears when the aircraft is back inside every limit by FENCE_MARGIN (a hysteresis
band, so flying along the fence does not chatter); the mode the breach chose stays. The breach
survives a re-upload of the fence (the next check judges it on the new geometry) and ends on
disarm and when the fence is disabled; disabling it returns to the mode before the current
one only if a fence breach made the current one (the mode machine's reason). The return point
is the nearest rally point with FENCE_RET_RALLY = 1, else the fence's return point, else the
centre of the first inclusion polygon's bounding box, else home; it is flown at FENCE_RET_ALT,
or, when that is 0, the middle of the altitude band.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import Frame, MissionError, MissionItem, Result, frame_problem, position_problem, read_wpl
from autopilot.params import ParamRegistry, ParamSpec
from autopilot.vehicle.modes import STICK_MODES, Mode, ModeReason

__all__ = [
    "PARAMS",
    "FenceCmd",
    "Fence",
    "FenceMonitor",
    "FenceEvent",
    "BreachType",
    "fence_item_problem",
    "CHECK_PERIOD_US",
    "read_fence_file",
    "action_mode",
    "takes_action",
]

CHECK_PERIOD_US = 333_333  # 3 Hz, as ArduPlane
FENCE_BACKUP_M = 100.0
FENCE_BACKUP_ALT_M = 20.0
MAX_FENCE_ITEMS = 200
TYPE_ALT_MAX, TYPE_CIRCLE, TYPE_POLYGON, TYPE_ALT_MIN = 1, 2, 4, 8
ACTION_REPORT, ACTION_RTL, ACTION_GUIDED, ACTION_AUTOLAND_OR_RTL = 0, 1, 6, 8

PARAMS = (
    ParamSpec("FENCE_ENABLE", 0, 0, 1, "", "geofence on", integer=True),
    ParamSpec("FENCE_TYPE", 4, 0, 15, "", "limits: 1 max alt, 2 circle, 4 polygons/circles, 8 min alt", integer=True),
    ParamSpec(
        "FENCE_ACTION",
        1,
        0,
        8,
        "",
        "on breach: 0 report, 1 RTL, 6 GUIDED to return point, 8 RTL (no autoland)",
        integer=True,
        choices=(0, 1, 6, 8),
    ),
    ParamSpec("FENCE_ALT_MAX", 100.0, 10.0, 1000.0, "m", "maximum altitude above home"),
    ParamSpec("FENCE_ALT_MIN", -10.0, -100.0, 100.0, "m", "minimum altitude above home"),
    ParamSpec("FENCE_RADIUS", 300.0, 30.0, 10000.0, "m", "circle fence radius around home"),
    ParamSpec("FENCE_MARGIN", 2.0, 1.0, 100.0, "m", "back inside by this much before a breach clears"),
    ParamSpec("FENCE_RET_RALLY", 0, 0, 1, "", "GUIDED breach action flies to the nearest rally point", integer=True),
    ParamSpec("FENCE_RET_ALT", 0.0, 0.0, 1000.0, "m", "return altitude (0: middle of the altitude band)"),
)


class FenceCmd:
    RETURN_POINT = 5000
    POLYGON_INCLUSION = 5001
    POLYGON_EXCLUSION = 5002
    CIRCLE_INCLUSION = 5003
    CIRCLE_EXCLUSION = 5004


class BreachType:
    NONE = 0
    MIN_ALT = 1
    MAX_ALT = 2
    BOUNDARY = 3


_POLYGONS = (FenceCmd.POLYGON_INCLUSION, FenceCmd.POLYGON_EXCLUSION)
_CIRCLES = (FenceCmd.CIRCLE_INCLUSION, FenceCmd.CIRCLE_EXCLUSION)


def fence_item_problem(item: MissionItem) -> MissionError | None:
    where = f"item {item.seq}"
    if item.command not in (FenceCmd.RETURN_POINT, *_POLYGONS, *_CIRCLES):
        return MissionError(f"{where}: command {item.command} is not a fence item", Result.UNSUPPORTED, item.seq)
    frame = frame_problem(item.frame)  # its altitude is not used: FENCE_ALT_MAX/MIN are above home
    if frame:
        return MissionError(f"{where}: {frame}", Result.UNSUPPORTED_FRAME, item.seq)
    problem = position_problem(item.lat_deg, item.lon_deg, 0.0)
    if problem:
        return MissionError(f"{where}: {problem}", Result.INVALID_PARAM5_X, item.seq)
    if item.command in _POLYGONS and not (math.isfinite(item.param1) and 3 <= item.param1 <= MAX_FENCE_ITEMS):
        return MissionError(
            f"{where}: polygon of {item.param1:g} vertices (3 or more)", Result.INVALID_PARAM1, item.seq
        )
    if item.command in _CIRCLES and not (math.isfinite(item.param1) and 0 < item.param1 <= 100_000):
        return MissionError(f"{where}: circle radius {item.param1:g} m invalid", Result.INVALID_PARAM1, item.seq)
    return None


@dataclass(frozen=True)
class Zone:
    inclusion: bool
    frame: LocalFrame
    vertices_ne: tuple[tuple[float, float], ...] = ()  # a polygon
    radius_m: float = 0.0  # a circle around the frame's origin

    def _ne(self, lat: float, lon: float) -> tuple[float, float]:
        n, e, _ = self.frame.to_ned(lat, lon, self.frame.alt0_m)
        return n, e

    def signed_distance(self, lat: float, lon: float) -> float:
        """Metres inside the zone (positive) or outside it (negative)."""
        n, e = self._ne(lat, lon)
        if not self.vertices_ne:
            return self.radius_m - math.hypot(n, e)
        inside = False
        nearest = math.inf
        pts = self.vertices_ne
        for (n1, e1), (n2, e2) in zip(pts, pts[1:] + pts[:1], strict=True):
            if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
                inside = not inside
            dn, de = n2 - n1, e2 - e1
            span = dn * dn + de * de
            t = 0.0 if span == 0 else max(0.0, min(1.0, ((n - n1) * dn + (e - e1) * de) / span))
            nearest = min(nearest, math.hypot(n - (n1 + t * dn), e - (e1 + t * de)))
        return nearest if inside else -nearest

    def clearance(self, lat: float, lon: float) -> float:
        """Metres on the allowed side (positive) of this zone's boundary."""
        d = self.signed_distance(lat, lon)
        return d if self.inclusion else -d


@dataclass(frozen=True)
class Fence:
    items: tuple[MissionItem, ...] = ()
    zones: tuple[Zone, ...] = ()
    return_point: tuple[float, float] | None = None  # lat, lon

    @classmethod
    def from_items(cls, items: Sequence[MissionItem]) -> Fence:
        if len(items) > MAX_FENCE_ITEMS:
            raise MissionError(f"{len(items)} fence items exceed {MAX_FENCE_ITEMS}", Result.NO_SPACE)
        zones: list[Zone] = []
        ret = None
        i = 0
        while i < len(items):
            item = items[i]
            if item.seq != i:
                raise MissionError(f"item at position {i} has seq {item.seq}", Result.INVALID_SEQUENCE, i)
            err = fence_item_problem(item)
            if err:
                raise err
            frame = LocalFrame(item.lat_deg, item.lon_deg, 0.0)
            if item.command == FenceCmd.RETURN_POINT:
                ret = (item.lat_deg, item.lon_deg)
                i += 1
            elif item.command in _CIRCLES:
                zones.append(Zone(item.command == FenceCmd.CIRCLE_INCLUSION, frame, radius_m=item.param1))
                i += 1
            else:
                n = int(item.param1)
                group = items[i : i + n]
                if len(group) < n or any(g.command != item.command or int(g.param1) != n for g in group):
                    raise MissionError(
                        f"item {i}: polygon of {n} vertices is not {n} consecutive items", Result.INVALID_PARAM1, i
                    )
                for g in group[1:]:
                    err = fence_item_problem(g)
                    if err:
                        raise err
                vertices = []
                for g in group:
                    north, east, _ = frame.to_ned(g.lat_deg, g.lon_deg, 0.0)
                    vertices.append((north, east))
                zones.append(Zone(item.command == FenceCmd.POLYGON_INCLUSION, frame, tuple(vertices)))
                i += n
        items = [
            MissionItem(it.seq, it.command, it.frame, it.param1, lat_e7=it.lat_e7, lon_e7=it.lon_e7) for it in items
        ]
        return cls(tuple(items), tuple(zones), ret)

    def default_return(self) -> tuple[float, float] | None:
        if self.return_point is not None:
            return self.return_point
        for zone in self.zones:
            if zone.inclusion and zone.vertices_ne:
                ns = [v[0] for v in zone.vertices_ne]
                es = [v[1] for v in zone.vertices_ne]
                lat, lon, _ = zone.frame.to_lla((min(ns) + max(ns)) / 2, (min(es) + max(es)) / 2, 0.0)
                return lat, lon
        return None


@dataclass(frozen=True)
class FenceEvent:
    kind: str  # "breach" (new), "backup", "breached" (still, no news), "cleared"
    breach_type: int
    text: str


_BACKUP_M = {
    BreachType.BOUNDARY: FENCE_BACKUP_M,
    BreachType.MAX_ALT: FENCE_BACKUP_ALT_M,
    BreachType.MIN_ALT: FENCE_BACKUP_ALT_M,
}
_PILOT = frozenset({ModeReason.RC_COMMAND, ModeReason.GCS_COMMAND})  # a stick mode these chose: manual recovery


@dataclass
class FenceMonitor:
    fence: Fence = field(default_factory=Fence)
    breached: bool = False
    breach_count: int = 0
    breach_type: int = BreachType.NONE
    breach_time_ms: int = 0
    enabled: bool = False
    backup_depth_m: dict[int, float] = field(default_factory=dict)  # per breached kind: where the backup lies
    last_check_us: int = -(10**12)

    def rearm(self) -> None:
        self.breached = False
        self.breach_type = BreachType.NONE
        self.backup_depth_m.clear()

    def _depths(self, lat: float, lon: float, alt_rel: float, home: LocalFrame, p: ParamRegistry) -> dict[int, float]:
        """Metres outside (positive) or inside (negative) per limit kind; only active kinds."""
        kinds = int(p["FENCE_TYPE"])
        depth: dict[int, float] = {}

        def worst(kind: int, metres: float) -> None:
            depth[kind] = max(depth.get(kind, -math.inf), metres)

        if kinds & TYPE_ALT_MAX:
            worst(BreachType.MAX_ALT, alt_rel - p["FENCE_ALT_MAX"])
        if kinds & TYPE_ALT_MIN:
            worst(BreachType.MIN_ALT, p["FENCE_ALT_MIN"] - alt_rel)
        if kinds & TYPE_CIRCLE:
            n, e, _ = home.to_ned(lat, lon, home.alt0_m)
            worst(BreachType.BOUNDARY, math.hypot(n, e) - p["FENCE_RADIUS"])
        if kinds & TYPE_POLYGON:
            for zone in self.fence.zones:
                worst(BreachType.BOUNDARY, -zone.clearance(lat, lon))
        return depth

    def update(
        self, now_us: int, lat: float, lon: float, alt_rel: float, home: LocalFrame | None, p: ParamRegistry
    ) -> FenceEvent | None:
        if not self.enabled or home is None or now_us - self.last_check_us < CHECK_PERIOD_US:
            return None
        self.last_check_us = now_us
        depths = self._depths(lat, lon, alt_rel, home, p)
        outside = {kind: d for kind, d in depths.items() if d > 0}
        if not self.breached and not outside:
            return None
        if self.breached and max(depths.values(), default=-math.inf) <= -p["FENCE_MARGIN"]:
            self.rearm()
            return FenceEvent("cleared", BreachType.NONE, "Fence breach cleared")
        for kind in [k for k in self.backup_depth_m if depths.get(k, -math.inf) <= -p["FENCE_MARGIN"]]:
            del self.backup_depth_m[kind]  # this kind is back inside: it may breach anew
        new = [kind for kind in outside if kind not in self.backup_depth_m]
        if new:
            kind = max(new, key=lambda k: outside[k])
            for k in new:
                self.backup_depth_m[k] = outside[k] + _BACKUP_M[k]
            self.breached = True
            self.breach_count += 1
            self.breach_type = kind
            self.breach_time_ms = now_us // 1000
            return FenceEvent("breach", kind, f"Fence breach: {_describe(kind)}")
        beyond = [kind for kind, d in outside.items() if d >= self.backup_depth_m[kind]]
        if beyond:
            kind = max(beyond, key=lambda k: outside[k])
            for k in beyond:
                self.backup_depth_m[k] = outside[k] + _BACKUP_M[k]
            self.breach_count += 1
            return FenceEvent("backup", kind, f"Fence backup breach: {_describe(kind)}")
        return FenceEvent("breached", self.breach_type, "")


def action_mode(action: int) -> Mode | None:
    """The mode FENCE_ACTION flies (None: report only)."""
    if action == ACTION_REPORT:
        return None
    return Mode.GUIDED if action == ACTION_GUIDED else Mode.RTL


def takes_action(kind: str, action: int, mode: Mode, reason: ModeReason) -> bool:
    """Whether a check's event (re)takes the breach action, given the mode flown and who chose it."""
    target = action_mode(action)
    if target is None or kind == "cleared" or mode == Mode.RTL:
        return False
    if kind in ("breach", "backup"):
        return True
    pilot_recovering = mode in STICK_MODES and reason in _PILOT
    return mode != target and not pilot_recovering


def _describe(kind: int) -> str:
    return {BreachType.MIN_ALT: "minimum altitude", BreachType.MAX_ALT: "maximum altitude"}.get(kind, "boundary")


def read_fence_file(path: Path) -> list[MissionItem]:
    """A fence file as MAVProxy's fence module reads it: QGC WPL 110 items, or the older
    "lat lon" list (the return point, the vertices, then the first vertex again)."""
    lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    if lines and lines[0].startswith("QGC WPL"):
        return read_wpl(path)
    points = []
    for lineno, line in enumerate(lines, 1):
        fields = line.split()
        try:
            lat, lon = (float(x) for x in fields) if len(fields) == 2 else (math.nan, math.nan)
        except ValueError:
            lat = lon = math.nan
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise MissionError(f"{path}:{lineno}: expected 'lat lon', got {line!r}")
        points.append((lat, lon))
    if len(points) < 5:
        raise MissionError(f"{path}: a point list needs a return point, 3 vertices and the closing point")
    vertices = points[1:-1]
    ret = points[0]
    items = [
        MissionItem(0, FenceCmd.RETURN_POINT, Frame.GLOBAL_INT, lat_e7=round(ret[0] * 1e7), lon_e7=round(ret[1] * 1e7))
    ]
    for i, (lat, lon) in enumerate(vertices, 1):
        items.append(
            MissionItem(
                i,
                FenceCmd.POLYGON_INCLUSION,
                Frame.GLOBAL_INT,
                float(len(vertices)),
                lat_e7=round(lat * 1e7),
                lon_e7=round(lon * 1e7),
            )
        )
    return items
