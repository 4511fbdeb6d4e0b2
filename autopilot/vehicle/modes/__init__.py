"""Flight modes, one file each (ArduPlane's ``mode_*.cpp``), and the mode machine.

Mode numbers are ArduPlane's custom_mode values, so every ground station names them.
:mod:`base` says what a mode is; :mod:`machine` is the one place where the mode changes;
``build(vehicle)`` makes one object of each mode for a vehicle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from autopilot.vehicle.modes import fbwb, takeoff
from autopilot.vehicle.modes.auto import AutoMode
from autopilot.vehicle.modes.base import FlightMode, Mode, ModeReason, Severity
from autopilot.vehicle.modes.circle import CircleMode
from autopilot.vehicle.modes.cruise import CruiseMode
from autopilot.vehicle.modes.fbwa import FbwaMode
from autopilot.vehicle.modes.fbwb import FbwbMode
from autopilot.vehicle.modes.guided import GuidedMode
from autopilot.vehicle.modes.loiter import LoiterMode
from autopilot.vehicle.modes.machine import ModeMachine
from autopilot.vehicle.modes.manual import ManualMode
from autopilot.vehicle.modes.rtl import RtlMode
from autopilot.vehicle.modes.stabilize import StabilizeMode
from autopilot.vehicle.modes.takeoff import TakeoffMode

if TYPE_CHECKING:
    from autopilot.vehicle.core import Vehicle

__all__ = [
    "Mode",
    "ModeReason",
    "Severity",
    "FlightMode",
    "ModeMachine",
    "MODE_CLASSES",
    "STICK_MODES",
    "POSITION_MODES",
    "PARAMS",
    "build",
]

MODE_CLASSES: tuple[type[FlightMode], ...] = (
    ManualMode,
    CircleMode,
    StabilizeMode,
    FbwaMode,
    FbwbMode,
    CruiseMode,
    AutoMode,
    RtlMode,
    LoiterMode,
    TakeoffMode,
    GuidedMode,
)
STICK_MODES = frozenset(c.number for c in MODE_CLASSES if c.stick)  # the pilot's sticks fly
POSITION_MODES = frozenset(c.number for c in MODE_CLASSES if c.needs_position)
PARAMS = fbwb.PARAMS + takeoff.PARAMS


def build(vehicle: Vehicle) -> dict[Mode, FlightMode]:
    """One object of each mode, for ``vehicle``."""
    return {c.number: c(vehicle) for c in MODE_CLASSES}
