"""The flight report: the paper's Figs. 7-13 for one SITL flight, plus speed and height and
the cross-track error after the join; ``compare.png`` for ``minave compare``.

Reads ``truth.json`` (the simulator's truth, path frame) and the daemon's guidance internals
from a run folder: from its newest DataFlash log (``logs/``, the LYAP, ATT, CTUN, AETR and POS
records, read by pymavlink's DFReader), or from ``onboard.csv`` where the run has no log, and
writes PNGs to ``report/``. ``draw_log_report`` draws the same figures from any ``.bin`` alone
(a real flight's: the estimate stands for the truth, the law's particle for the path). Each figure states
its units, and the path figure states how the paper's eq. 30 was interpreted (below the
axes, where it covers nothing). A map is framed on what it shows, the flown track and the
stretch of the path it followed (``frame_map``); an error after the join on that error and
zero (``frame_error``), so the approach's hundreds of metres never flatten a metre.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from autopilot.guidance.paths import Path as GuidancePath  # noqa: E402
from autopilot.guidance.paths import path_from_spec  # noqa: E402
from sitl.runners.orchestrate import MISSION_FILE, REPORT_DIR  # noqa: E402
from sitl.runners.tracking import cross_track, join_time  # noqa: E402
from sitl.sim.scenario import Scenario  # noqa: E402

__all__ = [
    "draw_report",
    "draw_log_report",
    "series_from_bin",
    "newest_log",
    "draw_compare",
    "path_figure",
    "mission_figure",
    "errors_figure",
    "xtrack_figure",
    "compare_figure",
    "covered_path",
    "frame_map",
    "frame_error",
]

INTERPRETATION = (
    "Paper eq. 30 (xs = rho t, ys = rho sin t, rho = 1/1000) read as docs/law.md section 6 does:\n"
    "a sinusoid of amplitude 100 m and wavelength 1200 m (its Fig. 7 spans 0-1200 m)."
)
MAP_MARGIN = 0.06  # of the framed extent, each side
MIN_MAP_SPAN_M = 20.0  # a straight track framed no narrower than this
MAX_EQUAL_SCALE_RATIO = 3.0  # a frame more elongated than this is drawn at two scales, and says so
MIN_ERROR_SPAN_M = 0.1  # an error plot after the join framed no flatter than this
HINT_STRIDE = 10  # every tenth flown sample places the stretch of the path the flight covered


def newest_log(folder: Path) -> Path | None:
    """The newest numbered ``.bin`` in ``folder`` (LASTLOG.TXT's, else the highest number)."""
    try:
        named = folder / f"{int((folder / 'LASTLOG.TXT').read_text().strip()):08d}.BIN"
        if named.exists():
            return named
    except (OSError, ValueError):
        pass
    logs = sorted((p for p in folder.glob("*.BIN") if p.stem.isdigit()), key=lambda p: int(p.stem))
    return logs[-1] if logs else None


def series_from_bin(path: Path) -> tuple[dict, dict]:
    """(flown, onboard) from a DataFlash log, on the 10 Hz records' times: ``flown`` as
    truth.json's keys (the estimate: LYAP's position in the path frame, POS, ATT, CTUN, GPS),
    ``onboard`` as onboard.csv's (NaN where the law ran no particle)."""
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    kinds = ["CTUN", "LYAP", "AETR", "POS", "ATT", "GPS"]
    at: dict[int, dict] = {}
    gps = None
    while (m := reader.recv_match(type=kinds)) is not None:
        kind = m.get_type()
        if kind == "GPS":
            gps = m
            continue
        row = at.setdefault(m.TimeUS, {})
        row[kind] = m
        if kind == "CTUN" and gps is not None:
            row["GPS"] = gps
    rows = [at[t] for t in sorted(at) if "CTUN" in at[t] and "POS" in at[t]]
    nan = float("nan")

    def column(kind: str, field: str, scale: float = 1.0) -> np.ndarray:
        return np.array([getattr(r[kind], field) * scale if kind in r else nan for r in rows])

    t = np.array([r["CTUN"].TimeUS * 1e-6 for r in rows])
    rad = np.pi / 180.0
    flown = {
        "t_s": t,
        "north_m": column("LYAP", "VN"),
        "east_m": column("LYAP", "VE"),
        "lat_deg": column("POS", "Lat"),
        "lon_deg": column("POS", "Lng"),
        "alt_m": column("POS", "RelHomeAlt"),
        "roll_rad": column("CTUN", "Roll", rad),
        "pitch_rad": column("CTUN", "Pitch", rad),
        "airspeed_mps": column("CTUN", "As"),
        "airspeed_dem_mps": column("CTUN", "AsT"),
        "ground_speed_mps": column("GPS", "Spd"),
        "course_rad": column("GPS", "GCrs", rad),
    }
    onboard = {
        "t_s": t,
        "es_m": column("LYAP", "Es"),
        "ed_m": column("LYAP", "Ed"),
        "course_err_rad": column("LYAP", "PsiE"),
        "particle_t": column("LYAP", "S"),
        "particle_rate_mps": column("LYAP", "SDot"),
        "course_rate_cmd_rps": column("LYAP", "Wd"),
        "curvature_1pm": column("LYAP", "Kap"),
        "roll_u": column("LYAP", "U"),
        "bank_cmd_rad": column("CTUN", "NavRoll", rad),
        "aileron": column("AETR", "Ail", 1 / 4500.0),
        "north_m": flown["north_m"],
        "east_m": flown["east_m"],
        "path_north_m": column("LYAP", "PN"),
        "path_east_m": column("LYAP", "PE"),
        "airspeed_mps": flown["airspeed_mps"],
        "lat_deg": flown["lat_deg"],
        "lon_deg": flown["lon_deg"],
    }
    return flown, onboard


def _load(out: Path) -> tuple[dict, dict]:
    truth = {k: np.asarray(v) for k, v in json.loads((out / "truth.json").read_text()).items()}
    onboard: dict[str, np.ndarray] = {}
    log = newest_log(out / "logs")
    if log is not None:
        onboard = series_from_bin(log)[1]
    elif (out / "onboard.csv").exists():
        with open(out / "onboard.csv") as f:
            rows = list(csv.DictReader(f))
        for key in rows[0] if rows else []:
            onboard[key] = np.array([float(r[key]) for r in rows])
    return truth, onboard


def _path_xy(path: GuidancePath, t0: float, t1: float, samples: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    pts = np.array([path.position(t) for t in np.linspace(t0, t1, samples)])
    return pts[:, 0], pts[:, 1]


def covered_path(path: GuidancePath, tracks: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) of the stretch of the path the flights followed: on an open path from the
    nearest point of the first flown sample to the farthest reached (the rest of a 5 km line is
    not what a 60 s flight is judged against); a closed path whole."""
    if path.closed:
        return _path_xy(path, path.t_start, path.t_end)
    hints = [h for north, east in tracks for h in cross_track(path, north[::HINT_STRIDE], east[::HINT_STRIDE])[1]]
    return _path_xy(path, min(hints), max(hints))


def frame_map(ax, norths: list[np.ndarray], easts: list[np.ndarray]) -> bool:
    """Limits around everything drawn on a north/east map (with MAP_MARGIN): one scale on both
    axes where the frame is no more elongated than MAX_EQUAL_SCALE_RATIO, else each axis its own
    (a 100 m sinusoid 5 km long stays readable). True where the scales differ."""
    north, east = np.concatenate(norths), np.concatenate(easts)
    spans = []
    for values, set_lim in ((east, ax.set_xlim), (north, ax.set_ylim)):
        lo, hi = float(np.min(values)), float(np.max(values))
        pad = max(hi - lo, MIN_MAP_SPAN_M) * MAP_MARGIN + max(MIN_MAP_SPAN_M - (hi - lo), 0.0) / 2
        set_lim(lo - pad, hi + pad)
        spans.append(hi - lo + 2 * pad)
    two_scales = max(spans) / min(spans) > MAX_EQUAL_SCALE_RATIO
    ax.set_aspect("auto" if two_scales else "equal", adjustable="box")
    return two_scales


def frame_error(ax, values: np.ndarray) -> None:
    """y limits around an error series and zero (MAP_MARGIN each side), so a metre-level error
    after the join fills the panel."""
    lo, hi = min(float(np.min(values)), 0.0), max(float(np.max(values)), 0.0)
    pad = max(hi - lo, MIN_ERROR_SPAN_M) * MAP_MARGIN
    ax.set_ylim(lo - pad, hi + pad)


def _save(fig, folder: Path, name: str) -> None:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=110)
    plt.close(fig)


def path_figure(sc: Scenario, truth: dict, metrics: dict):
    """Fig. 7: the desired path over the stretch flown, the flown track and its start, framed
    on them; beside it the track on a latitude/longitude grid."""
    path = path_from_spec(sc.path)
    pn, pe = covered_path(path, [(truth["north_m"], truth["east_m"])])
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6))
    ax.plot(pe, pn, "k--", lw=1.2, label="desired path")
    ax.plot(truth["east_m"], truth["north_m"], "C0", lw=1.5, label="flown (truth)")
    ax.plot(truth["east_m"][0], truth["north_m"][0], "go", label="start")
    two_scales = frame_map(ax, [pn, truth["north_m"]], [pe, truth["east_m"]])
    scale = " (not to the east axis's scale)" if two_scales else ""
    ax.set_xlabel("east [m]")
    ax.set_ylabel(f"north [m]{scale}")
    ax.set_title(f"Fig. 7: desired vs flown path ({metrics.get('law', '')}, {sc.name})")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    # below the axis's label, outside the axes (the layout makes room for it)
    footnote = INTERPRETATION if sc.path.get("type") == "sinusoid" else f"path: {sc.path['type']}"
    ax.annotate(
        footnote,
        (0.0, 0.0),
        xycoords="axes fraction",
        xytext=(0, -38),
        textcoords="offset points",
        fontsize=7,
        va="top",
    )
    ax2.plot(truth["lon_deg"], truth["lat_deg"], "C0")
    ax2.set_xlabel("longitude [deg]")
    ax2.set_ylabel("latitude [deg]")
    ax2.set_title("flown track on a latitude/longitude grid")
    ax2.grid(True)
    ax2.ticklabel_format(useOffset=False)
    return fig


def mission_figure(sc: Scenario, truth: dict, mission: dict, items: list):
    """A flown plan: the flown track, each positioned item numbered (a dot where it was
    reached, with the distance it was reached at; a cross where it was not) and the route
    between them, framed on them all."""
    from autopilot.estimation.geodesy import LocalFrame

    home = LocalFrame(sc.lat_deg, sc.lon_deg, 0.0)
    rows = {r["seq"]: r for r in mission.get("items", [])}
    placed = [(it.seq, *home.to_ned(it.lat_deg, it.lon_deg, 0.0)[:2]) for it in items[1:] if it.has_position]
    fig, ax = plt.subplots(figsize=(9, 8))
    ax.plot(truth["east_m"], truth["north_m"], "C0", lw=1.0, label="flown (truth)")
    if placed:
        ax.plot([e for _, _, e in placed], [n for _, n, _ in placed], "k--", lw=0.8, label="route (item to item)")
    for seq, n, e in placed:
        row = rows.get(seq, {})
        reached = row.get("reached", False)
        ax.plot(e, n, "go" if reached else "rx", ms=5)
        text = f"{seq}" + (f" ({row['distance_m']:g} m)" if reached and "distance_m" in row else "")
        ax.annotate(text, (e, n), xytext=(3, 3), textcoords="offset points", fontsize=7)
    north = [n for _, n, _ in placed] + list(truth["north_m"])
    east = [e for _, _, e in placed] + list(truth["east_m"])
    two_scales = frame_map(ax, [np.asarray(north)], [np.asarray(east)])
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]" + (" (not to the east axis's scale)" if two_scales else ""))
    reached = mission.get("items_reached", 0)
    ax.set_title(
        f"mission: {reached}/{mission.get('items_total', 0)} items reached; green reached (distance then), red not"
    )
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _following(t: np.ndarray, metrics: dict) -> np.ndarray:
    """The samples of path following after the join (to the end of an open path), as a mask;
    all False where the flight never joined."""
    join, end = metrics.get("join_time_s"), metrics.get("path_end_s")
    if join is None:
        return np.zeros(len(t), dtype=bool)
    return (t >= join) & (t < (end if end is not None else np.inf))


def errors_figure(onb: dict, metrics: dict):
    """Fig. 10: e_s, e_d and the course error over the flight (left) and after the join
    (right, framed on the errors there: the approach's hundreds of metres would flatten them)."""
    mask = np.isfinite(onb["ed_m"])
    after = mask & _following(onb["t_s"], metrics)
    fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex="col")
    series = (
        ("e_s [m]", onb["es_m"]),
        ("e_d [m]", onb["ed_m"]),
        ("course error psi~ [deg]", np.degrees(onb["course_err_rad"])),
    )
    for row, (label, values) in enumerate(series):
        axes[row, 0].plot(onb["t_s"][mask], values[mask])
        axes[row, 0].set_ylabel(label)
        axes[row, 1].set_ylabel(label)
        if after.any():
            axes[row, 1].plot(onb["t_s"][after], values[after], "C1")
            frame_error(axes[row, 1], values[after])
        for ax in axes[row]:
            ax.axhline(0.0, color="k", lw=0.5)
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("Fig. 10: path-frame errors to the virtual particle (daemon's estimate)")
    join = metrics.get("join_time_s")
    axes[0, 1].set_title(f"after joining at {join:.1f} s" if join is not None else "never joined")
    axes[2, 0].set_xlabel("time [s]")
    axes[2, 1].set_xlabel("time [s]")
    return fig


def xtrack_figure(sc: Scenario, truth: dict, metrics: dict):
    """The cross-track error from the truth against time after the join (to the end of an
    open path), framed on it; the whole flight's where it never joined."""
    path = path_from_spec(sc.path)
    xtrack = np.asarray(cross_track(path, truth["north_m"], truth["east_m"])[0])
    t = truth["t_s"]
    after = _following(t, metrics)
    fig, ax = plt.subplots(figsize=(10, 4))
    if after.any():
        x = xtrack[after]
        rms = float(np.sqrt(np.mean(x * x)))
        ax.plot(t[after], x, "C0")
        title = (
            f"cross-track error after joining at {metrics['join_time_s']:.1f} s "
            f"(truth; rms {rms:.2f} m, largest {float(np.max(np.abs(x))):.2f} m)"
        )
    else:
        x = xtrack
        ax.plot(t, x, "C3")
        title = "cross-track error (truth): the flight never joined the path"
    frame_error(ax, x)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.grid(alpha=0.3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("cross-track error [m] (+ right)")
    ax.set_title(title)
    return fig


def _onboard_figures(onb: dict, metrics: dict, folder: Path) -> None:
    """Figs. 10-13 from the daemon's guidance internals (onboard.csv's keys)."""
    mask = np.isfinite(onb["ed_m"])
    _save(errors_figure(onb, metrics), folder, "fig10_errors.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(onb["t_s"][mask], onb["particle_rate_mps"][mask])
    axes[0].set_ylabel("s' [m/s]")
    axes[0].set_title("Fig. 11: particle speed s' and course-rate demand omega_d")
    axes[1].plot(onb["t_s"][mask], onb["course_rate_cmd_rps"][mask])
    axes[1].set_ylabel("omega_d [rad/s]")
    axes[1].set_xlabel("time [s]")
    _save(fig, folder, "fig11_particle.png")

    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(onb["t_s"], onb["roll_u"], label="roll command u [1/s^2]")
    ax.plot(onb["t_s"], onb["aileron"], label="aileron (normalised)")
    ax.set_xlabel("time [s]")
    ax.set_title("Fig. 12: roll-loop command u and aileron")
    ax.legend(fontsize=8)
    _save(fig, folder, "fig12_roll_command.png")

    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(onb["t_s"][mask], onb["curvature_1pm"][mask])
    ax.set_ylabel("kappa [1/m]")
    ax.set_xlabel("time [s]")
    ax.set_title("Fig. 13: signed path curvature at the particle (+ = bending right)")
    _save(fig, folder, "fig13_curvature.png")


def draw_report(sc: Scenario, out: Path) -> list[Path]:
    out = Path(out)
    folder = out / REPORT_DIR
    folder.mkdir(parents=True, exist_ok=True)
    truth, onb = _load(out)
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    t = truth["t_s"]

    _save(path_figure(sc, truth, metrics), folder, "fig07_path.png")
    _save(xtrack_figure(sc, truth, metrics), folder, "xtrack_after_join.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(t, truth["ground_speed_mps"] * np.cos(truth["course_rad"]), label="v north")
    axes[0].plot(t, truth["ground_speed_mps"] * np.sin(truth["course_rad"]), label="v east")
    axes[0].set_ylabel("[m/s]")
    axes[0].set_title("Fig. 8: ground velocity components")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, truth["airspeed_mps"], label="airspeed (true)")
    axes[1].plot(t, truth["ground_speed_mps"], label="ground speed")
    axes[1].axhline(sc.airspeed_mps, color="k", ls="--", lw=0.8, label=f"demand {sc.airspeed_mps:g} m/s")
    axes[1].set_ylabel("[m/s]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    _save(fig, folder, "fig08_velocities.png")

    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.plot(t, np.degrees(truth["roll_rad"]), label="roll phi")
    ax.plot(t, np.degrees(truth["pitch_rad"]), label="pitch theta")
    if "bank_cmd_rad" in onb:
        ax.plot(onb["t_s"], np.degrees(onb["bank_cmd_rad"]), "--", label="bank demand phi_d")
    ax.axhline(17, color="r", lw=0.6, ls=":")
    ax.axhline(-17, color="r", lw=0.6, ls=":", label="bank limit +-17 deg")
    ax.set_ylabel("[deg]")
    ax.set_xlabel("time [s]")
    ax.set_title("Fig. 9: attitude angles")
    ax.legend(fontsize=8)
    _save(fig, folder, "fig09_angles.png")

    if onb:
        _onboard_figures(onb, metrics, folder)

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(t, truth["airspeed_mps"], label="airspeed")
    axes[0].axhline(sc.airspeed_mps, color="k", ls="--", lw=0.8, label="demand")
    axes[0].set_ylabel("[m/s]")
    axes[0].set_title("airspeed and altitude tracking (TECS)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, truth["alt_m"], label="altitude above ground")
    axes[1].axhline(truth["alt_m"][0], color="k", ls="--", lw=0.8, label="held altitude")
    axes[1].set_ylabel("[m]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    _save(fig, folder, "speed_height.png")
    if "mission" in metrics and (out / MISSION_FILE).exists():  # a plan flown: its items on the map
        from autopilot.mission import read_wpl

        _save(mission_figure(sc, truth, metrics["mission"], read_wpl(out / MISSION_FILE)), folder, "mission_map.png")
    if sc.on_ground:  # the landing's approach, when the mission has one
        from sitl.runners.landing import draw_approach

        draw_approach(truth, sc.mission, sc.params, folder / "approach.png")
    return sorted(folder.glob("*.png"))


def draw_log_report(log: Path, folder: Path) -> list[Path]:
    """The paper's figures from one DataFlash log alone, into ``folder``: the flown track (the
    estimate) against the path the law's particle ran along (Fig. 7), velocities (8), angles
    (9), Figs. 10-13, speed and height, and the law's cross-track error against time after the
    join (as tracking.join_time judges it on that error)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    flown, onb = series_from_bin(Path(log))
    t = flown["t_s"]
    if len(t) == 0:
        raise ValueError(f"{log}: no CTUN and POS records (a log of an armed flight has them)")
    ed = onb["ed_m"]
    law = np.isfinite(ed)
    join = join_time(list(t[law]), list(ed[law])) if law.any() else None
    metrics = {"join_time_s": join}

    fig, ax = plt.subplots(figsize=(8, 7))
    pn, pe = onb["path_north_m"][law], onb["path_east_m"][law]
    ax.plot(pe, pn, "k--", lw=1.2, label="path (the particle's positions)")
    ax.plot(flown["east_m"][law], flown["north_m"][law], "C0", lw=1.5, label="flown (estimate)")
    if law.any():
        two_scales = frame_map(ax, [pn, flown["north_m"][law]], [pe, flown["east_m"][law]])
    else:
        two_scales = False
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]" + (" (not to the east axis's scale)" if two_scales else ""))
    ax.set_title(f"Fig. 7: path and flown track ({Path(log).name})")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, folder, "fig07_path.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    gs, course = flown["ground_speed_mps"], flown["course_rad"]
    axes[0].plot(t, gs * np.cos(course), label="v north")
    axes[0].plot(t, gs * np.sin(course), label="v east")
    axes[0].set_ylabel("[m/s]")
    axes[0].set_title("Fig. 8: ground velocity components (GPS)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, flown["airspeed_mps"], label="airspeed (estimate)")
    axes[1].plot(t, gs, label="ground speed")
    axes[1].plot(t, flown["airspeed_dem_mps"], "k--", lw=0.8, label="demand")
    axes[1].set_ylabel("[m/s]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    _save(fig, folder, "fig08_velocities.png")

    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.plot(t, np.degrees(flown["roll_rad"]), label="roll phi")
    ax.plot(t, np.degrees(flown["pitch_rad"]), label="pitch theta")
    ax.plot(t, np.degrees(onb["bank_cmd_rad"]), "--", label="bank demand phi_d")
    ax.set_ylabel("[deg]")
    ax.set_xlabel("time [s]")
    ax.set_title("Fig. 9: attitude angles")
    ax.legend(fontsize=8)
    _save(fig, folder, "fig09_angles.png")

    if law.any():
        _onboard_figures(onb, metrics, folder)
        fig, ax = plt.subplots(figsize=(10, 4))
        after = law & _following(t, metrics)
        shown = after if after.any() else law
        ax.plot(t[shown], ed[shown], "C0" if after.any() else "C3")
        frame_error(ax, ed[shown])
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(alpha=0.3)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("cross-track error e_d [m] (+ right)")
        ax.set_title(
            f"cross-track error after joining at {join:.1f} s (estimate)"
            if join is not None
            else "cross-track error (estimate): the flight never joined the path"
        )
        _save(fig, folder, "xtrack_after_join.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(t, flown["airspeed_mps"], label="airspeed")
    axes[0].plot(t, flown["airspeed_dem_mps"], "k--", lw=0.8, label="demand")
    axes[0].set_ylabel("[m/s]")
    axes[0].set_title("airspeed and altitude tracking (TECS)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, flown["alt_m"], label="altitude above home")
    axes[1].set_ylabel("[m]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(fontsize=8)
    _save(fig, folder, "speed_height.png")
    return sorted(folder.glob("*.png"))


def compare_figure(sc: Scenario, rows: list[dict], truths: list[dict]):
    """The tracks over the stretch of the path they followed, framed on them, then cross-track
    error against time per law, whole and zoomed on the join (to 20 s after the latest join,
    +-10 m). ``truths``: each row's flight record, in the rows' order."""
    path = path_from_spec(sc.path)
    tracks = [(np.asarray(tr["north_m"]), np.asarray(tr["east_m"])) for tr in truths]
    pn, pe = covered_path(path, tracks)
    fig = plt.figure(figsize=(14, 8))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.3))
    ax_map, ax_err, ax_zoom = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    ax_map.plot(pe, pn, "k--", lw=1.2, label="desired path")
    latest_join = 0.0
    for i, (row, truth, (north, east)) in enumerate(zip(rows, truths, tracks, strict=True)):
        rms = row["xtrack_rms_m"]
        label = (
            f"{row['law']} wind {row['wind_mps']:g} m/s, rms {rms:.2f} m"
            if rms is not None
            else f"{row['law']} wind {row['wind_mps']:g} m/s, never joined"
        )
        color = f"C{i % 10}"
        ax_map.plot(east, north, lw=1.0, color=color, label=label)
        xtrack, _ = cross_track(path, north, east)
        for ax in (ax_err, ax_zoom):
            ax.plot(truth["t_s"], xtrack, lw=0.9, color=color, label=label)
        if row["join_time_s"] is not None:
            latest_join = max(latest_join, row["join_time_s"])
    two_scales = frame_map(ax_map, [pn, *(n for n, _ in tracks)], [pe, *(e for _, e in tracks)])
    ax_map.set_xlabel("east [m]")
    ax_map.set_ylabel("north [m]" + (" (not to the east axis's scale)" if two_scales else ""))
    ax_map.set_title(f"laws compared on {sc.name}")
    ax_map.legend(fontsize=7)
    ax_map.grid(alpha=0.3)
    ax_err.set_ylabel("cross-track error [m] (+ right)")
    ax_err.set_title("cross-track error")
    ax_zoom.set_xlim(0.0, latest_join + 20.0)
    ax_zoom.set_ylim(-10.0, 10.0)
    ax_zoom.set_xlabel("time [s]")
    ax_zoom.set_ylabel("cross-track error [m]")
    ax_zoom.set_title("the join, zoomed")
    for ax in (ax_err, ax_zoom):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(alpha=0.3)
    return fig


def draw_compare(sc: Scenario, rows: list[dict], out: Path) -> None:
    """compare.png in ``out`` from each row's flight folder (``<law>_wind<speed>``)."""
    out = Path(out)
    truths = [json.loads((out / f"{row['law']}_wind{row['wind_mps']:g}" / "truth.json").read_text()) for row in rows]
    _save(compare_figure(sc, rows, truths), out, "compare.png")
