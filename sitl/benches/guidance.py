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
from autopilot.guidance.dubins import join_lower_bound
from autopilot.guidance.paths import Circle, Lemniscate, Line, Path, Sinusoid
from sitl.runners.tracking import least_overshoot_m, track_figures
from sitl.sim.kinematic import KinematicConfig, fly

__all__ = ["bench_paths", "bench_starts", "bench_wind", "run_bench", "flight_metrics"]

LAW_NAMES = tuple(LAWS)
OFFSETS_M = (0.0, 100.0, 300.0, 1000.0)
HEADINGS_DEG = (0.0, 90.0, 180.0, 270.0)
WINDS_MPS = (0.0, 5.0, 10.0, 18.0)
SETTLE_S = 20.0
AIRSPEED_MPS = KinematicConfig.airspeed_mps  # the bounds' airspeed and bank: the ground's own
BANK_MAX_DEG = KinematicConfig.bank_max_deg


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


def flight_metrics(t_s, xtrack_m, bank_cmd_rad, course_rate_cmd, dt_record, wind_mps, path_end_s=None, positions=None):
    """The tracking figures (sitl.runners.tracking) over path-following time, plus effort and
    bank; ``positions`` (path, north, east of the samples) reads the overshoot on the branch joined."""
    n = len(t_s) if path_end_s is None else sum(1 for t in t_s if t < path_end_s)
    t_s, xtrack_m = t_s[:n], xtrack_m[:n]
    if positions is not None:
        positions = (positions[0], positions[1][:n], positions[2][:n])
    row = track_figures(t_s, xtrack_m, wind_mps, positions)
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
    overshoot_least_m: float


def bench_wind(path: Path, t_ref: float, wind_mps: float) -> tuple[float, float]:
    """(north, east) of a wind across the path's reference tangent, blowing from its left."""
    to_right = path.at(t_ref).tangent_rad + math.pi / 2
    return wind_mps * math.cos(to_right), wind_mps * math.sin(to_right)


def _run(job: _Job) -> dict:
    path, t_ref = bench_paths()[job.path_name]
    wind_north, wind_east = bench_wind(path, t_ref, job.wind_mps)
    cfg = KinematicConfig(wind_north_mps=wind_north, wind_east_mps=wind_east)
    res = fly(job.law, path, job.start, job.duration_s, cfg, record_every=10, time_calls=True)
    row = {
        "law": job.law,
        "path": job.path_name,
        "start": job.start_name,
        "wind_mps": job.wind_mps,
        "dubins_time_s": job.dubins_time_s,
        "overshoot_least_m": job.overshoot_least_m,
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
            (path, res.north_m, res.east_m),
        )
    )
    row["bank_flown_max_deg"] = math.degrees(max(abs(b) for b in res.bank_rad))
    calls = sorted(res.law_call_us)
    row["us_per_step"] = statistics.median(calls)
    row["us_p99"] = calls[min(int(0.99 * len(calls)), len(calls) - 1)]
    return row


def _dubins(args) -> float:
    path_name, start, airspeed, bank_deg = args
    path, _ = bench_paths()[path_name]
    radius = airspeed**2 / (GRAVITY_MPS2 * math.tan(math.radians(bank_deg)))
    return join_lower_bound(start, path, radius, samples=2000) / airspeed


def _least_overshoot(args) -> float:
    path_name, start, wind_mps, airspeed, bank_deg = args
    path, t_ref = bench_paths()[path_name]
    return least_overshoot_m(path, start, airspeed, math.radians(bank_deg), *bench_wind(path, t_ref, wind_mps))


def run_bench(
    laws=LAW_NAMES, winds=WINDS_MPS, offsets=OFFSETS_M, duration_s: float = 400.0, workers: int = 2, progress=None
) -> list[dict]:
    starts = [(pn, sn, st) for pn, (p, t_ref) in bench_paths().items() for sn, st in bench_starts(p, t_ref, offsets)]
    with ProcessPoolExecutor(workers) as pool:
        bounds = list(pool.map(_dubins, [(pn, st, AIRSPEED_MPS, BANK_MAX_DEG) for pn, _, st in starts]))
        cases = [(w, pn, sn, st, db) for w in winds for (pn, sn, st), db in zip(starts, bounds, strict=True)]
        least = list(pool.map(_least_overshoot, [(pn, st, w, AIRSPEED_MPS, BANK_MAX_DEG) for w, pn, _, st, _ in cases]))
        jobs = [
            _Job(law, pn, sn, st, w, duration_s, db, lo)
            for law in laws
            for (w, pn, sn, st, db), lo in zip(cases, least, strict=True)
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
        f"{'settled':>8} {'max m':>7} {'overshoot':>9} {'avoidable':>9} {'bank':>5} {'us/step':>8} {'p99 us':>7}"
    ]
    for law in dict.fromkeys(r["law"] for r in rows):
        for wind in dict.fromkeys(r["wind_mps"] for r in rows):
            sel = [r for r in rows if r["law"] == law and r["wind_mps"] == wind]
            joined = [r for r in sel if r["join_time_s"] is not None]
            ratios = _join_ratios(sel)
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
                f"{max(_avoidable(r) for r in sel):9.1f} "
                f"{max(r['bank_max_deg'] for r in sel):5.1f} "
                f"{statistics.median(r['us_per_step'] for r in sel):8.1f} "
                f"{max(r['us_p99'] for r in sel):7.1f}"
            )
    lines.append(
        "joined: within 2 m for 10 s; held: joined and never beyond the wind's bound after (5 m to "
        "5 m/s, 10 m from 10 m/s); join/dubins: median and worst over starts with a bound > 1 s; "
        "rms: median over joined flights of the RMS after joining; settled: from 20 s after joining; "
        "max: worst |xtrack| after joining; overshoot: worst excursion past the path on the crossing "
        "that ends the approach; avoidable: worst overshoot beyond the least a full-bank turn allows "
        "from that start in that wind; bank: the law's largest demand; us/step: the median flight's "
        "median call; p99 us: the slowest flight's 99th percentile call."
    )
    lines += ["", f"{'calm, by path':24} " + " ".join(f"{p:>17}" for p in bench_paths())]
    lines.append(f"{'law':24} " + " ".join(f"{'median  worst':>17}" for _ in bench_paths()))
    for law in dict.fromkeys(r["law"] for r in rows):
        cells = []
        for path_name in bench_paths():
            sel = [r for r in rows if r["law"] == law and r["wind_mps"] == 0.0 and r["path"] == path_name]
            ratios = _join_ratios(sel)
            cells.append(f"{statistics.median(ratios):8.2f} {max(ratios):6.2f}" if ratios else f"{'-':>17}")
        lines.append(f"{law + ' join/dubins':24} " + " ".join(f"{c:>17}" for c in cells))
    return "\n".join(lines)


def _join_ratios(rows: list[dict]) -> list[float]:
    """Join time over the Dubins bound, for the joined flights whose bound is over 1 s."""
    return [
        r["join_time_s"] / r["dubins_time_s"] for r in rows if r["join_time_s"] is not None and r["dubins_time_s"] > 1.0
    ]


def _avoidable(row: dict) -> float:
    """The overshoot beyond what no law could avoid from the flight's start."""
    return max(row["overshoot_m"] - row["overshoot_least_m"], 0.0)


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
        "us_p99",
        "xtrack_rms_settled_m",
        "held",
        "xtrack_max_after_join_m",
        "overshoot_m",
        "overshoot_least_m",
        "path_end_s",
        "bank_flown_max_deg",
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([{k: r[k] for k in keys} for r in rows], indent=1))
