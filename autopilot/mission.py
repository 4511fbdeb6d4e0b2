"""Missions: items as the MAVLink mission protocol carries them, validation, QGC WPL 110 files.

An item keeps MISSION_ITEM_INT's fields (lat/lon in degE7, altitude in metres, in the item's
frame: above home in a RELATIVE_ALT frame, above mean sea level in a GLOBAL one; a terrain
frame is refused, there is no terrain data). ``alt_above_home`` is the one conversion every
altitude that arrives in a frame goes through (mission items, commands, rally points), against
the home of the moment. An item may carry any command (``Cmd`` numbers ArduPlane's set and
the other vehicles' ones, so a refusal names them); the supported commands are the ones the
navigator flies; anything else, an unsupported frame or an out-of-range value is refused
with a reason and a MAV_MISSION_RESULT code, and the previous mission stays. Item 0 is home,
as QGroundControl and MAVProxy send it. A WPL file is read as pymavlink's mavwp and
ArduPilot read it, and a value it cannot carry is refused naming the line and the field.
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
    "LOITER_COMMANDS",
    "CONDITION_COMMANDS",
    "DO_COMMANDS",
    "POSITION_COMMANDS",
    "COMMAND_NAMES",
    "MAX_ITEMS",
    "Cmd",
    "command_name",
    "no_space_text",
    "Frame",
    "Result",
    "position_problem",
    "frame_problem",
    "alt_above_home",
    "ALT_RANGE_M",
    "read_wpl",
    "write_wpl",
    "item_from_values",
    "FieldError",
    "FLOAT_FRAME",
]


class Cmd:
    """MAV_CMD numbers of the commands a mission item may carry: ArduPlane's set, and the
    other vehicles' ones a ground station sends (so a refusal can name them). Which of them
    the vehicle flies is ``SUPPORTED``; the model carries all of them."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_CONTINUE_AND_CHANGE_ALT = 30
    NAV_LOITER_TO_ALT = 31
    NAV_SPLINE_WAYPOINT = 82
    NAV_ALTITUDE_WAIT = 83
    NAV_VTOL_TAKEOFF = 84
    NAV_VTOL_LAND = 85
    NAV_GUIDED_ENABLE = 92
    NAV_DELAY = 93
    NAV_PAYLOAD_PLACE = 94
    CONDITION_DELAY = 112
    CONDITION_CHANGE_ALT = 113
    CONDITION_DISTANCE = 114
    CONDITION_YAW = 115
    DO_SET_MODE = 176
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_SET_RELAY = 181
    DO_REPEAT_RELAY = 182
    DO_SET_SERVO = 183
    DO_REPEAT_SERVO = 184
    DO_RETURN_PATH_START = 188
    DO_LAND_START = 189
    DO_GO_AROUND = 191
    DO_PAUSE_CONTINUE = 193
    DO_SET_REVERSE = 194
    DO_SET_ROI_LOCATION = 195
    DO_SET_ROI_NONE = 197
    DO_SET_ROI = 201
    DO_DIGICAM_CONFIGURE = 202
    DO_DIGICAM_CONTROL = 203
    DO_MOUNT_CONTROL = 205
    DO_SET_CAM_TRIGG_DIST = 206
    DO_FENCE_ENABLE = 207
    DO_PARACHUTE = 208
    DO_INVERTED_FLIGHT = 210
    DO_GRIPPER = 211
    DO_AUTOTUNE_ENABLE = 212
    NAV_SET_YAW_SPEED = 213
    DO_SET_RESUME_REPEAT_DIST = 215
    DO_SPRAYER = 216
    DO_SEND_SCRIPT_MESSAGE = 217
    DO_AUX_FUNCTION = 218
    DO_GUIDED_LIMITS = 222
    DO_ENGINE_CONTROL = 223
    JUMP_TAG = 600
    DO_JUMP_TAG = 601
    DO_GIMBAL_MANAGER_PITCHYAW = 1000
    IMAGE_START_CAPTURE = 2000
    IMAGE_STOP_CAPTURE = 2001
    VIDEO_START_CAPTURE = 2500
    VIDEO_STOP_CAPTURE = 2501
    DO_VTOL_TRANSITION = 3000
    CONDITION_GATE = 4501
    DO_WINCH = 42600
    NAV_SCRIPT_TIME = 42702
    NAV_ATTITUDE_TIME = 42703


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
    Cmd.NAV_LOITER_TO_ALT,
    Cmd.NAV_CONTINUE_AND_CHANGE_ALT,
    Cmd.NAV_DELAY,
}
LOITER_COMMANDS = {Cmd.NAV_LOITER_UNLIM, Cmd.NAV_LOITER_TURNS, Cmd.NAV_LOITER_TIME, Cmd.NAV_LOITER_TO_ALT}
# NAV items flown without their lat/lon (a takeoff climbs on its heading, a change of altitude
# keeps the course, a delay waits where it is)
NO_POSITION = {Cmd.NAV_RETURN_TO_LAUNCH, Cmd.NAV_TAKEOFF, Cmd.NAV_CONTINUE_AND_CHANGE_ALT, Cmd.NAV_DELAY}
CONDITION_COMMANDS = {Cmd.CONDITION_DELAY, Cmd.CONDITION_DISTANCE}
# the DO items the mission runs (AP_Mission's and ArduPlane's set for a plane without autotune)
DO_COMMANDS = {
    Cmd.DO_JUMP,
    Cmd.DO_CHANGE_SPEED,
    Cmd.DO_SET_HOME,
    Cmd.DO_LAND_START,
    Cmd.DO_GO_AROUND,
    Cmd.JUMP_TAG,
    Cmd.DO_JUMP_TAG,
    Cmd.DO_SET_SERVO,
    Cmd.DO_REPEAT_SERVO,
    Cmd.DO_SET_RELAY,
    Cmd.DO_REPEAT_RELAY,
    Cmd.DO_SET_CAM_TRIGG_DIST,
    Cmd.DO_DIGICAM_CONTROL,
    Cmd.IMAGE_START_CAPTURE,
    Cmd.IMAGE_STOP_CAPTURE,
    Cmd.DO_FENCE_ENABLE,
    Cmd.DO_SET_RESUME_REPEAT_DIST,
}
SUPPORTED = NAV_COMMANDS | CONDITION_COMMANDS | DO_COMMANDS
# QGroundControl writes IMAGE_STOP_CAPTURE's unused parameters as NaN (null); they are read as 0
NAN_PARAMS_AS_ZERO = {Cmd.IMAGE_STOP_CAPTURE}
AMSL_FRAMES = {Frame.GLOBAL, Frame.GLOBAL_INT}
RELATIVE_FRAMES = {Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {Frame.GLOBAL_TERRAIN_ALT, Frame.GLOBAL_TERRAIN_ALT_INT}
POSITION_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES
MAX_ITEMS = 2000  # home included: ArduPlane on a board with storage holds hundreds to thousands
ALT_RANGE_M = (-100.0, 5000.0)  # any commanded altitude, relative to home or AMSL
COMMAND_NAMES = {v: k.removeprefix("NAV_") for k, v in vars(Cmd).items() if k.isupper()}
# commands whose lat/lon is a place (ArduPlane reads it as one); the others' x/y are plain
# parameters, and a file may leave them NaN (QGC writes null), read as 0
POSITION_COMMANDS = {
    Cmd.NAV_WAYPOINT,
    Cmd.NAV_LOITER_UNLIM,
    Cmd.NAV_LOITER_TURNS,
    Cmd.NAV_LOITER_TIME,
    Cmd.NAV_LAND,
    Cmd.NAV_LOITER_TO_ALT,
    Cmd.NAV_SPLINE_WAYPOINT,
    Cmd.NAV_VTOL_LAND,
    Cmd.NAV_PAYLOAD_PLACE,
    Cmd.DO_SET_ROI_LOCATION,
    Cmd.DO_SET_ROI,
}


# p4 is a yaw these may leave NaN ("unset"); any other NaN parameter is refused, as AP_Mission
YAW_NAN_COMMANDS = {Cmd.NAV_WAYPOINT, Cmd.NAV_LAND, Cmd.NAV_TAKEOFF}


def command_name(command: int) -> str:
    """``cmd 84 (VTOL_TAKEOFF)``, or ``cmd N`` for a number MAVLink does not name here."""
    name = COMMAND_NAMES.get(command)
    return f"cmd {command} ({name})" if name else f"cmd {command}"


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


def no_space_text(count: int, capacity: int = MAX_ITEMS) -> str:
    """The NO_SPACE refusal, with the limit (the mission's counts home)."""
    return f"{count} items exceed the store of {capacity}"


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
        if self.loiter_here:
            return False
        return self.command in NAV_COMMANDS and self.command not in NO_POSITION

    @property
    def loiter_here(self) -> bool:
        """A loiter at lat/lon 0, 0: ArduPlane loiters where the aircraft is when it starts
        (and at its altitude when the relative altitude is 0 too)."""
        return self.command in LOITER_COMMANDS and self.lat_e7 == 0 and self.lon_e7 == 0

    def describe(self) -> str:
        name = COMMAND_NAMES.get(self.command, str(self.command))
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
            raise MissionError(f"{where}: {command_name(self.command)} is not supported", Result.UNSUPPORTED, self.seq)
        for name in ("param1", "param2", "param3", "param4", "alt_m"):
            if name == "param4" and self.command in YAW_NAN_COMMANDS and math.isnan(self.param4):
                continue  # the yaw, unset (QGroundControl sends NaN), as ArduPilot allows
            if self.command in NAN_PARAMS_AS_ZERO and math.isnan(getattr(self, name)):
                continue  # parameters the command does not read
            if not math.isfinite(getattr(self, name)):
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
        if self.loiter_here or self.command == Cmd.NAV_CONTINUE_AND_CHANGE_ALT:
            problem = frame_problem(self.frame)  # its altitude's frame
            if problem:
                raise MissionError(f"{where}: {problem}", Result.UNSUPPORTED_FRAME, self.seq)
            if not ALT_RANGE_M[0] <= self.alt_m <= ALT_RANGE_M[1]:
                raise MissionError(f"{where}: altitude {self.alt_m} m invalid", Result.INVALID_PARAM7, self.seq)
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
        if self.command == Cmd.DO_CHANGE_SPEED and not (-2 <= self.param2 <= 60):
            raise MissionError(f"{where}: speed {self.param2} m/s invalid", Result.INVALID_PARAM2, self.seq)
        self._validate_params(where)

    def _validate_params(self, where: str) -> None:
        """The parameters ArduPlane reads, in the ranges it stores them in."""
        c, seq = self.command, self.seq

        def refuse(text: str, result: int) -> None:
            raise MissionError(f"{where}: {text}", result, seq)

        if c == Cmd.NAV_WAYPOINT:
            if not 0 <= self.param2 <= 255:
                refuse(f"acceptance radius {self.param2:g} m outside 0..255", Result.INVALID_PARAM2)
            if not 0 <= self.param3 <= 255:
                refuse(f"pass-by distance {self.param3:g} m outside 0..255", Result.INVALID_PARAM3)
        if c == Cmd.NAV_LOITER_TO_ALT and abs(self.param2) > 5000:
            refuse(f"loiter radius {self.param2:g} m too large", Result.INVALID_PARAM2)
        if c == Cmd.NAV_CONTINUE_AND_CHANGE_ALT and self.param1 not in (0.0, 1.0, 2.0):
            refuse(f"p1 {self.param1:g}: 0 (either), 1 (climb) or 2 (descend)", Result.INVALID_PARAM1)
        if c in (Cmd.NAV_DELAY, Cmd.CONDITION_DELAY) and not 0 <= self.param1 <= 86400:
            # NAV_DELAY's p1 -1 (a time of day in p2..p4) needs a UTC clock the vehicle does not keep
            refuse(f"delay {self.param1:g} s outside 0..86400", Result.INVALID_PARAM1)
        if c == Cmd.DO_SET_RESUME_REPEAT_DIST and not 0 <= self.param1 <= 65535:
            refuse(f"repeat distance {self.param1:g} m outside 0..65535", Result.INVALID_PARAM1)  # AP_Mission's uint16
        if c == Cmd.CONDITION_DISTANCE and not 0 <= self.param1 <= 100_000:
            refuse(f"distance {self.param1:g} m outside 0..100000", Result.INVALID_PARAM1)
        if c == Cmd.DO_CHANGE_SPEED and self.param1 not in (0.0, 1.0):
            refuse(f"speed type {self.param1:g}: 0 (airspeed) or 1 (ground speed)", Result.INVALID_PARAM1)
        if c == Cmd.DO_CHANGE_SPEED and not 0 <= self.param3 <= 100 and self.param3 != -1:
            refuse(f"throttle {self.param3:g} % outside 0..100", Result.INVALID_PARAM3)
        if c in (Cmd.JUMP_TAG, Cmd.DO_JUMP_TAG) and not (0 <= self.param1 <= 65535 and self.param1 == int(self.param1)):
            refuse(f"tag {self.param1:g} not an integer 0..65535", Result.INVALID_PARAM1)
        if c == Cmd.DO_JUMP_TAG and not (-1 <= self.param2 <= 1000 and self.param2 == int(self.param2)):
            refuse(f"repeat count {self.param2:g} invalid", Result.INVALID_PARAM2)
        if c in (Cmd.DO_SET_SERVO, Cmd.DO_REPEAT_SERVO):
            if not (1 <= self.param1 <= 32 and self.param1 == int(self.param1)):
                refuse(f"servo output {self.param1:g} outside 1..32", Result.INVALID_PARAM1)
            if not 0 <= self.param2 <= 3000:
                refuse(f"pulse {self.param2:g} us outside 0..3000", Result.INVALID_PARAM2)
        if c in (Cmd.DO_SET_RELAY, Cmd.DO_REPEAT_RELAY) and not (
            0 <= self.param1 <= 15 and self.param1 == int(self.param1)
        ):
            refuse(f"relay {self.param1:g} outside 0..15", Result.INVALID_PARAM1)
        if c == Cmd.DO_SET_RELAY and self.param2 not in (0.0, 1.0, 2.0):
            refuse(f"relay state {self.param2:g}: 0 (off), 1 (on) or 2 (toggle)", Result.INVALID_PARAM2)
        repeat = {Cmd.DO_REPEAT_SERVO: (self.param3, self.param4), Cmd.DO_REPEAT_RELAY: (self.param2, self.param3)}
        if c in repeat:
            count, period = repeat[c]
            if not (1 <= count <= 1000 and count == int(count)):
                refuse(f"repeat count {count:g} outside 1..1000", Result.INVALID_PARAM3)
            if not 0 < period <= 3600:
                refuse(f"period {period:g} s outside 0..3600", Result.INVALID_PARAM4)
        if c == Cmd.DO_SET_CAM_TRIGG_DIST and not 0 <= self.param1 <= 10_000:
            refuse(f"trigger distance {self.param1:g} m outside 0..10000", Result.INVALID_PARAM1)
        if c == Cmd.IMAGE_START_CAPTURE and (self.param2 < 0 or self.param3 < 0):
            refuse("interval and count must not be negative", Result.INVALID_PARAM2)
        if c == Cmd.DO_FENCE_ENABLE and self.param1 not in (0.0, 1.0, 2.0):
            refuse(f"p1 {self.param1:g}: 0 (off), 1 (on) or 2 (floor off)", Result.INVALID_PARAM1)


def _check_jump_cycles(items: list[MissionItem]) -> None:
    """Refuse a DO_JUMP chain that comes back to itself without a NAV item to fly in between:
    at run time it would never reach a waypoint (the runner's walk is bounded as well). Each
    item is walked once: an item a walk went through without a cycle leads to a NAV item."""
    leads_to_nav: set[int] = set()
    for start, item in enumerate(items):
        if item.command != Cmd.DO_JUMP or start in leads_to_nav:
            continue
        walked = [start]
        jumps = {start}
        j = int(item.param1)
        for _ in range(len(items) + 1):
            if j >= len(items) or items[j].command in NAV_COMMANDS or j in leads_to_nav:
                break
            walked.append(j)
            if items[j].command == Cmd.DO_JUMP:
                if j in jumps:
                    raise MissionError(
                        f"item {start}: DO_JUMP cycle through item {j} with no waypoint", Result.INVALID_PARAM1, start
                    )
                jumps.add(j)
                j = int(items[j].param1)
            else:
                j += 1
        leads_to_nav.update(walked)


@dataclass(frozen=True)
class Mission:
    items: tuple[MissionItem, ...] = ()

    @classmethod
    def from_items(cls, items: list[MissionItem]) -> Mission:
        if len(items) > MAX_ITEMS:
            raise MissionError(no_space_text(len(items)), Result.NO_SPACE)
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
FLOAT_FRAME = {
    Frame.GLOBAL_INT: Frame.GLOBAL,
    Frame.GLOBAL_RELATIVE_ALT_INT: Frame.GLOBAL_RELATIVE_ALT,
    Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT,
}
_INT_FRAME = {v: k for k, v in FLOAT_FRAME.items()}


_WPL_FIELDS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "latitude",
    "longitude",
    "altitude",
    "autocontinue",
)


