"""``minave bench landing``: hand-launched circuits to the disarm, in varied wind.

Each run flies the ``circuit`` scenario in lockstep under the real daemon (estimator on): the
wind 0-8 m/s from any direction, light turbulence, the circuit turned about home so that its
landing is into that wind, the throw up to 60 deg either side of it. A landing is good when it
touches down inside ``sitl.runners.landing``'s box (within 5 m of the approach's axis, -10 to
+40 m from the land point, sinking at most 1.5 m/s); the bench also wants no bank over
``BANK_MAX_DEG`` below 5 m and every run disarmed on the ground. A flight that could not be
flown (the daemon refused its mission, say) is a row with its ``error``, launched and landed
neither.
"""

from __future__ import annotations

import math
import random
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from sitl.runners.landing import FLIGHT_CYCLE_KEYS, landing_ok
from sitl.sim.scenario import Scenario, load_scenario

__all__ = ["vary_circuit", "summarise", "run_bench"]

WIND_MAX_MPS = 8.0
THROW_SPREAD_DEG = 60.0
BANK_MAX_DEG = 10.0


def _turn(north: float, east: float, angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return north * c - east * s, north * s + east * c


def vary_circuit(sc: Scenario, seed: int) -> Scenario:
    """``sc`` in a wind drawn from ``seed``, its mission and path turned with the wind."""
    rng = random.Random(seed)
    wind_from = rng.uniform(0.0, 360.0)
    angle = math.radians(wind_from - sc.wind_from_deg)
    mission = tuple(
        replace(step, **dict(zip(("north_m", "east_m"), _turn(step.north_m, step.east_m, angle), strict=True)))
        for step in sc.mission
    )
    path = dict(sc.path)
    if "points" in path:
        path["points"] = [list(_turn(n, e, angle)) for n, e in path["points"]]
    return replace(
        sc,
        seed=seed,
        wind_speed_mps=rng.uniform(0.0, WIND_MAX_MPS),
        wind_from_deg=wind_from,
        turbulence="light",
        heading_deg=(sc.heading_deg + math.degrees(angle) + rng.uniform(-THROW_SPREAD_DEG, THROW_SPREAD_DEG)) % 360.0,
        mission=mission,
        path=path,
    )


def _percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    values = sorted(values)
    return round(values[min(len(values) - 1, max(0, math.ceil(q * len(values)) - 1))], 3)


def summarise(rows: list[dict]) -> dict:
    along = [r["touchdown_along_m"] for r in rows if r.get("touchdown_along_m") is not None]
    across = [abs(r["touchdown_across_m"]) for r in rows if r.get("touchdown_across_m") is not None]
    sink = [r["touchdown_sink_mps"] for r in rows if r.get("touchdown_sink_mps") is not None]
    banks = [r["bank_max_below_5m_deg"] for r in rows if r.get("bank_max_below_5m_deg") is not None]
    return {
        "runs": len(rows),
        "launches_ok": sum(bool(r.get("launch_ok")) for r in rows),
        "landings_ok": sum(landing_ok(r) for r in rows),
        "disarmed": sum(r.get("disarm_after_touchdown_s") is not None for r in rows),
        "across_p95_m": _percentile(across, 0.95),
        "along_p5_m": _percentile(along, 0.05),
        "along_p95_m": _percentile(along, 0.95),
        "sink_p95_mps": _percentile(sink, 0.95),
        "bank_max_below_5m_deg": round(max(banks), 2) if banks else None,
        "bank_over_10deg_below_5m": sum(b > BANK_MAX_DEG for b in banks),
        "not_flown": sum(r.get("error") is not None for r in rows),
    }


def _fly(args: tuple) -> dict:
    """One circuit's metrics; a flight that could not be flown (the daemon refused to start,
    the simulator failed) is a row with its ``error``, counted as neither launched nor landed."""
    from sitl.runners.orchestrate import run_sitl

    sc, out = args
    drawn = {
        "seed": sc.seed,
        "wind_mps": sc.wind_speed_mps,
        "wind_from_deg": sc.wind_from_deg,
        "heading_deg": sc.heading_deg,
    }
    try:
        m = run_sitl(sc, lockstep=True, out=out, gcs=None, report=False, progress=False, spin_us=0)
    except (RuntimeError, OSError, ValueError) as err:  # ProcessStartError is a RuntimeError
        return drawn | {"completed": False, "error": str(err).splitlines()[0][:300]}
    return m | drawn


def run_bench(runs: int, workers: int, out: Path, seed: int = 1, progress=None) -> tuple[dict, list[dict]]:
    """Fly ``runs`` varied circuits; (the summary, the rows), the touchdown plot in ``out``."""
    from sitl.runners.landing import draw_touchdowns

    sc = load_scenario("circuit")
    jobs = []
    for i in range(runs):
        folder = out / f"run{i:04d}"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "circuit.toml"
        path.write_text(vary_circuit(sc, seed + i).to_toml())  # the simulator reads it from disk
        jobs.append((load_scenario(str(path)), str(folder)))
    rows = []
    with ProcessPoolExecutor(workers) as pool:
        futures = [pool.submit(_fly, job) for job in jobs]
        for done, fut in enumerate(as_completed(futures), 1):
            rows.append(fut.result())
            if progress:
                progress(done, runs)
    rows.sort(key=lambda r: r["seed"])
    draw_touchdowns(rows, out / "touchdowns.png")
    keep = ("seed", "wind_mps", "wind_from_deg", "heading_deg", "completed", *FLIGHT_CYCLE_KEYS, "final_mode", "error")
    return summarise(rows), [{k: r.get(k) for k in keep} for r in rows]
