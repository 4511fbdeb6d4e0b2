"""Mission files a ground station writes: QGroundControl's ``.plan`` (JSON) and QGC WPL 110.

Theory of operation
-------------------
A :class:`Plan` is what a ground station uploads: the mission (item 0 home), the fence and
the rally points, each as the mission protocol carries them (``MissionItem``, _INT frames).
Reading a ``.plan`` flattens the mission as QGroundControl's loader does: a SimpleItem is one
item (``params`` p1..p7, ``null`` read as NaN), a survey or corridor scan is the generated
items it stores (``TransectStyleComplexItem.Items``), a fixed-wing (or VTOL) landing pattern,
which stores only its geometry, is regenerated as QGC's LandingComplexItem generates it
(DO_LAND_START, an optional DO_CHANGE_SPEED and camera stops, NAV_LOITER_TO_ALT or a
waypoint at the approach point, NAV_LAND at the land point); a DO_JUMP's param1 is the
target's ``doJumpId``, mapped to its sequence number once the list is flat. ``geoFence``
polygons and circles become fence items 5001..5004 (polygons first, then circles, then the
breach return point 5000, in QGC's upload order), ``rallyPoints`` rally items 5100 at an
altitude above home. Writing does the reverse, and folds a landing pattern back into its
ComplexItem, as QGC's download does (``_scanForItem``), so QGC shows it again.

Nothing here checks what the vehicle can fly: the model carries every command; the store a
plan is uploaded to refuses what it cannot. What the file itself gets wrong (not JSON, a
missing key, a wrong version, a NaN latitude) is one MissionError line naming the file,
the JSON path or line, and the field.

The daemon never reads users' files, so this codec is not the daemon's: it lives with the
runners that fly a plan, and the CLI's ``minave mission`` uses it from above.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from autopilot.atomic_file import write_atomic
from autopilot.mission import (
    FLOAT_FRAME,
    Cmd,
    FieldError,
    Frame,
    MissionError,
    MissionItem,
    item_from_values,
    read_wpl,
    write_wpl,
)

__all__ = ["Plan", "read_plan", "write_plan", "read_mission_file", "write_mission_file", "is_plan_path"]

FENCE_RETURN_POINT = 5000
FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION = 5001, 5002
FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION = 5003, 5004
RALLY_POINT = 5100
FIRMWARE_ARDUPILOT = 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
VEHICLE_FIXED_WING = 1  # MAV_TYPE_FIXED_WING
SPEED_TYPE_AIRSPEED = 0
TRANSECT_TYPES = ("survey", "CorridorScan")
LANDING_TYPES = {"fwLandingPattern": Cmd.NAV_LAND, "vtolLandingPattern": Cmd.NAV_VTOL_LAND}
NAN = float("nan")


@dataclass(frozen=True)
class Plan:
    mission: tuple[MissionItem, ...] = ()  # item 0 is home (AMSL)
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    cruise_speed_mps: float = 15.0  # the plan's, for QGC's time estimates
    hover_speed_mps: float = 5.0


class _Bad(Exception):
    """A problem at a JSON path (turned into the file's one-line MissionError)."""

    def __init__(self, where: str, text: str) -> None:
        super().__init__(f"{where}: {text}")


_KIND_NAMES: dict[type, str] = {
    float: "a number",
    int: "an integer",
    bool: "true or false",
    list: "a list",
    dict: "an object",
    str: "a string",
}


def _get(obj: Any, key: str, where: str, kind: type, default: Any = ...) -> Any:
    """``obj[key]`` of JSON type ``kind`` (float takes any number), or ``default`` when absent."""
    if not isinstance(obj, dict):
        raise _Bad(where or "the file", "is not an object")
    at = f"{where}.{key}" if where else key
    if key not in obj:
        if default is ...:
            raise _Bad(at, "missing")
        return default
    value = obj[key]
    accepted = (int, float) if kind is float else kind
    if (isinstance(value, bool) and kind is not bool) or not isinstance(value, accepted):
        raise _Bad(at, f"{json.dumps(value)[:40]} is not {_KIND_NAMES[kind]}")
    return value


def _number(value: Any, where: str, allow_null: bool = True) -> float:
    if value is None and allow_null:
        return NAN
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _Bad(where, f"{json.dumps(value)[:40]} is not a number")
    return float(value)


def _point(value: Any, where: str, size: int) -> list[float]:
    """[lat, lon] or [lat, lon, alt], finite."""
    if not isinstance(value, list) or len(value) < size:
        raise _Bad(where, f"is not a list of {size} numbers")
    out = [_number(v, f"{where}[{i}]", allow_null=False) for i, v in enumerate(value[:size])]
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise _Bad(f"{where}[{i}]", f"{v} is not a finite number")
    return out


# --- reading ---------------------------------------------------------------------------------
@dataclass
class _Flat:
    """An item of the flattened mission, before DO_JUMP targets are mapped."""

    command: int
    frame: int
    params: list[float]
    autocontinue: bool
    jump_id: int | None
    where: str


def _simple(obj: Any, where: str) -> _Flat:
    command = _get(obj, "command", where, int)
    frame = _get(obj, "frame", where, int)
    params = _get(obj, "params", where, list)
    if len(params) != 7:
        raise _Bad(f"{where}.params", f"has {len(params)} values, not 7")
    values = [_number(v, f"{where}.params[{i}]") for i, v in enumerate(params)]
    auto = _get(obj, "autoContinue", where, bool, True)
    jump_id = _get(obj, "doJumpId", where, int, None)
    return _Flat(command, frame, values, auto, jump_id, where)


def _landing(obj: dict, where: str, land_command: int) -> list[_Flat]:
    """A landing pattern's items, regenerated from its geometry as QGC's LandingComplexItem."""
    version = _get(obj, "version", where, int)
    if version == 1:  # separate relative flags; QGC makes both relative when they differ
        loiter_rel = _get(obj, "loiterAltitudeRelative", where, bool)
        land_rel = _get(obj, "landingAltitudeRelative", where, bool)
        relative = loiter_rel if loiter_rel == land_rel else True
    elif version == 2:
        relative = _get(obj, "altitudesAreRelative", where, bool)
    else:
        raise _Bad(f"{where}.version", f"{version} unsupported (1 or 2)")
    key = "landingApproachCoordinate" if "landingApproachCoordinate" in obj else "loiterCoordinate"
    if key not in obj:
        raise _Bad(f"{where}.landingApproachCoordinate", "missing")
    approach = _point(obj[key], f"{where}.{key}", 3)
    land = _point(_get(obj, "landCoordinate", where, list), f"{where}.landCoordinate", 3)
    radius = _get(obj, "loiterRadius", where, float)
    clockwise = _get(obj, "loiterClockwise", where, bool)
    frame = Frame.GLOBAL_RELATIVE_ALT if relative else Frame.GLOBAL
    out = [_Flat(Cmd.DO_LAND_START, Frame.MISSION, [0.0] * 7, True, None, where)]
    if _get(obj, "useDoChangeSpeed", where, bool, False):
        speed = float(int(_get(obj, "finalApproachSpeed", where, float)))  # QGC passes it as an int
        params = [SPEED_TYPE_AIRSPEED, speed, -1.0, 0.0, 0.0, 0.0, 0.0]
        out.append(_Flat(Cmd.DO_CHANGE_SPEED, Frame.MISSION, params, True, None, where))
    if _get(obj, "stopTakingPhotos", where, bool, False):
        out.append(_Flat(Cmd.DO_SET_CAM_TRIGG_DIST, Frame.MISSION, [0.0] * 7, True, None, where))
        out.append(_Flat(Cmd.IMAGE_STOP_CAPTURE, Frame.MISSION, [0.0] + [NAN] * 6, True, None, where))
    if _get(obj, "stopVideoPhotos", where, bool, False):
        out.append(_Flat(Cmd.VIDEO_STOP_CAPTURE, Frame.MISSION, [0.0] + [NAN] * 6, True, None, where))
    if _get(obj, "useLoiterToAlt", where, bool, True):
        signed = radius if clockwise else -radius
        out.append(_Flat(Cmd.NAV_LOITER_TO_ALT, frame, [1.0, signed, 0.0, 1.0, *approach], True, None, where))
    else:
        out.append(_Flat(Cmd.NAV_WAYPOINT, frame, [0.0, 0.0, 0.0, NAN, *approach], True, None, where))
    out.append(_Flat(land_command, frame, [0.0, 0.0, 0.0, 0.0, *land], True, None, where))
    return out


def _complex(obj: dict, where: str) -> list[_Flat]:
    kind = _get(obj, "complexItemType", where, str)
    if kind in TRANSECT_TYPES:
        transect = _get(obj, "TransectStyleComplexItem", where, dict)
        items = _get(transect, "Items", f"{where}.TransectStyleComplexItem", list)
        return [_simple(it, f"{where}.TransectStyleComplexItem.Items[{i}]") for i, it in enumerate(items)]
    if kind in LANDING_TYPES:
        return _landing(obj, where, LANDING_TYPES[kind])
    if kind == "StructureScan":
        raise _Bad(f"{where}.complexItemType", "StructureScan stores no items (QGC regenerates them): unsupported")
    raise _Bad(f"{where}.complexItemType", f"{kind!r} unknown")


def _mission(obj: Any) -> list[MissionItem]:
    version = _get(obj, "version", "mission", int)
    if version != 2:
        raise _Bad("mission.version", f"{version} unsupported (2)")
    home = _point(_get(obj, "plannedHomePosition", "mission", list), "mission.plannedHomePosition", 3)
    flat: list[_Flat] = [_Flat(Cmd.NAV_WAYPOINT, Frame.GLOBAL, [0.0, 0.0, 0.0, 0.0, *home], True, None, "mission")]
    for i, it in enumerate(_get(obj, "items", "mission", list)):
        where = f"mission.items[{i}]"
        kind = _get(it, "type", where, str)
        if kind == "SimpleItem":
            flat.append(_simple(it, where))
        elif kind == "ComplexItem":
            flat.extend(_complex(it, where))
        else:
            raise _Bad(f"{where}.type", f"{kind!r} is neither SimpleItem nor ComplexItem")
    seq_of_jump_id = {f.jump_id: seq for seq, f in enumerate(flat) if f.jump_id is not None}
    items = []
    for seq, f in enumerate(flat):
        params = list(f.params)
        if f.command == Cmd.DO_JUMP:
            target = params[0]
            if not (math.isfinite(target) and target.is_integer() and int(target) in seq_of_jump_id):
                raise _Bad(f"{f.where}.params[0]", f"DO_JUMP to doJumpId {target:g}: no item has it")
            params[0] = float(seq_of_jump_id[int(target)])
        try:
            items.append(item_from_values(seq, f.command, f.frame, params, 0, int(f.autocontinue)))
        except FieldError as err:
            raise _Bad(f"{f.where}.params[{err.param}] ({err.name})", err.detail) from None
    return items


def _fence(obj: Any) -> list[MissionItem]:
    version = _get(obj, "version", "geoFence", int)
    if version != 2:
        raise _Bad("geoFence.version", f"{version} unsupported (2)")
    rows: list[tuple[int, float, list[float], int]] = []  # command, param1, [lat, lon, alt], frame
    for i, poly in enumerate(_get(obj, "polygons", "geoFence", list, [])):
        where = f"geoFence.polygons[{i}]"
        vertices = _get(poly, "polygon", where, list)
        if len(vertices) < 3:
            raise _Bad(f"{where}.polygon", f"has {len(vertices)} vertices (3 or more)")
        command = FENCE_POLYGON_INCLUSION if _get(poly, "inclusion", where, bool) else FENCE_POLYGON_EXCLUSION
        for k, v in enumerate(vertices):
            rows.append((command, float(len(vertices)), [*_point(v, f"{where}.polygon[{k}]", 2), 0.0], Frame.GLOBAL))
    for i, circ in enumerate(_get(obj, "circles", "geoFence", list, [])):
        where = f"geoFence.circles[{i}]"
        circle = _get(circ, "circle", where, dict)
        centre = _point(_get(circle, "center", f"{where}.circle", list), f"{where}.circle.center", 2)
        radius = _number(_get(circle, "radius", f"{where}.circle", float), f"{where}.circle.radius", False)
        if not (math.isfinite(radius) and radius > 0):
            raise _Bad(f"{where}.circle.radius", f"{radius:g} is not a positive number")
        command = FENCE_CIRCLE_INCLUSION if _get(circ, "inclusion", where, bool) else FENCE_CIRCLE_EXCLUSION
        rows.append((command, radius, [*centre, 0.0], Frame.GLOBAL))
    if "breachReturn" in obj:
        point = _point(obj["breachReturn"], "geoFence.breachReturn", 3)
        rows.append((FENCE_RETURN_POINT, 0.0, point, Frame.GLOBAL_RELATIVE_ALT))
    try:
        return [item_from_values(i, c, fr, [p1, 0.0, 0.0, 0.0, *pt]) for i, (c, p1, pt, fr) in enumerate(rows)]
    except FieldError as err:
        raise _Bad("geoFence", str(err)) from None


def _rally(obj: Any) -> list[MissionItem]:
    version = _get(obj, "version", "rallyPoints", int)
    if version != 2:
        raise _Bad("rallyPoints.version", f"{version} unsupported (2)")
    items = []
    for i, p in enumerate(_get(obj, "points", "rallyPoints", list, [])):
        point = _point(p, f"rallyPoints.points[{i}]", 3)
        try:
            items.append(item_from_values(i, RALLY_POINT, Frame.GLOBAL_RELATIVE_ALT, [0.0] * 4 + point))
        except FieldError as err:
            raise _Bad(f"rallyPoints.points[{i}][{err.param - 4}]", err.detail) from None
    return items


def parse_plan(text: str) -> Plan:
    """A Plan from a .plan file's text; raises _Bad (path: problem)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise _Bad(f"line {err.lineno} column {err.colno}", f"not JSON ({err.msg})") from None
    if _get(doc, "fileType", "", str) != "Plan":
        raise _Bad("fileType", f"{doc['fileType']!r} is not 'Plan'")
    version = _get(doc, "version", "", int)
    if version != 1:
        raise _Bad("version", f"{version} unsupported (1)")
    mission_obj = _get(doc, "mission", "", dict)
    fence = _fence(doc["geoFence"]) if "geoFence" in doc else []
    rally = _rally(doc["rallyPoints"]) if "rallyPoints" in doc else []
    return Plan(
        tuple(_mission(mission_obj)),
        tuple(fence),
        tuple(rally),
        float(_get(mission_obj, "cruiseSpeed", "mission", float, 15.0)),
        float(_get(mission_obj, "hoverSpeed", "mission", float, 5.0)),
    )


def _text(path: Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8-sig")  # a BOM some editors write
    except UnicodeDecodeError:
        raise MissionError(f"{path}: not a text file") from None


def read_plan(path: Path) -> Plan:
    try:
        return parse_plan(_text(path))
    except _Bad as err:
        raise MissionError(f"{path}: {err}") from None


def read_mission_file(path: Path) -> Plan:
    """A ``.plan`` or a QGC WPL 110 file (told apart by their first characters) as a Plan."""
    text = _text(path)
    if text.startswith("QGC WPL"):
        return Plan(tuple(read_wpl(path)))
    if text.lstrip().startswith("{"):
        return read_plan(path)
    raise MissionError(f"{path}:1: neither a 'QGC WPL 110' file nor a QGC .plan (JSON)")


# --- writing ---------------------------------------------------------------------------------
def _nan_to_null(values: list[float]) -> list[float | None]:
    return [None if not math.isfinite(v) else (int(v) if v == int(v) else v) for v in values]


def _params(it: MissionItem) -> list[float]:
    return [it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m]


def _simple_json(it: MissionItem) -> dict:
    return {
        "autoContinue": bool(it.autocontinue),
        "command": it.command,
        "doJumpId": it.seq,
        "frame": FLOAT_FRAME.get(it.frame, it.frame),
        "params": _nan_to_null(_params(it)),
        "type": "SimpleItem",
    }


def _zeros(it: MissionItem, first: int = 0) -> bool:
    return all(v == 0 for v in _params(it)[first:])


def _stop_capture(it: MissionItem, command: int) -> bool:
    """QGC's stop item: param1 0, the others reserved (NaN, or 0 where the _INT x/y hold them)."""
    return it.command == command and it.param1 == 0 and all(math.isnan(v) or v == 0 for v in _params(it)[1:])


def _landing_at(items: tuple[MissionItem, ...], i: int) -> tuple[dict, int] | None:
    """The landing pattern starting at items[i] (QGC's shape), as its ComplexItem and the
    number of items it spans, or None."""
    if items[i].command != Cmd.DO_LAND_START or not _zeros(items[i]):
        return None
    j = i + 1
    speed = None
    if j < len(items) and items[j].command == Cmd.DO_CHANGE_SPEED:
        s = items[j]
        if s.param1 == SPEED_TYPE_AIRSPEED and s.param2 >= -2 and s.param3 == -1 and s.param4 == 0:
            speed, j = s.param2, j + 1
    photos = (
        j + 1 < len(items)
        and items[j].command == Cmd.DO_SET_CAM_TRIGG_DIST
        and _zeros(items[j])
        and _stop_capture(items[j + 1], Cmd.IMAGE_STOP_CAPTURE)
    )
    j += 2 if photos else 0
    video = j < len(items) and _stop_capture(items[j], Cmd.VIDEO_STOP_CAPTURE)
    j += 1 if video else 0
    if j + 1 >= len(items):
        return None
    approach, land = items[j], items[j + 1]
    kind = next((k for k, c in LANDING_TYPES.items() if c == land.command), None)
    relative_frames = (Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT)
    absolute_frames = (Frame.GLOBAL, Frame.GLOBAL_INT)
    if kind is None or land.frame not in relative_frames + absolute_frames or approach.frame != land.frame:
        return None
    if not (land.param1 == land.param2 == land.param3 == land.param4 == 0):
        return None
    if approach.command == Cmd.NAV_LOITER_TO_ALT:
        if approach.param1 not in (0.0, 1.0) or approach.param3 != 0 or approach.param4 != 1 or approach.param2 == 0:
            return None
        loiter = True
    elif approach.command == Cmd.NAV_WAYPOINT:
        if not (approach.param1 == approach.param2 == approach.param3 == 0 and math.isnan(approach.param4)):
            return None
        loiter = False
    else:
        return None
    pattern = {
        "altitudesAreRelative": land.frame in relative_frames,
        "complexItemType": kind,
        "landCoordinate": [land.lat_deg, land.lon_deg, land.alt_m],
        "landingApproachCoordinate": [approach.lat_deg, approach.lon_deg, approach.alt_m],
        "loiterClockwise": approach.param2 > 0 if loiter else True,
        "loiterRadius": abs(approach.param2) if loiter else 0.0,
        "stopTakingPhotos": photos,
        "stopVideoPhotos": video,
        "type": "ComplexItem",
        "useDoChangeSpeed": speed is not None,
        "finalApproachSpeed": speed if speed is not None else 0.0,
        "useLoiterToAlt": loiter,
        "valueSetIsDistance": False,
        "version": 2,
    }
    return pattern, j + 2 - i


def _mission_json(items: tuple[MissionItem, ...]) -> list[dict]:
    targets = {int(it.param1) for it in items if it.command == Cmd.DO_JUMP}
    out: list[dict] = []
    i = 1
    while i < len(items):
        found = _landing_at(items, i)
        if found is not None and not targets & set(range(i, i + found[1])):
            out.append(found[0])
            i += found[1]
            continue
        out.append(_simple_json(items[i]))
        i += 1
    return out


def _fence_json(items: tuple[MissionItem, ...]) -> dict:
    polygons: list[dict] = []
    circles: list[dict] = []
    doc: dict[str, Any] = {"circles": circles, "polygons": polygons, "version": 2}
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION):
            n = max(int(it.param1), 1)
            vertices = [[v.lat_deg, v.lon_deg] for v in items[i : i + n]]
            polygons.append({"inclusion": it.command == FENCE_POLYGON_INCLUSION, "polygon": vertices, "version": 1})
            i += n
            continue
        if it.command in (FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION):
            circle = {"center": [it.lat_deg, it.lon_deg], "radius": it.param1}
            circles.append({"circle": circle, "inclusion": it.command == FENCE_CIRCLE_INCLUSION, "version": 1})
        elif it.command == FENCE_RETURN_POINT:
            doc["breachReturn"] = [it.lat_deg, it.lon_deg, it.alt_m]
        i += 1
    return doc


