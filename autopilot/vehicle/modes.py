"""Flight modes, and the one place where the mode changes.

Mode numbers are ArduPlane's custom_mode values, so every ground station names them. Every
change — from a ground station, the RC switch, a failsafe, the mission's end, a contained
fault — goes through :meth:`ModeMachine.request`, which refuses a mode that needs a position
before there is one and queues a request made while the vehicle initialises. The vehicle's
``enter`` callback does what entering a mode means (announce it, build the mode's path, set
the RTL altitude); the failsafe table remembers the modes its rows interrupted.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum

__all__ = ["Mode", "Severity", "ModeMachine", "STICK_MODES", "POSITION_MODES"]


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
        self._enter = enter  # (new, old, reason)

    def request(self, target: int, reason: str, position_ok: bool) -> tuple[bool, str]:
        """Change to ``target`` (a custom_mode number); (accepted, why) with the refusal's reason."""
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
        if mode != self.mode:
            old, self.mode = self.mode, mode
            self._enter(mode, old, reason)
        return True, f"mode {mode.name}"

    def start(self, mode: Mode, reason: str) -> None:
        """Leave INITIALISING (the vehicle has a home and an attitude)."""
        old, self.mode = self.mode, mode
        self._enter(mode, old, reason)
