"""Flight modes, and the one place where the mode changes.

Mode numbers are ArduPlane's custom_mode values, so every ground station names them. Every
change — from a ground station, the RC switch, a failsafe, the mission's end, a contained
fault — goes through :meth:`ModeMachine.request`, which refuses a mode that needs a position
before there is one and queues a request made while the vehicle initialises. The vehicle's
``enter`` callback does what entering a mode means (announce it, build the mode's path, set
the RTL altitude); the failsafe table remembers the modes its rows interrupted.

Each change carries a :class:`ModeReason` (ArduPilot's ``ModeReason``, its numbers), and the
machine keeps who made the current mode and the mode before it, as ArduPlane's
``control_mode_reason`` and ``previous_mode``. A request for the mode already flown changes
nothing but the reason: a battery failsafe asking for the RTL a fence breach chose owns that
RTL from then on. What undoes an automatic change (disabling the fence, a short failsafe
ending) first asks whether that change still made the current mode.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum

__all__ = ["Mode", "ModeReason", "Severity", "ModeMachine", "STICK_MODES", "POSITION_MODES"]


class Mode(IntEnum):
    MANUAL = 0
    CIRCLE = 1
    STABILIZE = 2
    FBWA = 5
    AUTO = 10
    RTL = 11
    LOITER = 12
    GUIDED = 15
    INITIALISING = 16


class ModeReason(IntEnum):
    """Why the mode changed: ArduPilot's ``ModeReason`` names and numbers (those used here)."""

    UNKNOWN = 0
    RC_COMMAND = 1
    GCS_COMMAND = 2
    RADIO_FAILSAFE = 3
    BATTERY_FAILSAFE = 4
    GCS_FAILSAFE = 5
    MISSION_END = 8
    FENCE_BREACHED = 10
    FAILSAFE = 25  # a general failsafe (here: a contained internal fault)
    STARTUP = 31
    MISSION_CMD = 41
    FENCE_RETURN_PREVIOUS_MODE = 43
    RADIO_FAILSAFE_RECOVERY = 48
    DEADRECKON_FAILSAFE = 50


class Severity(IntEnum):
    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


STICK_MODES = frozenset({Mode.MANUAL, Mode.STABILIZE, Mode.FBWA})  # the pilot's sticks fly
POSITION_MODES = frozenset({Mode.CIRCLE, Mode.AUTO, Mode.RTL, Mode.LOITER, Mode.GUIDED})


class ModeMachine:
    def __init__(self, initial: Mode, enter: Callable[[Mode, Mode, str], None]) -> None:
        self.mode = Mode.INITIALISING
        self.queued = initial  # what INITIALISING becomes
        self._enter = enter  # (new, old, text)
        self.reason = ModeReason.STARTUP  # who made the current mode
        self.previous = Mode.INITIALISING  # the mode before the current one
        self.previous_reason = ModeReason.UNKNOWN

    def request(
        self, target: int, text: str, position_ok: bool, reason: ModeReason = ModeReason.UNKNOWN
    ) -> tuple[bool, str]:
        """Change to ``target`` (a custom_mode number) for ``reason`` (``text`` is what the
        announcement says); (accepted, why) with the refusal's reason."""
        try:
            mode = Mode(int(target))
        except (ValueError, OverflowError):
            return False, f"mode {target} not supported"
        if mode == Mode.INITIALISING:
            return False, "cannot select INITIALISING"
        if self.mode == Mode.INITIALISING:
            self.queued = mode
            return True, f"mode {mode.name} queued until initialised"
        if mode in POSITION_MODES and not position_ok:
            return False, f"{mode.name} needs a position estimate"
        if mode == self.mode:
            self.reason = reason
        else:
            self._change(mode, text, reason)
        return True, f"mode {mode.name}"

    def start(self, mode: Mode, text: str) -> None:
        """Leave INITIALISING (the vehicle has a home and an attitude)."""
        self._change(mode, text, ModeReason.STARTUP)

    def _change(self, mode: Mode, text: str, reason: ModeReason) -> None:
        self.previous, self.previous_reason = self.mode, self.reason
        old, self.mode, self.reason = self.mode, mode, reason
        self._enter(mode, old, text)
