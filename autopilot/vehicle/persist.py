"""In-flight restart: the state a daemon restarted mid-air resumes from.

After ArduPilot's watchdog persistent data (``libraries/AP_HAL/Util.h``): what must survive a
crash of the flight process is the armed flag, the mode, home, the mission position, the
GUIDED target, and enough of the estimator that the new process does not start from a wrong
altitude (the baro offset) or heading (yaw, for a board without a compass). The vehicle writes
it atomically (``autopilot.atomic_file``: a kill -9 mid-write leaves the previous file) at
least once a second, through ``save_state`` alone; on the board it lives in ``/run/minave``
(tmpfs: it survives a restart of the service, not a reboot).

The file's age is read on a clock that does not step: CLOCK_BOOTTIME (seconds since boot,
suspend included; NTP, GPS time or a user setting the date do not move it), stamped with the
kernel's boot id, so a file from an earlier boot of the board is told apart from one a
crashed daemon left a second ago. A starting daemon takes the file only when it is from this
boot and younger than RESUME_MAX_AGE_S, and only when every field has its type and range (a
file is outside input: a bad field refuses the whole file, with the reason, and the daemon
starts afresh). The vehicle then resumes only if it finds itself airborne once its sensors
are in.
"""

from __future__ import annotations

import functools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from autopilot.atomic_file import write_atomic
from autopilot.mission import ALT_RANGE_M, position_problem
from autopilot.vehicle.modes import Mode

__all__ = ["BootTime", "FlightState", "save_state", "load_fresh_state", "StateFileError"]

BOOT_ID_FILE = Path("/proc/sys/kernel/random/boot_id")
MISSION_INDEX_MAX = 65535  # a MAVLink mission sequence number is 16 bits


class StateFileError(ValueError):
    """The state file exists but cannot be used; the message says why (one line)."""


@functools.cache
def boot_id() -> str:
    """This boot's id ("" where the kernel does not say: no file then counts as this boot's)."""
    try:
        return BOOT_ID_FILE.read_text().strip()
    except OSError:
        return ""


@dataclass(frozen=True, slots=True)
class BootTime:
    """A reading of the clock the state's age is judged by: seconds since boot, and the boot."""

    boot_id: str
    seconds: float

    @classmethod
    def now(cls) -> BootTime:
        return cls(boot_id(), time.clock_gettime(time.CLOCK_BOOTTIME))


@dataclass(frozen=True, slots=True)
class FlightState:
    saved_boot_id: str
    saved_boot_s: float
    armed: bool
    mode: int
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    mission_index: int
    alt_demand_m: float
    baro_offset_m: float | None
    yaw_rad: float
    guided_lat_deg: float | None  # the GUIDED target (None: there is none)
    guided_lon_deg: float | None


_FIELDS = tuple(f.name for f in fields(FlightState))


def save_state(path: Path, state: FlightState) -> None:
    """The one write of the state file."""
    write_atomic(path, json.dumps({name: getattr(state, name) for name in _FIELDS}), durable=False)


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _in(lo: float, hi: float) -> Callable[[Any], str | None]:
    def check(value: Any) -> str | None:
        if not _number(value):
            return "is not a finite number"
        return None if lo <= value <= hi else f"outside {lo:g}..{hi:g}"

    return check


def _optional(check: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    return lambda value: None if value is None else check(value)


def _boot_id(value: Any) -> str | None:
    return None if isinstance(value, str) and len(value) <= 64 else "is not a boot id"


def _armed(value: Any) -> str | None:
    return None if isinstance(value, bool) else "is not true or false"


def _mode(value: Any) -> str | None:
    if isinstance(value, int) and not isinstance(value, bool) and value in set(Mode) - {Mode.INITIALISING}:
        return None
    return "is not a flight mode"


def _mission_index(value: Any) -> str | None:
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MISSION_INDEX_MAX:
        return None
    return f"is not a mission index 0..{MISSION_INDEX_MAX}"


_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "saved_boot_id": _boot_id,
    "saved_boot_s": _in(0.0, math.inf),
    "armed": _armed,
    "mode": _mode,
    "home_lat_deg": _in(-90.0, 90.0),
    "home_lon_deg": _in(-180.0, 180.0),
    "home_alt_m": _in(*ALT_RANGE_M),
    "mission_index": _mission_index,
    "alt_demand_m": _in(*ALT_RANGE_M),
    "baro_offset_m": _optional(_in(*ALT_RANGE_M)),
    "yaw_rad": _in(-math.tau, math.tau),
    "guided_lat_deg": _optional(_in(-90.0, 90.0)),
    "guided_lon_deg": _optional(_in(-180.0, 180.0)),
}


def _problem(raw: Any) -> str | None:
    """Why a decoded file is not a FlightState, or None."""
    if not isinstance(raw, dict):
        return "is not a JSON object"
    missing = [name for name in _FIELDS if name not in raw]
    unknown = [name for name in raw if name not in _CHECKS]
    if missing or unknown:
        return f"fields missing {missing}, unknown {unknown}"
    for name, check in _CHECKS.items():
        problem = check(raw[name])
        if problem:
            return f"{name} {raw[name]!r} {problem}"
    home = position_problem(raw["home_lat_deg"], raw["home_lon_deg"], raw["home_alt_m"])
    if home:
        return f"home {home}"
    if (raw["guided_lat_deg"] is None) != (raw["guided_lon_deg"] is None):
        return "guided target has one coordinate"
    return None


def load_fresh_state(path: Path, max_age_s: float, now: BootTime | None = None) -> FlightState | None:
    """The saved state; None when there is no file. Raises StateFileError, saying why, when the
    file is unreadable, a field is out of type or range, it is from another boot, or it is older
    than ``max_age_s`` (the daemon reports it and starts afresh)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise StateFileError(f"restart state {path} unreadable ({err})") from None
    problem = _problem(raw)
    if problem:
        raise StateFileError(f"restart state {path} refused: {problem}")
    state = FlightState(**raw)
    now = now or BootTime.now()
    if state.saved_boot_id != now.boot_id:
        raise StateFileError(f"restart state {path} is from another boot of the board")
    age = now.seconds - state.saved_boot_s
    if not 0.0 <= age <= max_age_s:
        raise StateFileError(f"restart state {path} is {age:.1f} s old (at most {max_age_s:g} s)")
    return state
