"""RTL (11): orbit home at ALT_HOLD_RTL (-1: the altitude demand held), or the nearest rally
point at its own altitude (``rally``). The target is chosen on entry and again when home moves."""

from __future__ import annotations

from autopilot.guidance.paths import Circle
from autopilot.vehicle.modes.base import FlightMode, Mode, Severity


class RtlMode(FlightMode):
    number = Mode.RTL
    needs_position = True
    autonomous = True
    target: tuple[float, float] = (0.0, 0.0)

    def enter(self, old: Mode) -> None:
        self.choose_target()

    def choose_target(self) -> None:
        v = self.v
        home = v.nav.home
        target = v.rally.rtl_target(home, v.home_ne, v.here_ne(), v.params) if home else None
        if target is None:
            self.target = v.home_ne
            if v.params["ALT_HOLD_RTL"] >= 0:
                v.demands.alt_rel_m = v.params["ALT_HOLD_RTL"]
            return
        n, e, alt, seq = target
        self.target = (n, e)
        v.demands.alt_rel_m = alt
        v.say(Severity.INFO, f"RTL to rally point {seq + 1}")

    def home_moved(self, dn: float, de: float, dd: float) -> None:
        self.choose_target()
        self.v.drop_path()

    def path(self) -> Circle:
        return Circle(*self.target, self.v.params["LOITER_RAD"], True)

    def shown_target(self) -> tuple[float, float] | None:
        return self.target
