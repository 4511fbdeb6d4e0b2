"""GUIDED (15): orbit a commanded point (DO_REPOSITION, the fence's return point) at the
commanded altitude; entered without one, orbit where it was entered."""

from __future__ import annotations

from autopilot.guidance.paths import Circle
from autopilot.vehicle.modes.base import FlightMode, Mode, ModeReason


class GuidedMode(FlightMode):
    number = Mode.GUIDED
    needs_position = True
    allows_arming = False  # it would climb away from the ground at once
    autonomous = True
    target: tuple[float, float] | None = None

    def go_to(
        self, target_ne: tuple[float, float], alt_rel_m: float, text: str, reason: ModeReason
    ) -> tuple[bool, str]:
        """Enter GUIDED (or stay in it) and orbit ``target_ne`` at ``alt_rel_m`` above home."""
        v = self.v
        ok, why = v.set_mode(Mode.GUIDED, text, reason)
        if not ok:
            return False, why
        self.target = target_ne
        v.demands.alt_rel_m = alt_rel_m
        v.drop_path()
        return True, why

    def frame_moved(self, dn: float, de: float) -> None:
        if self.target is not None:
            self.target = (self.target[0] + dn, self.target[1] + de)

    def path(self) -> Circle:
        target = self.target or self.v.here_ne()
        return Circle(target[0], target[1], self.v.params["LOITER_RAD"], True)

    def shown_target(self) -> tuple[float, float] | None:
        return self.target
