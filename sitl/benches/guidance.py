"""``minave bench guidance``: every law x path x start x wind on the kinematic ground.

Starts: 0, 100, 300 and 1000 m off the path (to its right; outside for the circle) at a
reference point, heading 0/90/180/270 degrees from the path tangent there. Wind: 0, 5, 10
and 18 m/s across the path's reference tangent, blowing from its left (18 m/s exceeds the
17 m/s airspeed). ``dubins_time_s`` is the still-air Dubins bound (length / airspeed, turn
radius from the bank limit at the airspeed) to any path point along its tangent. In wind it
is the same still-air figure: a reference, not a bound, since wind can help or hinder.
"""

from __future__ import annotations

import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path as FsPath

from autopilot.guidance import LAWS
from autopilot.guidance.common import GRAVITY_MPS2
from autopilot.guidance.paths import Circle, Lemniscate, Line, Path, Sinusoid
from sitl.runners.dubins import join_lower_bound
from sitl.runners.tracking import track_figures
from sitl.sim.kinematic import KinematicConfig, fly

__all__ = ["bench_paths", "bench_starts", "run_bench", "flight_metrics"]

LAW_NAMES = tuple(LAWS)
OFFSETS_M = (0.0, 100.0, 300.0, 1000.0)
HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)
WINDS_MPS = (0.0, 5.0, 10.0, 18.0)
SETTLE_S = 20.0


def bench_paths() -> dict[str, tuple[Path, float]]:
    """Bench paths and the reference parameter where starts are placed."""
    return {
        "line": (Line(0.0, 0.0, 0.0, 14_000.0), 3000.0),
        "circle": (Circle(0.0, 0.0, 250.0, True), 0.3),
        "sinusoid": (Sinusoid(100.0, 1200.0, 14_000.0, 0.0), 3000.0),
        "lemniscate": (Lemniscate(500.0), 0.3),
    }


def bench_starts(path: Path, t_ref: float, offsets=OFFSETS_M, headings=HEADINGS_DEG):
    p = path.at(t_ref)
    for off in offsets:
        if isinstance(path, Circle):
            n = path.cn + (path.radius + off) * math.cos(t_ref)
            e = path.ce + path.sign * (path.radius + off) * math.sin(t_ref)
        else:
            n = p.north_m - off * math.sin(p.tangent_rad)
            e = p.east_m + off * math.cos(p.tangent_rad)
        for hd in headings:
            yield f"{off:.0f}m/{hd:.0f}deg", (n, e, p.tangent_rad + math.radians(hd))


def flight_metrics(t_s, xtrack_m, bank_cmd_rad, course_rate_cmd, dt_record, wind_mps, path_end_s=None):
    """The tracking figures (sitl.runners.tracking) over path-following time, plus effort and bank."""
    n = len(t_s) if path_end_s is None else sum(1 for t in t_s if t < path_end_s)
    t_s, xtrack_m = t_s[:n], xtrack_m[:n]
    row = track_figures(t_s, xtrack_m, wind_mps)
    jt = row["join_time_s"]
    settled = [x for t, x in zip(t_s, xtrack_m, strict=True) if jt is not None and t >= jt + SETTLE_S]
    row["xtrack_rms_settled_m"] = math.sqrt(sum(x * x for x in settled) / len(settled)) if settled else None
    row["effort"] = sum(abs(w) for w in course_rate_cmd[:n]) * dt_record
    row["bank_max_deg"] = math.degrees(max(abs(b) for b in bank_cmd_rad))
    row["path_end_s"] = path_end_s
    return row


@dataclass(frozen=True)
class _Job:
    law: str
    path_name: str
    start_name: str
    start: tuple[float, float, float]
    wind_mps: float
    duration_s: float
    dubins_time_s: float


def _run(job: _Job) -> dict:
    path, t_ref = bench_paths()[job.path_name]
    tangent = path.at(t_ref).tangent_rad
    to_right = tangent + math.pi / 2
    cfg = KinematicConfig(
        wind_north_mps=job.wind_mps * math.cos(to_right), wind_east_mps=job.wind_mps * math.sin(to_right)
    )
    res = fly(job.law, path, job.start, job.duration_s, cfg, record_every=10, time_calls=True)
    row = {
        "law": job.law,
        "path": job.path_name,
        "start": job.start_name,
        "wind_mps": job.wind_mps,
        "dubins_time_s": job.dubins_time_s,
    }
    row.update(
        flight_metrics(
            res.t_s,
            res.xtrack_m,
            res.bank_cmd_rad,
            res.course_rate_cmd_rps,
            10 * cfg.dt_s,
            job.wind_mps,
            res.path_end_s,
        )
    )
    row["bank_flown_max_deg"] = math.degrees(max(abs(b) for b in res.bank_rad))
    row["us_per_step"] = statistics.median(res.law_call_us)
    return row


