"""``minave bench survey``: the shipped survey plan flown to the disarm, a few seeds.

Each run flies the ``survey`` scenario (its plan ``survey.plan``: a hand-launched takeoff, 8
transects 800 m long and 60 m apart at 100 m with the camera every 40 m, a fixed-wing
landing pattern; 5 m/s across the transects) in lockstep under the real daemon, estimator
on, each with its own seed (sensor noise, turbulence). A run meets the survey's targets when
every item is reached in order, its photos are within ``PHOTO_SLACK`` of the plan's count,
their spacing error is at most ``SPACING_MAX_M``, the cross-track RMS over its transects is
at most ``XTRACK_MAX_M``, and it ends landed and disarmed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["SCENARIO", "run_bench", "summarise", "survey_ok"]

SCENARIO = "survey"
PHOTO_SLACK = 1
SPACING_MAX_M = 3.0
XTRACK_MAX_M = 1.5
ROW_KEYS = (
    "items_reached",
    "items_total",
    "all_items_reached_in_order",
    "photos",
    "photos_planned",
    "trigger_spacing_err_m",
    "transect_xtrack_rms_m",
)


def survey_ok(row: dict) -> bool:
    return bool(
        row.get("all_items_reached_in_order")
        and row.get("photos_planned") is not None
        and abs(row["photos"] - row["photos_planned"]) <= PHOTO_SLACK
        and row.get("trigger_spacing_err_m") is not None
        and row["trigger_spacing_err_m"] <= SPACING_MAX_M
        and row.get("transect_xtrack_rms_m") is not None
        and row["transect_xtrack_rms_m"] <= XTRACK_MAX_M
        and row.get("disarmed_on_ground")
    )


def _fly(seed: int, out: Path) -> dict:
    from sitl.runners.orchestrate import run_sitl

    m = run_sitl(SCENARIO, seed=seed, out=out / f"seed{seed}", gcs=None, report=False, progress=False)
    mission = m["mission"]
    row = {"seed": seed, **{k: mission[k] for k in ROW_KEYS}}
    row["transects_xtrack_rms_m"] = [t["xtrack_rms_m"] for t in mission["transects"]]
    row["sim_time_s"] = round(m["sim_time_s"], 1)
    row["land_distance_m"] = mission["items"][-1].get("distance_m")
    row["disarmed_on_ground"] = m.get("disarm_after_touchdown_s") is not None  # touched down, then disarmed
    row["ok"] = survey_ok(row)
    return row


def summarise(rows: list[dict]) -> dict:
    """The runs' worst figures against the targets (each run's own in its row)."""

    def worst(key: str) -> float | None:
        values = [r[key] for r in rows if r.get(key) is not None]
        return max(values) if values else None

    singles = [x for r in rows for x in r["transects_xtrack_rms_m"] if x is not None]
    return {
        "runs": len(rows),
        "met_targets": sum(r["ok"] for r in rows),
        "items_reached_in_order": sum(bool(r["all_items_reached_in_order"]) for r in rows),
        "items": rows[0]["items_total"] if rows else None,
        "photos_planned": rows[0]["photos_planned"] if rows else None,
        "worst_photo_miss": max(abs(r["photos"] - (r["photos_planned"] or 0)) for r in rows) if rows else None,
        "worst_trigger_spacing_err_m": worst("trigger_spacing_err_m"),
        "worst_transect_xtrack_rms_m": worst("transect_xtrack_rms_m"),
        "worst_single_transect_xtrack_rms_m": max(singles) if singles else None,
        "disarmed_on_ground": sum(bool(r["disarmed_on_ground"]) for r in rows),
        "worst_land_distance_m": worst("land_distance_m"),
        "longest_flight_s": worst("sim_time_s"),
    }


def run_bench(runs: int, out: Path, seed: int = 1, progress=None) -> tuple[dict, list[dict]]:
    """The runs one after another (each is most of a core already); (summary, rows)."""
    rows = []
    for k in range(runs):
        rows.append(_fly(seed + k, out))
        if progress is not None:
            progress(k + 1, runs)
    return summarise(rows), rows
