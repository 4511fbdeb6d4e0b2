"""RTL (11): orbit home at ALT_HOLD_RTL (-1: the altitude demand held), or the nearest rally
point at its own altitude (``rally``). The target is chosen on entry and again when home moves.
With RTL_AUTOLAND (ArduPlane's) the mission's nearest DO_LAND_START is flown in AUTO: 2 at
once, 1 once within AUTOLAND_RADII loiter radii of the target and AUTOLAND_ALT_M of the RTL
altitude; once per RTL (without a landing sequence it orbits on)."""

from __future__ import annotations

import math

from autopilot.guidance.paths import Circle
from autopilot.vehicle.modes.base import FlightMode, Mode, Severity

AUTOLAND_RADII = 1.5
AUTOLAND_ALT_M = 10.0


class RtlMode(FlightMode):
    number = Mode.RTL
    needs_position = True
    allows_arming = False  # it would climb away from the ground at once
    autonomous = True
    target: tuple[float, float] = (0.0, 0.0)

    def enter(self, old: Mode) -> None:
        self.choose_target()
        self.autoland_checked = False

    def update(self, now_us: int, dt: float) -> None:
        v = self.v
        autoland = int(v.params["RTL_AUTOLAND"])
        if autoland and not self.autoland_checked:
            near = math.dist(v.here_ne(), self.target) <= AUTOLAND_RADII * v.params["LOITER_RAD"]
            at_alt = abs(v.nav.alt_rel_m - v.demands.alt_rel_m) <= AUTOLAND_ALT_M
            if autoland == 2 or (near and at_alt):
                self.autoland_checked = True
                if v.start_landing_sequence("RTL autoland", v.modes.reason)[0]:
                    return
        v.fly_path(now_us, dt)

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
