"""Flight statistics ArduPlane keeps as parameters (``AP_Stats``): STAT_FLTTIME, the total
time flying (armed and flying, in whole seconds), over every flight since it was reset.

The vehicle adds each second it flies; the daemon saves the parameter file on disarm and at
most every STAT_SAVE_S while flying, so a power loss costs at most that much. A ground
station resets it by setting it to 0.
"""

from __future__ import annotations

from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["PARAMS", "FlightTimer", "STAT_SAVE_S"]

STAT_SAVE_S = 30.0
PARAMS = (ParamSpec("STAT_FLTTIME", 0, 0, 2**31 - 1, "s", "total time flying, all flights", integer=True),)


class FlightTimer:
    def __init__(self) -> None:
        self._flying_us = 0
        self._last_us: int | None = None

    def update(self, now_us: int, flying: bool, params: ParamRegistry) -> None:
        last, self._last_us = self._last_us, now_us
        if not flying or last is None:
            return
        self._flying_us += max(0, now_us - last)
        whole = self._flying_us // 1_000_000
        if whole:
            self._flying_us -= whole * 1_000_000
            total = min(params["STAT_FLTTIME"] + whole, 2**31 - 1)
            params.set("STAT_FLTTIME", total)
