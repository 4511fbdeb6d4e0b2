"""``minave campaign``: Monte-Carlo SITL flights on a local process pool or a Dask cluster.

Both back ends are used through the same concurrent.futures interface (a
ProcessPoolExecutor, or a Dask ``Client.get_executor()``), so the code path is one. Each
run is a full lockstep SITL flight (simulator + daemon processes) of the scenario with
its start, wind, turbulence and/or field elevation varied by the run's seed. With several laws each seed
is flown under each of them (the same start, wind, air and turbulence) and a paired table
compares them run by run: who wins on cross-track RMS after joining. Each run's board is first calibrated on a
stand (gyros and level, ``sitl.runners.stand``), as its user would before flying, unless
``calibrate`` is off: a flight's sensors then keep their seeded biases uncorrected. With
``truth`` the law flies the simulator's truth (the loops alone, the estimate out of it).
"""

from __future__ import annotations

import json
import math
import random
import statistics
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from sitl.sim.scenario import Scenario, load_scenario

__all__ = ["run_campaign", "campaign", "vary", "paired", "VARIED"]


WIND_MAX_MPS = 10.0  # the strongest steady wind a varied run draws by default
ELEVATION_MAX_M = 3000.0  # the highest field a varied run draws: thin air (JSBSim's atmosphere)
TURBULENCE = ("light", "moderate")  # what a varied turbulence draws
VARIED = ("start", "wind", "turbulence", "elevation")
# an open path's varied start is drawn again (up to START_DRAWS times, then the scenario's own)
# until the nearest path point lies within the path's first START_SHARE: the particle starts
# at the nearest point, and a start beside a box's last leg flew only its last 50 m
START_SHARE = 0.25
START_DRAWS = 20


def vary(sc: Scenario, seed: int, what: set[str], wind_max_mps: float = WIND_MAX_MPS) -> Scenario:
    rng = random.Random(seed)
    changes: dict = {"seed": seed}
    if "start" in what:
        changes.update(_start(sc, rng))
    if "wind" in what:
        changes.update(wind_speed_mps=rng.uniform(0.0, wind_max_mps), wind_from_deg=rng.uniform(0, 360))
    if "turbulence" in what:
        changes.update(turbulence=rng.choice(TURBULENCE))
    if "elevation" in what:  # the field's altitude; the path and the height above it unchanged
        changes.update(terrain_m=rng.uniform(0.0, ELEVATION_MAX_M))
    return replace(sc, **changes)


def _start(sc: Scenario, rng: random.Random) -> dict:
    """A start 200 m north or south and 300 m east or west of the scenario's, any heading; on an
    open path one whose nearest path point lies in the path's first START_SHARE."""
    from autopilot.guidance.paths import path_from_spec

    path = path_from_spec(sc.path) if sc.path else None
    north, east = sc.north_m, sc.east_m
    for _ in range(START_DRAWS):
        n, e = sc.north_m + rng.uniform(-200, 200), sc.east_m + rng.uniform(-300, 300)
        if path is None or path.closed:
            north, east = n, e
            break
        share = (path.nearest(n, e) - path.t_start) / (path.t_end - path.t_start)
        if share <= START_SHARE:
            north, east = n, e
            break
    return {"north_m": north, "east_m": east, "heading_deg": rng.uniform(-180, 180)}


def _fly(args: tuple) -> dict:
    from sitl.runners.orchestrate import run_sitl

    sc, out, duration, calibrate, truth = args
    m = run_sitl(
        sc,
        lockstep=True,
        out=out,
        gcs=None,
        report=False,
        progress=False,
        duration_s=duration,
        spin_us=0,  # flights share the cores: a spinning wait would take one from a neighbour
        calibrate=calibrate,
        truth=truth,
    )
    return m | {
        "start_north_m": sc.north_m,
        "start_east_m": sc.east_m,
        "heading_deg": sc.heading_deg,
        "wind_mps": sc.wind_speed_mps,
        "turbulence": sc.turbulence,
        "terrain_m": sc.terrain_m,
    }


def campaign(
    scenario: str,
    runs: int,
    what: set[str],
    executor: Executor,
    out: Path,
    seed: int = 1,
    duration: float | None = None,
    progress=None,
    wind_max_mps: float = WIND_MAX_MPS,
    calibrate: bool = True,
    truth: bool = False,
    laws: tuple[str, ...] = (),
) -> list[dict]:
    """Each seed's flight, under the scenario's law or under each of ``laws`` (same seeds)."""
    sc = load_scenario(scenario)
    jobs = []
    for i in range(runs):
        variant = vary(sc, seed + i, what, wind_max_mps)
        for law in laws or (sc.law,):
            # a scenario file per run: the simulator process reads the scenario from disk
            folder = out / (f"run{i:04d}" if not laws else f"run{i:04d}_{law}")
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"{sc.name}.toml"
            path.write_text(replace(variant, law=law).to_toml())
            jobs.append((load_scenario(str(path)), str(folder), duration, calibrate, truth))
    futures = [executor.submit(_fly, job) for job in jobs]
    rows = []
    for done, fut in enumerate(as_completed(futures), 1):
        rows.append(fut.result())
        if progress:
            progress(done, len(futures))
    return sorted(rows, key=lambda r: (r["seed"], r["law"]))