class FieldError(ValueError):
    """A file's item value that cannot be carried: ``param`` its index in p1..p7, ``name``
    what it is, ``detail`` what is wrong with it."""

    def __init__(self, param: int, name: str, detail: str) -> None:
        super().__init__(f"{name} {detail}")
        self.param, self.name, self.detail = param, name, detail


def item_from_values(
    seq: int, command: int, frame: int, params: list[float], current: int = 0, autocontinue: int = 1
) -> MissionItem:
    """An item from a file's seven parameters (p5/p6 in degrees), checked as a file is: a
    position command's latitude, longitude and altitude finite and in range; another
    command's NaN x/y read as 0 (QGC writes them null). Raises FieldError naming the field."""
    lat, lon = params[4], params[5]
    if command not in POSITION_COMMANDS:
        lat = lat if math.isfinite(lat) else 0.0
        lon = lon if math.isfinite(lon) else 0.0
    for index, name, value, limit in ((4, "latitude", lat, 90.0), (5, "longitude", lon, 180.0)):
        if not math.isfinite(value):
            raise FieldError(index, name, f"{value} is not a finite number")
        if abs(value) > limit:
            raise FieldError(index, name, f"{value:g} outside -{limit:g}..{limit:g}")
    if command in POSITION_COMMANDS and not math.isfinite(params[6]):
        raise FieldError(6, "altitude", f"{params[6]} is not a finite number")
    return MissionItem(
        seq,
        command,
        _INT_FRAME.get(frame, frame),
        params[0],
        params[1],
        params[2],
        params[3],
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        params[6],
        current,
        autocontinue,
    )


