"""Rally points, as ArduPlane has them (``AP_Rally``): where RTL goes instead of home.

Rally points arrive as mission type 2 (NAV_RALLY_POINT, 5100), each with its own altitude
(relative to home in a RELATIVE_ALT frame, else AMSL). RTL goes to the nearest one; one farther
than RALLY_LIMIT_KM from home is ignored; with RALLY_INCL_HOME = 1 home competes with them, so RTL
goes to a rally point only when it is closer than home. A rally point is flown at its own
altitude; home at ALT_HOLD_RTL.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from autopilot.estimation.geodesy import LocalFrame
from autopilot.mission import (
    Frame,
    MissionError,
    MissionItem,
    Result,
    alt_above_home,
    frame_problem,
    position_problem,
    read_wpl,
)
from autopilot.params import ParamRegistry, ParamSpec

__all__ = ["PARAMS", "RALLY_POINT", "RallyPoints", "rally_item_problem", "MAX_RALLY_POINTS", "read_rally_file"]

RALLY_POINT = 5100
MAX_RALLY_POINTS = 20

PARAMS = (
    ParamSpec("RALLY_LIMIT_KM", 5.0, 0.0, 100.0, "km", "ignore rally points farther than this from home (0: no limit)"),
    ParamSpec("RALLY_INCL_HOME", 1, 0, 1, "", "home competes with the rally points for RTL", integer=True),
)


def rally_item_problem(item: MissionItem) -> MissionError | None:
    where = f"item {item.seq}"
    if item.command != RALLY_POINT:
        return MissionError(f"{where}: command {item.command} is not a rally point", Result.UNSUPPORTED, item.seq)
    frame = frame_problem(item.frame)
    if frame:
        return MissionError(f"{where}: {frame}", Result.UNSUPPORTED_FRAME, item.seq)
    problem = position_problem(item.lat_deg, item.lon_deg, item.alt_m)
    if problem:
        return MissionError(f"{where}: {problem}", Result.INVALID, item.seq)
    return None


@dataclass(frozen=True)
class RallyPoints:
    items: tuple[MissionItem, ...] = ()

    @classmethod
    def from_items(cls, items: Sequence[MissionItem]) -> RallyPoints:
        if len(items) > MAX_RALLY_POINTS:
            raise MissionError(f"{len(items)} rally points exceed {MAX_RALLY_POINTS}", Result.NO_SPACE)
        for i, item in enumerate(items):
            if item.seq != i:
                raise MissionError(f"item at position {i} has seq {item.seq}", Result.INVALID_SEQUENCE, i)
            err = rally_item_problem(item)
            if err:
                raise err
        return cls(tuple(items))

    def rtl_target(
        self, home: LocalFrame, home_ne: tuple[float, float], here_ne: tuple[float, float], p: ParamRegistry
    ) -> tuple[float, float, float, int] | None:
        """(north, east, altitude above home, seq) of the rally point RTL should fly to, or
        None for home."""
        best = None
        limit_m = p["RALLY_LIMIT_KM"] * 1000.0
        for item in self.items:
            n, e, _ = home.to_ned(item.lat_deg, item.lon_deg, home.alt0_m)
            if limit_m and math.dist(home_ne, (n, e)) > limit_m:
                continue  # too far from home to be a safe place to go
            d = math.dist(here_ne, (n, e))
            alt = alt_above_home(item.frame, item.alt_m, home.alt0_m)
            if best is None or d < best[0]:
                best = (d, n, e, alt, item.seq)
        if best is None:
            return None
        if p["RALLY_INCL_HOME"] and math.dist(here_ne, home_ne) <= best[0]:
            return None
        return best[1], best[2], best[3], best[4]


def read_rally_file(path: Path) -> list[MissionItem]:
    """A rally file as MAVProxy's rally module reads it: QGC WPL 110 items, or the older
    "RALLY lat lon alt break_alt land_dir flags" lines (altitude above home, metres)."""
    lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    if not lines or lines[0].startswith("QGC WPL"):
        return read_wpl(path)
    items: list[MissionItem] = []
    for lineno, line in enumerate(lines, 1):
        fields = line.split()
        if len(fields) != 7 or fields[0].upper() != "RALLY":
            raise MissionError(f"{path}:{lineno}: expected 'RALLY lat lon alt break_alt land_dir flags'")
        try:
            lat, lon, alt = float(fields[1]), float(fields[2]), float(fields[3])
        except ValueError as err:
            raise MissionError(f"{path}:{lineno}: {err}") from None
        items.append(
            MissionItem(
                len(items),
                RALLY_POINT,
                Frame.GLOBAL_RELATIVE_ALT_INT,
                lat_e7=round(lat * 1e7),
                lon_e7=round(lon * 1e7),
                alt_m=alt,
            )
        )
    return items