def paired(rows: list[dict], law_a: str, law_b: str) -> tuple[list[str], int, int]:
    """The paired table of two laws flown on the same seeds: per seed each law's cross-track
    RMS after joining, its worst after joining and whether it held, and the winner (the lower
    RMS; a law that never joined loses). Returns (lines, A's wins, pairs)."""
    by_seed: dict[int, dict[str, dict]] = {}
    for r in rows:
        by_seed.setdefault(r["seed"], {})[r["law"]] = r
    lines = [
        f"{'seed':>6} {'wind':>5} {'elev':>6}  {law_a + ' rms/max':>20}  {law_b + ' rms/max':>20}  winner",
    ]
    wins = pairs = 0

    def cell(r: dict) -> str:
        rms, worst = r["xtrack_rms_m"], r["xtrack_max_after_join_m"]
        return "not joined" if rms is None else f"{rms:.3f}/{worst:.2f}{'' if r['held'] else ' !'}"

    for s, pair in sorted(by_seed.items()):
        if law_a not in pair or law_b not in pair:
            continue
        a, b = pair[law_a], pair[law_b]
        rms_a, rms_b = (math.inf if r["xtrack_rms_m"] is None else r["xtrack_rms_m"] for r in (a, b))
        a_wins = rms_a <= rms_b and math.isfinite(rms_a)
        wins += a_wins
        pairs += 1
        lines.append(
            f"{s:>6} {a['wind_mps']:5.1f} {a['terrain_m']:6.0f}  {cell(a):>20}  {cell(b):>20}  "
            f"{law_a if a_wins else law_b}"
        )
    lines.append(f"{law_a} at or below {law_b} on cross-track RMS after joining in {wins} of {pairs} paired runs")
    return lines, wins, pairs


def summary(rows: list[dict]) -> str:
    def stat(key, fn):
        values = [r[key] for r in rows if r[key] is not None]
        return f"{fn(values):.3f}" if values else "-"

    def p95(values):
        values = sorted(values)
        return values[min(len(values) - 1, int(0.95 * len(values)))]

    joined = sum(r["join_time_s"] is not None for r in rows)
    lines = [
        f"runs {len(rows)}, joined {joined}, completed {sum(r['completed'] for r in rows)}",
        f"{'metric':18} {'median':>9} {'p95':>9} {'max':>9}",
    ]
    for key in ("xtrack_rms_m", "join_time_s", "bank_max_deg", "roll_err_sd_deg"):
        lines.append(f"{key:18} {stat(key, statistics.median):>9} {stat(key, p95):>9} {stat(key, max):>9}")
    biases = [r["roll_err_mean_deg"] for r in rows if r.get("roll_err_mean_deg") is not None]
    if biases:  # each board's own roll bias: its spread over the boards, and the worst
        spread = math.sqrt(sum(b * b for b in biases) / len(biases))
        lines.append(f"roll_err_mean_deg  RMS over runs {spread:.3f}, largest {max(biases, key=abs):.3f}")
    return "\n".join(lines)


def histograms(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    rms = [r["xtrack_rms_m"] for r in rows if r["xtrack_rms_m"] is not None]
    join = [r["join_time_s"] for r in rows if r["join_time_s"] is not None]
    axes[0].hist(rms, bins=max(5, int(math.sqrt(len(rms)) * 2)), color="C0")
    axes[0].set_xlabel("cross-track RMS after joining [m]")
    axes[0].set_ylabel("runs")
    axes[1].hist(join, bins=max(5, int(math.sqrt(len(join)) * 2)), color="C1")
    axes[1].set_xlabel("join time [s]")
    fig.suptitle(f"Monte-Carlo campaign, {len(rows)} runs")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_campaign(
    scenario: str,
    runs: int,
    vary_csv: str,
    out: str | Path,
    dask: str | None,
    workers: int,
    seed: int,
    duration_s: float | None,
    wind_max_mps: float = WIND_MAX_MPS,
    calibrate: bool = True,
    truth: bool = False,
    laws: tuple[str, ...] = (),
) -> int:
    """``minave campaign``: Monte-Carlo flights on a process pool or Dask; summary and
    histograms, per law, and the paired table of the first two laws."""
    from sitl.runners.progress import progress

    what = {w.strip() for w in vary_csv.split(",") if w.strip()}
    if not what <= set(VARIED):
        print(f"minave campaign: error: --vary takes {', '.join(VARIED)}, got {vary_csv!r}", file=sys.stderr)
        return 2
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cluster = client = None
    if dask:
        from dask.distributed import Client, LocalCluster

        if dask == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(dask)
        executor = client.get_executor()
    else:
        executor = ProcessPoolExecutor(workers)
    try:
        rows = campaign(
            scenario, runs, what, executor, out, seed, duration_s, progress, wind_max_mps, calibrate, truth, laws
        )
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        if not dask:
            executor.shutdown()
    (out / "campaign.json").write_text(json.dumps(rows, indent=1))
    histograms(rows, out / "campaign.png")
    for law in sorted({r["law"] for r in rows}):
        print(f"law {law}")
        print(summary([r for r in rows if r["law"] == law]))
    if len(laws) >= 2:
        lines, _, _ = paired(rows, laws[0], laws[1])
        print("\n".join(lines))
    print(f"wrote {out}/campaign.json and {out}/campaign.png")
    if load_scenario(scenario).on_ground:  # flights to a landing: where they touched down
        from sitl.runners.landing import draw_touchdowns

        draw_touchdowns(rows, out / "touchdowns.png")
        print(f"wrote {out}/touchdowns.png")
    return 0
