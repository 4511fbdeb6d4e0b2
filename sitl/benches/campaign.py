"""``minave bench campaign``: the four paths flown by the Lyapunov law and NPFG on the same seeds.

Each path (the figure eight, the sinusoid, the circle and the waypoint box: the scenarios in
``PATHS``) is flown ``runs`` times with its start, wind (0-10 m/s from any direction),
turbulence (light or moderate) and field elevation (0-3000 m) varied by the seed
(``sitl.runners.campaign.vary``), 6-DoF in lockstep, under each law on the same seeds: on the
simulator's truth (the law and the loops alone: the targets) and, beside it, on the estimate
(reported, not a target). Per path and law: ``held`` (runs never more than HELD_BOUND_M off
after joining; a run that never joined is not held), ``paired_wins`` (runs whose cross-track
RMS after joining is at or below the other law's on the same seed), ``xtrack_rms_p95_m`` and
``bank_max_deg`` (the largest true bank of any run). The targets: held in at least 63 of 64
runs on every path, paired_wins at least 60 of 64, the bank never above NAV_BANK_MAX + 1 deg.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from sitl.runners.campaign import VARIED, campaign, paired

__all__ = ["PATHS", "LAWS", "HELD_BOUND_M", "summarise", "table", "run_bench"]

PATHS = {"figure_eight": "lemniscate", "sinusoid": "paper_sinusoid", "circle": "circle_loiter", "box": "waypoints_box"}
LAWS = ("lyapunov", "npfg")
HELD_BOUND_M = 5.0


def _held(r: dict) -> bool:
    worst = r.get("xtrack_max_after_join_m")
    return r.get("join_time_s") is not None and worst is not None and worst <= HELD_BOUND_M


def _p95(values: list[float]) -> float | None:
    if not values:
        return None
    values = sorted(values)
    return round(values[min(len(values) - 1, max(0, math.ceil(0.95 * len(values)) - 1))], 3)


def summarise(rows: list[dict]) -> dict:
    """Per law: held, paired wins (against the other law), p95 of the cross-track RMS, worst bank."""
    out: dict = {}
    for law, other in (LAWS, LAWS[::-1]):
        mine = [r for r in rows if r["law"] == law]
        _, wins, pairs = paired(rows, law, other)
        rms = [r["xtrack_rms_m"] for r in mine if r.get("xtrack_rms_m") is not None]
        banks = [r["bank_max_deg"] for r in mine if r.get("bank_max_deg") is not None]
        out[law] = {
            "runs": len(mine),
            "held": sum(_held(r) for r in mine),
            "paired_wins": wins,
            "pairs": pairs,
            "xtrack_rms_p95_m": _p95(rms),
            "bank_max_deg": round(max(banks), 2) if banks else None,
        }
    return out


FIGURES = ("runs", "held", "paired_wins", "pairs", "xtrack_rms_p95_m", "bank_max_deg")


def table(summary: dict) -> str:
    """The summary as a Markdown table: a row per source (truth, estimator), path and law."""
    lines = [
        f"{summary['runs_per_path']} runs per path from seed {summary['seed']}, held: never more than "
        f"{summary['held_bound_m']} m off after joining",
        "",
        "| source | path | law | " + " | ".join(FIGURES) + " |",
        "|" + "---|" * (3 + len(FIGURES)),
    ]
    for source in ("truth", "estimator"):
        for path, laws in summary.get(source, {}).items():
            for law, figures in laws.items():
                cells = " | ".join("-" if figures[k] is None else str(figures[k]) for k in FIGURES)
                lines.append(f"| {source} | {path} | {law} | {cells} |")
    return "\n".join(lines)


def run_bench(
    runs: int, workers: int, out: Path, seed: int = 1, estimator: bool = True, progress=None
) -> tuple[dict, list[dict]]:
    """(summary: {"truth"|"estimator": {path: {law: figures}}}, every run's row)."""
    rows: list[dict] = []
    summary: dict = {"runs_per_path": runs, "seed": seed, "held_bound_m": HELD_BOUND_M}
    with ProcessPoolExecutor(workers) as pool:
        for truth in (True, False) if estimator else (True,):
            source = "truth" if truth else "estimator"
            summary[source] = {}
            for path, scenario in PATHS.items():
                flown = campaign(
                    scenario,
                    runs,
                    set(VARIED),
                    pool,
                    out / source / path,
                    seed,
                    progress=progress,
                    truth=truth,
                    laws=LAWS,
                )
                rows += [r | {"path": path, "source": source} for r in flown]
                summary[source][path] = summarise(flown)
    return summary, rows