def read_wpl(path: Path) -> list[MissionItem]:
    """The items of a QGC WPL 110 file, as pymavlink's mavwp and ArduPilot read it: fields
    split on any whitespace, lines starting with '#' and blank lines skipped, the items
    renumbered in file order (a gap in ``seq`` is accepted), a Mission Planner home of command
    0 read as a waypoint. Not checked against the vehicle (the store they go to does that); a
    line that cannot be read raises MissionError naming the line and the field."""
    try:
        lines = Path(path).read_text(encoding="utf-8-sig").splitlines()  # a BOM some editors write
    except UnicodeDecodeError:
        raise MissionError(f"{path}: not a text file") from None
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise MissionError(f"{path}:1: first line must be 'QGC WPL 110'")
    items: list[MissionItem] = []
    for lineno, line in enumerate(lines[1:], 2):
        if not line.strip() or line.startswith("#"):
            continue
        f = line.split()
        if len(f) != 12:
            raise MissionError(f"{path}:{lineno}: expected 12 fields, got {len(f)}")
        values: list[float] = []
        for i, text in enumerate(f):
            try:
                values.append(int(text) if i in (0, 1, 2, 3) else float(text))
            except ValueError:
                field = f"field {i + 1} ({_WPL_FIELDS[i]})"
                raise MissionError(f"{path}:{lineno}: {field}: {text!r} is not a number") from None
        for i, limit in ((0, 0xFFFF), (1, 0xFF), (2, 0xFF), (3, 0xFFFF)):
            if not 0 <= values[i] <= limit:
                raise MissionError(f"{path}:{lineno}: field {i + 1} ({_WPL_FIELDS[i]}): {f[i]} outside 0..{limit}")
        command = int(values[3])
        if command == 0 and not items:
            command = Cmd.NAV_WAYPOINT  # Mission Planner's home line
        autocontinue = values[11]
        if autocontinue not in (0, 1):
            raise MissionError(f"{path}:{lineno}: field 12 (autocontinue): {f[11]!r} is not 0 or 1")
        try:
            frame, current = int(values[2]), int(values[1])
            item = item_from_values(len(items), command, frame, values[4:11], current, int(autocontinue))
        except FieldError as err:
            raise MissionError(f"{path}:{lineno}: field {err.param + 5} ({err.name}): {err.detail}") from None
        items.append(item)
    return items


def write_wpl(path: Path, items: tuple[MissionItem, ...] | list[MissionItem]) -> None:
    rows = ["QGC WPL 110"]
    for it in items:
        rows.append(
            "\t".join(
                [
                    str(it.seq),
                    str(it.current),
                    str(FLOAT_FRAME.get(it.frame, it.frame)),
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