def plan_json(plan: Plan) -> dict:
    home = plan.mission[0] if plan.mission else None
    return {
        "fileType": "Plan",
        "geoFence": _fence_json(plan.fence),
        "groundStation": "QGroundControl",  # QGC's loader asks for it
        "mission": {
            "cruiseSpeed": plan.cruise_speed_mps,
            "firmwareType": FIRMWARE_ARDUPILOT,
            "hoverSpeed": plan.hover_speed_mps,
            "items": _mission_json(plan.mission),
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m] if home else [0.0, 0.0, 0.0],
            "vehicleType": VEHICLE_FIXED_WING,
            "version": 2,
        },
        "rallyPoints": {"points": [[r.lat_deg, r.lon_deg, r.alt_m] for r in plan.rally], "version": 2},
        "version": 1,
    }


def write_plan(path: Path, plan: Plan) -> None:
    write_atomic(path, json.dumps(plan_json(plan), indent=4) + "\n")


def is_plan_path(path: Path) -> bool:
    return Path(path).suffix.lower() == ".plan"


def write_mission_file(path: Path, plan: Plan) -> list[str]:
    """Write ``plan`` as its suffix says (.plan, else QGC WPL 110); returns what the format
    could not carry (a WPL file holds the mission only)."""
    if is_plan_path(path):
        write_plan(path, plan)
        return []
    write_wpl(path, plan.mission)
    left: list[str] = []
    if plan.fence:
        left.append(f"{len(plan.fence)} fence items")
    if plan.rally:
        left.append(f"{len(plan.rally)} rally points")
    return left
