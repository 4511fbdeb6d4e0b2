"""The one place where the mode changes.

Every change — from a ground station, the RC switch, a failsafe, the mission's end, a
contained fault — goes through :meth:`ModeMachine.request`, which refuses a mode that needs a
position before there is one and queues a request made while the vehicle initialises. A
change leaves the old mode object (``exit``), lets the vehicle announce it and drop the path
(the ``announce`` callback), and enters the new one (``enter``); the failsafe table remembers
the modes its rows interrupted.

Each change carries a :class:`ModeReason` (ArduPilot's ``ModeReason``, its numbers), and the
machine keeps who made the current mode and the mode before it, as ArduPlane's
``control_mode_reason`` and ``previous_mode``. A request for the mode already flown changes
nothing but the reason: a battery failsafe asking for the RTL a fence breach chose owns that
RTL from then on. What undoes an automatic change (disabling the fence, a short failsafe
ending) first asks whether that change still made the current mode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from autopilot.vehicle.modes.base import FlightMode, Mode, ModeReason

__all__ = ["ModeMachine"]


class ModeMachine:
    def __init__(
        self,
        initial: Mode,
        announce: Callable[[Mode, Mode, str], None],
        objects: Mapping[Mode, FlightMode] | None = None,
    ) -> None:
        self.mode = Mode.INITIALISING
        self.queued = initial  # what INITIALISING becomes
        self._enter = announce  # (new, old, text)
        self.objects: Mapping[Mode, FlightMode] = objects or {}
        self.reason = ModeReason.STARTUP  # who made the current mode
        self.previous = Mode.INITIALISING  # the mode before the current one
        self.previous_reason = ModeReason.UNKNOWN

    @property
    def current(self) -> FlightMode | None:
        """The object of the mode flown (None for a machine built without objects)."""
        return self.objects.get(self.mode)

    def needs_position(self, mode: Mode) -> bool:
        obj = self.objects.get(mode)
        return obj is not None and obj.needs_position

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
        if self.objects and mode not in self.objects:
            return False, f"mode {mode.name} not supported"
        if self.mode == Mode.INITIALISING:
            self.queued = mode
            return True, f"mode {mode.name} queued until initialised"
        if self.needs_position(mode) and not position_ok:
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
        old_obj = self.objects.get(self.mode)
        if old_obj is not None:
            old_obj.exit(mode)
        self.previous, self.previous_reason = self.mode, self.reason
        old, self.mode, self.reason = self.mode, mode, reason
        self._enter(mode, old, text)
        new_obj = self.objects.get(mode)
        if new_obj is not None:
            new_obj.enter(old)
