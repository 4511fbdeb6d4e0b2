"""In-flight restart: the state a daemon restarted mid-air resumes from.

After ArduPilot's watchdog persistent data (``libraries/AP_HAL/Util.h``): what must survive a
crash of the flight process is the armed flag, the mode, home, the mission position, and
enough of the estimator that the new process does not start from a wrong altitude (the baro
offset) or heading (yaw, for a board without a compass). The vehicle writes it atomically
(``autopilot.atomic_file``: a kill -9 mid-write leaves the previous file) at least once a
second; on the board it lives in ``/run/minave`` (tmpfs: it survives a restart of the
service, not a reboot). A starting daemon takes the file only when it is younger than
RESUME_MAX_AGE_S by the wall clock (the one clock two processes share; a board that lost
its time reads the file as stale), and the vehicle resumes only if it finds itself
airborne once its sensors are in.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path

from autopilot.atomic_file import write_atomic

__all__ = ["FlightState", "save_state", "load_fresh_state", "StateFileError"]


class StateFileError(ValueError):
    """The state file exists but cannot be used; the message says why."""


@dataclass(frozen=True, slots=True)
class FlightState:
    saved_wall_s: float
    armed: bool
    mode: int
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    mission_index: int
    alt_demand_m: float
    baro_offset_m: float | None
    yaw_rad: float


_FIELDS = tuple(f.name for f in fields(FlightState))


def save_state(path: Path, state: FlightState) -> None:
    write_atomic(path, json.dumps({name: getattr(state, name) for name in _FIELDS}), durable=False)


def load_fresh_state(path: Path, max_age_s: float, now_wall_s: float | None = None) -> FlightState | None:
    """The saved state if it is fresh; None when there is none or it is too old. Raises
    StateFileError when the file is unreadable or malformed (the daemon reports it and starts
    afresh)."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        raw = json.loads(path.read_text())
        state = FlightState(**raw)
    except (OSError, ValueError, TypeError) as err:
        raise StateFileError(f"{path}: unreadable state file ({err})") from None
    numbers = (
        state.saved_wall_s,
        state.home_lat_deg,
        state.home_lon_deg,
        state.home_alt_m,
        state.alt_demand_m,
        state.yaw_rad,
    )
    if not all(isinstance(x, int | float) and math.isfinite(x) for x in numbers):
        raise StateFileError(f"{path}: state file holds a non-finite value")
    age = (time.time() if now_wall_s is None else now_wall_s) - state.saved_wall_s
    if not 0.0 <= age <= max_age_s:
        return None
    return state
