"""Missions: items as the MAVLink mission protocol carries them, validation, QGC WPL 110 files.

An item keeps MISSION_ITEM_INT's fields (lat/lon in degE7, altitude in metres, in the item's
frame: above home in a RELATIVE_ALT frame, above mean sea level in a GLOBAL one; a terrain
frame is refused, there is no terrain data). ``alt_above_home`` is the one conversion every
altitude that arrives in a frame goes through (mission items, commands, rally points), against
the home of the moment. Supported
commands are the ones the navigator flies; anything else, an unsupported frame or an
out-of-range value is refused with a reason and a MAV_MISSION_RESULT code, and the
previous mission stays. Item 0 is home, as QGroundControl and MAVProxy send it.
This module knows the numeric MAVLink codes (they are the mission's data) but no
MAVLink library: the adapter converts messages to items.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from autopilot.atomic_file import write_atomic

__all__ = [
    "MissionItem",
    "Mission",
    "MissionError",
    "NAV_COMMANDS",
    "Cmd",
    "Frame",
    "Result",
    "position_problem",
    "frame_problem",
    "alt_above_home",
    "ALT_RANGE_M",
    "read_wpl",
    "write_wpl",
]


class Cmd:
    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_LAND_START = 189


class Frame:
    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class Result:
    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


NAV_COMMANDS = {
    Cmd.NAV_WAYPOINT,
    Cmd.NAV_LOITER_UNLIM,
    Cmd.NAV_LOITER_TURNS,
    Cmd.NAV_LOITER_TIME,
    Cmd.NAV_RETURN_TO_LAUNCH,
    Cmd.NAV_TAKEOFF,
    Cmd.NAV_LAND,
}
YAW_MAY_BE_NAN = {Cmd.NAV_WAYPOINT, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND}  # param4, as ArduPilot's AP_Mission
NO_POSITION = {Cmd.NAV_RETURN_TO_LAUNCH, Cmd.NAV_TAKEOFF}  # NAV items flown without their lat/lon
SUPPORTED = NAV_COMMANDS | {Cmd.DO_JUMP, Cmd.DO_CHANGE_SPEED, Cmd.DO_SET_HOME, Cmd.DO_LAND_START}
AMSL_FRAMES = {Frame.GLOBAL, Frame.GLOBAL_INT}
RELATIVE_FRAMES = {Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT}
POSITION_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES
MAX_ITEMS = 500
ALT_RANGE_M = (-100.0, 5000.0)  # any commanded altitude, relative to home or AMSL
_NAMES = {
    16: "WAYPOINT",
    17: "LOITER_UNLIM",
    18: "LOITER_TURNS",
    19: "LOITER_TIME",
    20: "RETURN_TO_LAUNCH",
    21: "LAND",
    22: "TAKEOFF",
    177: "DO_JUMP",
    178: "DO_CHANGE_SPEED",
    179: "DO_SET_HOME",
    189: "DO_LAND_START",
}


def position_problem(lat_deg: float, lon_deg: float, alt_m: float) -> str | None:
    """Why a commanded position cannot be flown (mission item, reposition, home), or None."""
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and math.isfinite(alt_m)):
        return "position is not finite"
    if not -90.0 <= lat_deg <= 90.0:
        return f"latitude {lat_deg:g} outside -90..90"
    if not -180.0 <= lon_deg <= 180.0:
        return f"longitude {lon_deg:g} outside -180..180"
    if lat_deg == 0.0 and lon_deg == 0.0:
        return "position 0, 0 (no position)"
    lo, hi = ALT_RANGE_M
    if not lo <= alt_m <= hi:
        return f"altitude {alt_m:g} m outside {lo:g}..{hi:g}"
    return None


def frame_problem(frame: int) -> str | None:
    """Why a position in ``frame`` cannot be flown, or None (GLOBAL and GLOBAL_RELATIVE_ALT,
    float or int)."""
    if frame in TERRAIN_FRAMES:
        return f"frame {frame}: no terrain data"
    if frame not in POSITION_FRAMES:
        return f"frame {frame} unsupported for a position"
    return None


def alt_above_home(frame: int, alt_m: float, home_alt_m: float) -> float:
    """An altitude given in a position frame (``frame_problem`` is None) as metres above home."""
    return alt_m - home_alt_m if frame in AMSL_FRAMES else alt_m


class MissionError(ValueError):
    """A mission or an item was refused; ``result`` is the MAV_MISSION_RESULT code."""

    def __init__(self, message: str, result: int = Result.INVALID, seq: int | None = None) -> None:
        super().__init__(message)
        self.result = result
        self.seq = seq


@dataclass(frozen=True, slots=True)
class MissionItem:
    seq: int
    command: int
    frame: int = Frame.GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_e7: int = 0
    lon_e7: int = 0
    alt_m: float = 0.0
    current: int = 0
    autocontinue: int = 1

    @property
    def lat_deg(self) -> float:
        return self.lat_e7 * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.lon_e7 * 1e-7

    @property
    def has_position(self) -> bool:
        """A position item: a NAV item but RTL and TAKEOFF (its lat/lon are ignored, as
        ArduPlane's: it climbs on its heading), or a DO_SET_HOME that is not "here"."""
        if self.command == Cmd.DO_SET_HOME:
            return self.param1 != 1.0
        if self.command == Cmd.DO_LAND_START:  # a marker; its position, when it has one, says where
            return not (self.lat_e7 == 0 and self.lon_e7 == 0)
        return self.command in NAV_COMMANDS and self.command not in NO_POSITION

    def describe(self) -> str:
        name = _NAMES.get(self.command, str(self.command))
        if self.has_position:
            return f"{name:16} {self.lat_deg:.7f} {self.lon_deg:.7f} {self.alt_m:.1f} m p1={self.param1:g}"
        return f"{name:16} p1={self.param1:g} p2={self.param2:g}"

    def validate_home(self) -> None:
        """Item 0 is home as a ground station sends it: a finite NAV_WAYPOINT in range (0, 0
        allowed: the vehicle replaces it with its own home)."""
        if self.command != Cmd.NAV_WAYPOINT:
            raise MissionError(f"item 0 (home): command {self.command} is not a waypoint", Result.UNSUPPORTED, 0)
        for name in ("param1", "param2", "param3", "param4", "alt_m"):
            if not math.isfinite(getattr(self, name)):
                raise MissionError(f"item 0 (home): {name} is not finite", Result.INVALID, 0)
        if not (-90e7 <= self.lat_e7 <= 90e7 and -180e7 <= self.lon_e7 <= 180e7):
            raise MissionError("item 0 (home): position out of range", Result.INVALID_PARAM5_X, 0)

    def validate(self, count: int) -> None:
        """Raise MissionError (with the MAV_MISSION_RESULT) if the item cannot be flown."""
        where = f"item {self.seq}"
        if self.seq == 0:
            self.validate_home()
            return
        if self.command not in SUPPORTED:
            raise MissionError(f"{where}: command {self.command} is not supported", Result.UNSUPPORTED, self.seq)
        for name in ("param1", "param2", "param3", "param4", "alt_m"):
            value = getattr(self, name)
            if name == "param4" and math.isnan(value) and self.command in YAW_MAY_BE_NAN:
                continue
            if not math.isfinite(value):
                raise MissionError(f"{where}: {name} is not finite", Result.INVALID, self.seq)
        if self.command == Cmd.NAV_TAKEOFF:
            problem = frame_problem(self.frame)  # its altitude's frame
            if problem:
                raise MissionError(f"{where}: {problem}", Result.UNSUPPORTED_FRAME, self.seq)
            if not 0.0 <= self.alt_m <= ALT_RANGE_M[1]:
                raise MissionError(f"{where}: takeoff altitude {self.alt_m} m invalid", Result.INVALID_PARAM7, self.seq)
            if not -90.0 <= self.param1 <= 90.0:
                raise MissionError(f"{where}: pitch {self.param1} deg invalid", Result.INVALID_PARAM1, self.seq)
        if self.command == Cmd.NAV_LAND and not 0.0 <= self.param1 <= ALT_RANGE_M[1]:
            raise MissionError(f"{where}: abort altitude {self.param1} m invalid", Result.INVALID_PARAM1, self.seq)
        if self.command == Cmd.DO_SET_HOME and self.param1 not in (0.0, 1.0):
            raise MissionError(f"{where}: param1 {self.param1:g}: 1 (here) or 0", Result.INVALID_PARAM1, self.seq)
        if self.has_position:
            problem = frame_problem(self.frame)
            if problem:
                raise MissionError(f"{where}: {problem}", Result.UNSUPPORTED_FRAME, self.seq)
            if not -90e7 <= self.lat_e7 <= 90e7 or (self.lat_e7 == 0 and self.lon_e7 == 0 and self.seq > 0):
                raise MissionError(f"{where}: latitude {self.lat_deg} invalid", Result.INVALID_PARAM5_X, self.seq)
            if not -180e7 <= self.lon_e7 <= 180e7:
                raise MissionError(f"{where}: longitude {self.lon_deg} invalid", Result.INVALID_PARAM6_Y, self.seq)
            if not ALT_RANGE_M[0] <= self.alt_m <= ALT_RANGE_M[1]:
                raise MissionError(
                    f"{where}: altitude {self.alt_m} m outside {ALT_RANGE_M[0]:g}..{ALT_RANGE_M[1]:g}",
                    Result.INVALID_PARAM7,
                    self.seq,
                )
        if self.command == Cmd.NAV_LOITER_TURNS and not 0 < self.param1 <= 255:
            raise MissionError(f"{where}: turns {self.param1} outside 1..255", Result.INVALID_PARAM1, self.seq)
        if self.command == Cmd.NAV_LOITER_TIME and not 0 <= self.param1 <= 86400:
            raise MissionError(f"{where}: time {self.param1} s outside 0..86400", Result.INVALID_PARAM1, self.seq)
        if self.command in (Cmd.NAV_LOITER_UNLIM, Cmd.NAV_LOITER_TURNS, Cmd.NAV_LOITER_TIME):
            radius = self.param3 if self.command != Cmd.NAV_LOITER_UNLIM else self.param3
            if abs(radius) > 5000:
                raise MissionError(f"{where}: loiter radius {radius} m too large", Result.INVALID_PARAM3, self.seq)
        if self.command == Cmd.DO_JUMP:
            if not 0 <= self.param1 < count or int(self.param1) != self.param1:
                raise MissionError(
                    f"{where}: jump target {self.param1} outside the mission", Result.INVALID_PARAM1, self.seq
                )
            if int(self.param1) == self.seq:
                raise MissionError(f"{where}: DO_JUMP to itself", Result.INVALID_PARAM1, self.seq)
            if not -1 <= self.param2 <= 1000 or int(self.param2) != self.param2:
                raise MissionError(f"{where}: repeat count {self.param2} invalid", Result.INVALID_PARAM2, self.seq)
        if self.command == Cmd.DO_CHANGE_SPEED and not (-1 <= self.param2 <= 60):
            raise MissionError(f"{where}: speed {self.param2} m/s invalid", Result.INVALID_PARAM2, self.seq)


def _check_jump_cycles(items: list[MissionItem]) -> None:
    """Refuse a DO_JUMP chain that comes back to itself without a NAV item to fly in between:
    at run time it would never reach a waypoint (the runner's walk is bounded as well)."""
    for start, item in enumerate(items):
        if item.command != Cmd.DO_JUMP:
            continue
        visited = {start}
        j = int(item.param1)
        for _ in range(len(items) + 1):
            if j >= len(items) or items[j].command in NAV_COMMANDS:
                break
            if items[j].command == Cmd.DO_JUMP:
                if j in visited:
                    raise MissionError(
                        f"item {start}: DO_JUMP cycle through item {j} with no waypoint", Result.INVALID_PARAM1, start
                    )
                visited.add(j)
                j = int(items[j].param1)
            else:
                j += 1


@dataclass(frozen=True)
class Mission:
    items: tuple[MissionItem, ...] = ()

    @classmethod
    def from_items(cls, items: list[MissionItem]) -> Mission:
        if len(items) > MAX_ITEMS:
            raise MissionError(f"{len(items)} items exceed the {MAX_ITEMS}-item store", Result.NO_SPACE)
        for i, item in enumerate(items):
            if item.seq != i:
                raise MissionError(f"item at position {i} has seq {item.seq}", Result.INVALID_SEQUENCE, i)
            item.validate(len(items))
        _check_jump_cycles(items)
        return cls(tuple(items))

    def __len__(self) -> int:
        return len(self.items)

    @classmethod
    def load_wpl(cls, path: Path) -> Mission:
        items = read_wpl(path)
        try:
            return cls.from_items(items)
        except MissionError as err:
            raise MissionError(f"{path}: {err}", err.result, err.seq) from None

    def save_wpl(self, path: Path) -> None:
        write_wpl(path, self.items)

    def with_home(self, lat_deg: float, lon_deg: float, alt_m: float) -> Mission:
        if not self.items:
            return self
        home = replace(self.items[0], lat_e7=int(round(lat_deg * 1e7)), lon_e7=int(round(lon_deg * 1e7)), alt_m=alt_m)
        return Mission((home, *self.items[1:]))


# --- QGC WPL 110 (missions, and the fence and rally files MAVProxy writes) --------------------
_FLOAT_FRAME = {
    Frame.GLOBAL_INT: Frame.GLOBAL,
    Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
    Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT,
}
_INT_FRAME = {v: k for k, v in _FLOAT_FRAME.items()}


def read_wpl(path: Path) -> list[MissionItem]:
    """The items of a QGC WPL 110 file (not validated: the store they go to checks them)."""
    try:
        lines = Path(path).read_text().splitlines()
    except UnicodeDecodeError:
        raise MissionError(f"{path}: not a text file") from None
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise MissionError(f"{path}: first line must be 'QGC WPL 110'")
    items = []
    for lineno, line in enumerate(lines[1:], 2):
        if not line.strip() or line.startswith("#"):
            continue
        f = line.split("\t") if "\t" in line else line.split()
        if len(f) != 12:
            raise MissionError(f"{path}:{lineno}: expected 12 fields, got {len(f)}")
        try:
            seq, current, frame, command = int(f[0]), int(f[1]), int(f[2]), int(f[3])
            p1, p2, p3, p4, lat, lon, alt = (float(x) for x in f[4:11])
            autocontinue = int(float(f[11]))
        except ValueError as err:
            raise MissionError(f"{path}:{lineno}: {err}") from None
        items.append(
            MissionItem(
                seq,
                command,
                _INT_FRAME.get(frame, frame),
                p1,
                p2,
                p3,
                p4,
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                alt,
                current,
                autocontinue,
            )
        )
    return items


def write_wpl(path: Path, items: tuple[MissionItem, ...] | list[MissionItem]) -> None:
    rows = ["QGC WPL 110"]
    for it in items:
        rows.append(
            "\t".join(
                [
                    str(it.seq),
                    str(it.current),
                    str(_FLOAT_FRAME.get(it.frame, it.frame)),
                    str(it.command),
                    *(f"{v:.8f}" for v in (it.param1, it.param2, it.param3, it.param4)),
                    f"{it.lat_deg:.8f}",
                    f"{it.lon_deg:.8f}",
                    f"{it.alt_m:.6f}",
                    str(it.autocontinue),
                ]
            )
        )
    write_atomic(path, "\n".join(rows) + "\n")
