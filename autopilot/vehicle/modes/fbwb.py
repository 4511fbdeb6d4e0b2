"""FBWB (6): fly-by-wire B, as ArduPlane's. The roll stick asks bank (to NAV_BANK_MAX); the
pitch stick moves the altitude demand at up to FBWB_CLIMB_RATE (pulled: up), the throttle
stick sets the airspeed demand between ARSPD_MIN and ARSPD_MAX, and TECS flies height and
speed. The altitude demand starts where the mode is entered and stays within
FBWB_LEAD_S seconds of climb of the aircraft's altitude, so a stick held against an aircraft
that cannot follow does not wind it up. Without sticks: wings level, the altitude held at
the cruise airspeed."""

from __future__ import annotations

import math

from autopilot.params import ParamSpec
from autopilot.vehicle import rc
from autopilot.vehicle.modes.base import FlightMode, Mode

PARAMS = (ParamSpec("FBWB_CLIMB_RATE", 2.0, 1.0, 10.0, "m/s", "FBWB and CRUISE climb rate at full pitch stick"),)
FBWB_LEAD_S = 5.0  # the altitude demand leads the aircraft by at most this much climb


class FbwbMode(FlightMode):
    number = Mode.FBWB
    stick = True

    def enter(self, old: Mode) -> None:
        self.v.demands.alt_rel_m = self.v.nav.alt_rel_m

    def update(self, now_us: int, dt: float) -> None:
        v, p, d = self.v, self.v.params, self.v.demands
        d.throttle = None
        ch = v.rc.channels(now_us)
        if ch is None:
            d.roll_rad, d.airspeed_mps = 0.0, p["TRIM_ARSPD"]
            return
        roll = rc.stick_value(ch, p, "ROLL")
        self.steer(roll, now_us, dt)
        rate = p["FBWB_CLIMB_RATE"]
        lead = rate * FBWB_LEAD_S
        alt = v.nav.alt_rel_m
        d.alt_rel_m = min(max(d.alt_rel_m - rc.stick_value(ch, p, "PITCH") * rate * dt, alt - lead), alt + lead)
        lo, hi = p["ARSPD_MIN"], p["ARSPD_MAX"]
        d.airspeed_mps = lo + rc.stick_value(ch, p, "THROTTLE") * (hi - lo)

    def steer(self, roll_stick: float, now_us: int, dt: float) -> None:
        """The bank demand from the roll stick (-1..1)."""
        self.v.demands.roll_rad = roll_stick * math.radians(self.v.params["NAV_BANK_MAX"])
