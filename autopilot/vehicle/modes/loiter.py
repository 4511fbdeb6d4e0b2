"""LOITER (12): orbit where the mode was entered (CIRCLE's path), at the altitude held."""

from __future__ import annotations

from autopilot.vehicle.modes.base import Mode
from autopilot.vehicle.modes.circle import CircleMode


class LoiterMode(CircleMode):
    number = Mode.LOITER