def _dubins(args) -> float:
    path_name, start, airspeed, bank_deg = args
    path, _ = bench_paths()[path_name]
    radius = airspeed**2 / (GRAVITY_MPS2 * math.tan(math.radians(bank_deg)))
    return join_lower_bound(start, path, radius, samples=2000) / airspeed


def run_bench(
    laws=LAW_NAMES, winds=WINDS_MPS, offsets=OFFSETS_M, duration_s: float = 400.0, workers: int = 2, progress=None
) -> list[dict]:
    starts = [(pn, sn, st) for pn, (p, t_ref) in bench_paths().items() for sn, st in bench_starts(p, t_ref, offsets)]
    with ProcessPoolExecutor(workers) as pool:
        bounds = list(pool.map(_dubins, [(pn, st, 17.0, 17.0) for pn, _, st in starts]))
        jobs = [
            _Job(law, pn, sn, st, w, duration_s, db)
            for law in laws
            for w in winds
            for (pn, sn, st), db in zip(starts, bounds, strict=True)
        ]
        rows = []
        for i, row in enumerate(pool.map(_run, jobs, chunksize=4)):
            rows.append(row)
            if progress:
                progress(i + 1, len(jobs))
    return rows


def summarise(rows: list[dict]) -> str:
    lines = [
        f"{'law':9} {'wind':>5} {'joined':>8} {'held':>6} {'join/dubins':>11} {'worst':>6} {'rms m':>7} "
        f"{'settled':>8} {'max m':>7} {'overshoot':>9} {'bank':>5} {'us/step':>8}"
    ]
    for law in dict.fromkeys(r["law"] for r in rows):
        for wind in dict.fromkeys(r["wind_mps"] for r in rows):
            sel = [r for r in rows if r["law"] == law and r["wind_mps"] == wind]
            joined = [r for r in sel if r["join_time_s"] is not None]
            ratios = [r["join_time_s"] / r["dubins_time_s"] for r in joined if r["dubins_time_s"] > 1.0]
            rms = [r["xtrack_rms_m"] for r in joined]
            settled = [r["xtrack_rms_settled_m"] for r in joined if r["xtrack_rms_settled_m"] is not None]
            xmax = [r["xtrack_max_after_join_m"] for r in joined]

            def fmt(xs, f="{:.3f}", agg=statistics.median):
                return f.format(agg(xs)) if xs else "-"

            lines.append(
                f"{law:9} {wind:5.0f} {len(joined):>3}/{len(sel):<4} {sum(r['held'] for r in sel):>6} "
                f"{fmt(ratios, '{:.2f}'):>11} {fmt(ratios, '{:.2f}', max):>6} "
                f"{fmt(rms):>7} {fmt(settled):>8} {fmt(xmax, '{:.2f}', max):>7} "
                f"{max(r['overshoot_m'] for r in sel):9.1f} "
                f"{max(r['bank_max_deg'] for r in sel):5.1f} "
                f"{statistics.median(r['us_per_step'] for r in sel):8.1f}"
            )
    lines.append(
        "joined: within 2 m for 10 s; held: joined and never beyond the wind's bound after (5 m to "
        "5 m/s, 10 m from 10 m/s); join/dubins: median and worst over starts with a bound > 1 s; "
        "rms: median over joined flights of the RMS after joining; settled: from 20 s after joining; "
        "max: worst |xtrack| after joining; overshoot: worst excursion past the path on the first "
        "crossing; bank: the law's largest demand."
    )
    return "\n".join(lines)


def write_json(rows: list[dict], path: FsPath) -> None:
    keys = (
        "law",
        "path",
        "start",
        "wind_mps",
        "join_time_s",
        "dubins_time_s",
        "xtrack_rms_m",
        "effort",
        "bank_max_deg",
        "us_per_step",
        "xtrack_rms_settled_m",
        "held",
        "xtrack_max_after_join_m",
        "overshoot_m",
        "path_end_s",
        "bank_flown_max_deg",
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([{k: r[k] for k in keys} for r in rows], indent=1))
