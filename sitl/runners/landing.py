"""The flight cycle's figures, from the simulator's truth: the launch, the climb, the touchdown.

Theory of operation
-------------------
Every figure comes from the truth trajectory (``sitl.sim.simulator.TRUTH_FIELDS``, heights
above the ground at home) and the scenario's mission; none from what the daemon says, except
the disarm time (the simulator heard it, ``bus.json``'s ``vehicle``) and the launcher's start
(``bus.json``'s ``launch``, its push). The flight begins at the lift-off, the first frame with no
contact ``LIFTOFF_M`` above the ground; the touchdown is the first frame after it with a
contact carrying load (JSBSim's WOW), its sink and airspeed the last airborne frame's. The
launch is good when the aircraft was thrown (or had no launcher) and reached the takeoff
altitude (NAV_TAKEOFF's, else TKOFF_ALT) before touching the ground again; the climb is timed
from the throw. The bank below 5 m is over every airborne frame below it. Along and across
are measured from the NAV_LAND point on the approach's axis, the line from the mission's
position before NAV_LAND to it: along positive past the point, across positive to the right
of the approach. A go-around is counted each time the aircraft, once it has climbed out,
comes below ``GO_AROUND_LOW_M`` and then climbs ``GO_AROUND_CLIMB_M`` above that again before
touching down.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

__all__ = [
    "flight_cycle_metrics",
    "land_axis",
    "takeoff_alt_m",
    "landing_ok",
    "draw_approach",
    "draw_touchdowns",
    "ACROSS_MAX_M",
    "ALONG_WINDOW_M",
    "SINK_MAX_MPS",
    "FLIGHT_CYCLE_KEYS",
]

FLIGHT_CYCLE_KEYS = (  # the flight cycle's figures in metrics.json, in this order
    "launch_ok",
    "takeoff_climb_s",
    "touchdown_along_m",
    "touchdown_across_m",
    "touchdown_sink_mps",
    "touchdown_airspeed_mps",
    "bank_max_below_5m_deg",
    "disarm_after_touchdown_s",
    "go_arounds",
)

GO_AROUND_LOW_M = 15.0
GO_AROUND_CLIMB_M = 10.0
LOW_BANK_M = 5.0  # bank_max_below_5m_deg: airborne below this height
LIFTOFF_M = 1.0  # the flight begins: no contact, this high
FLARE_ALT_DEFAULT_M = 3.0  # ArduPlane's LAND_FLARE_ALT
# a good belly landing: this near the approach's axis, in this window along it from the land
# point, sinking no faster (``minave bench landing``'s targets, the touchdown plot's box)
ACROSS_MAX_M = 5.0
ALONG_WINDOW_M = (-10.0, 40.0)
SINK_MAX_MPS = 1.5


def land_axis(mission) -> tuple[tuple[float, float], tuple[float, float], float, float] | None:
    """(land point N/E, approach unit vector, the approach's start height and length) or None
    without NAV_LAND."""
    previous = None
    for step in mission:
        if step.command == "NAV_LAND":
            if previous is None:
                start, height = (0.0, 0.0), 0.0
            else:
                start, height = (previous.north_m, previous.east_m), previous.alt_m
            dn, de = step.north_m - start[0], step.east_m - start[1]
            length = math.hypot(dn, de)
            unit = (dn / length, de / length) if length > 0 else (1.0, 0.0)
            return (step.north_m, step.east_m), unit, height, length
        if step.command.startswith("NAV_") and step.command not in ("NAV_TAKEOFF", "NAV_RETURN_TO_LAUNCH"):
            previous = step
    return None


def takeoff_alt_m(mission, params: dict[str, float]) -> float | None:
    for step in mission:
        if step.command == "NAV_TAKEOFF":
            return step.alt_m
    return params.get("TKOFF_ALT")


def flight_cycle_metrics(
    truth: dict[str, list[float]],
    mission,
    params: dict[str, float],
    launch: dict | None,
    vehicle: dict | None,
) -> dict[str, Any]:
    t, alt, ground = truth["t_s"], truth["alt_m"], truth["on_ground"]
    thrown = launch or {}
    start_s = thrown.get("push_s") or thrown.get("start_s")  # the throw: the push, after a hand's lift
    out: dict[str, Any] = dict.fromkeys(FLIGHT_CYCLE_KEYS)
    airborne_low = [i for i, (a, g) in enumerate(zip(alt, ground, strict=True)) if g < 0.5 and a < LOW_BANK_M]
    out["bank_max_below_5m_deg"] = (
        round(math.degrees(max(abs(truth["roll_rad"][i]) for i in airborne_low)), 2) if airborne_low else None
    )
    liftoff = next((i for i, (a, g) in enumerate(zip(alt, ground, strict=True)) if g < 0.5 and a >= LIFTOFF_M), None)
    if liftoff is None:
        out["launch_ok"] = False
        return out
    touchdown = next((i for i in range(liftoff, len(t)) if ground[i] > 0.5), None)
    flying = range(liftoff, len(t) if touchdown is None else touchdown)
    target = takeoff_alt_m(mission, params)
    climbed = next((i for i in flying if target is not None and alt[i] >= target), None)
    launched = launch is None or start_s is not None  # thrown, or no launcher to throw it
    out["launch_ok"] = launched and climbed is not None
    if climbed is not None:
        out["takeoff_climb_s"] = round(t[climbed] - (start_s if start_s is not None else t[liftoff]), 2)
    go_arounds, low = 0, False
    for i in range(climbed, flying.stop) if climbed is not None else ():
        if alt[i] < GO_AROUND_LOW_M:
            low = True
        elif low and alt[i] > GO_AROUND_LOW_M + GO_AROUND_CLIMB_M:
            go_arounds, low = go_arounds + 1, False
    out["go_arounds"] = go_arounds
    if touchdown is None:
        return out
    axis = land_axis(mission)
    if axis is not None:
        (ln, le), (un, ue), _, _ = axis
        dn, de = truth["north_m"][touchdown] - ln, truth["east_m"][touchdown] - le
        out["touchdown_along_m"] = round(dn * un + de * ue, 2)
        out["touchdown_across_m"] = round(de * un - dn * ue, 2)
    last = touchdown - 1
    out["touchdown_sink_mps"] = round(truth["vel_down_mps"][last], 3)
    out["touchdown_airspeed_mps"] = round(truth["airspeed_mps"][last], 2)
    disarmed = (vehicle or {}).get("disarmed_s")
    if disarmed is not None and disarmed >= t[touchdown]:
        out["disarm_after_touchdown_s"] = round(disarmed - t[touchdown], 2)
    return out


def landing_ok(row: dict) -> bool:
    """The touchdown was inside the box (``ACROSS_MAX_M``, ``ALONG_WINDOW_M``, ``SINK_MAX_MPS``)."""
    along, across, sink = row.get("touchdown_along_m"), row.get("touchdown_across_m"), row.get("touchdown_sink_mps")
    if along is None or across is None or sink is None:
        return False
    return abs(across) <= ACROSS_MAX_M and ALONG_WINDOW_M[0] <= along <= ALONG_WINDOW_M[1] and sink <= SINK_MAX_MPS


def draw_approach(truth: dict[str, list[float]], mission, params: dict[str, float], path: Path) -> bool:
    """Height against distance to the land point along the approach, the glide slope (from the
    approach's start to the point) and the flare height drawn; False without a NAV_LAND."""
    axis = land_axis(mission)
    if axis is None:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (ln, le), (un, ue), start_height, length = axis
    along = [(n - ln) * un + (e - le) * ue for n, e in zip(truth["north_m"], truth["east_m"], strict=True)]
    across = [(e - le) * un - (n - ln) * ue for n, e in zip(truth["north_m"], truth["east_m"], strict=True)]
    inside = [-600 < a < 150 and abs(c) < 100 for a, c in zip(along, across, strict=True)]
    # the landing: from the last entry into the window; the climb-out and a go-around's
    # approaches pass through it before, drawn in grey
    entry = next((i + 1 for i in range(len(inside) - 2, -1, -1) if not inside[i] and inside[i + 1]), 0)
    near = [i for i in range(entry, len(inside)) if inside[i]]
    earlier = [i for i in range(entry) if inside[i]]
    fig, ax = plt.subplots(figsize=(9, 4))
    if earlier:
        heights = [truth["alt_m"][i] for i in earlier]
        ax.plot([along[i] for i in earlier], heights, ".", ms=1.0, color="0.75", label="earlier passes")
    ax.plot([along[i] for i in near], [truth["alt_m"][i] for i in near], ".", ms=1.5, label="the landing (truth)")
    first = min((along[i] for i in near), default=-300.0)
    if start_height > 0:
        slope = start_height / max(-first, 1.0)
        ax.plot(
            [first, 0.0],
            [start_height, 0.0],
            "k--",
            lw=1,
            label=f"glide slope {math.degrees(math.atan(slope)):.1f} deg",
        )
    flare = params.get("LAND_FLARE_ALT", FLARE_ALT_DEFAULT_M)
    ax.axhline(flare, color="C3", lw=1, ls=":", label=f"flare {flare:g} m")
    ax.axvline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("distance along the approach from the land point [m]")
    ax.set_ylabel("height above the ground [m]")
    ax.set_ylim(bottom=-1.0)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def draw_touchdowns(rows: list[dict], path: Path) -> None:
    """A campaign's touchdowns, along against across the approach, with the good landing's box."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [(r["touchdown_across_m"], r["touchdown_along_m"]) for r in rows if r.get("touchdown_along_m") is not None]
    fig, ax = plt.subplots(figsize=(5, 6))
    ax.plot([p[0] for p in points], [p[1] for p in points], "o", ms=4)
    lo, hi = ALONG_WINDOW_M
    box = ACROSS_MAX_M
    ax.plot([-box, box, box, -box, -box], [lo, lo, hi, hi, lo], "g--", lw=1)
    ax.plot([0], [0], "k+", ms=12)
    ax.set_xlabel("across the approach [m] (+ right)")
    ax.set_ylabel("along the approach from the land point [m]")
    ax.set_title(f"touchdowns, {len(points)} of {len(rows)} runs")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
