"""The flight report: the paper's Figs. 7-13 for one SITL flight, plus speed and height.

Reads ``truth.json`` (the simulator's truth, path frame) and ``onboard.csv`` (the daemon's
guidance internals) from a run folder and writes PNGs to ``report/``. Each figure states
its units, and the path figure states how the paper's eq. 30 was interpreted.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from autopilot.guidance.paths import path_from_spec  # noqa: E402
from sitl.runners.orchestrate import REPORT_DIR  # noqa: E402
from sitl.sim.scenario import Scenario  # noqa: E402

__all__ = ["draw_report", "draw_compare"]

INTERPRETATION = (
    "Paper eq. 30 (xs = rho t, ys = rho sin t, rho = 1/1000) read as guidance.md 6 does:\n"
    "a sinusoid of amplitude 100 m and wavelength 1200 m (its Fig. 7 spans 0-1200 m)."
)


def _load(out: Path) -> tuple[dict, dict]:
    truth = {k: np.asarray(v) for k, v in json.loads((out / "truth.json").read_text()).items()}
    onboard: dict[str, np.ndarray] = {}
    if (out / "onboard.csv").exists():
        with open(out / "onboard.csv") as f:
            rows = list(csv.DictReader(f))
        for key in rows[0] if rows else []:
            onboard[key] = np.array([float(r[key]) for r in rows])
    return truth, onboard


def _path_xy(sc: Scenario, samples: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    path = path_from_spec(sc.path)
    ts = np.linspace(path.t_start, path.t_end, samples)
    pts = np.array([path.position(t) for t in ts])
    return pts[:, 0], pts[:, 1]


def _save(fig, folder: Path, name: str) -> None:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=110)
    plt.close(fig)


def draw_report(sc: Scenario, out: Path) -> list[Path]:
    out = Path(out)
    folder = out / REPORT_DIR
    folder.mkdir(parents=True, exist_ok=True)
    truth, onb = _load(out)
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    t = truth["t_s"]
    pn, pe = _path_xy(sc)

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6))
    ax.plot(pe, pn, "k--", lw=1.2, label="desired path")
    ax.plot(truth["east_m"], truth["north_m"], "C0", lw=1.5, label="flown (truth)")
    ax.plot(truth["east_m"][0], truth["north_m"][0], "go", label="start")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"Fig. 7: desired vs flown path ({metrics.get('law', '')}, {sc.name})")
    ax.legend(loc="best", fontsize=8)
    ax.text(
        0.01,
        0.01,
        INTERPRETATION if sc.path.get("type") == "sinusoid" else f"path: {sc.path['type']}",
        transform=ax.transAxes,
        fontsize=7,
        va="bottom",
    )
    ax2.plot(truth["lon_deg"], truth["lat_deg"], "C0")
    ax2.set_xlabel("longitude [deg]")
    ax2.set_ylabel("latitude [deg]")
    ax2.set_title("flown track on a latitude/longitude grid")
    ax2.grid(True)
    ax2.ticklabel_format(useOffset=False)
    _save(fig, folder, "fig07_path.png")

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
        mask = np.isfinite(onb["ed_m"])
        fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
        axes[0].plot(onb["t_s"][mask], onb["es_m"][mask])
        axes[0].set_ylabel("e_s [m]")
        axes[0].set_title("Fig. 10: path-frame errors to the virtual particle (daemon's estimate)")
        axes[1].plot(onb["t_s"][mask], onb["ed_m"][mask])
        axes[1].set_ylabel("e_d [m]")
        axes[2].plot(onb["t_s"][mask], np.degrees(onb["course_err_rad"][mask]))
        axes[2].set_ylabel("psi~ [deg]")
        axes[2].set_xlabel("time [s]")
        _save(fig, folder, "fig10_errors.png")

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
    if sc.on_ground:  # the landing's approach, when the mission has one
        from sitl.runners.landing import draw_approach

        draw_approach(truth, sc.mission, sc.params, folder / "approach.png")
    return sorted(folder.glob("*.png"))


def draw_compare(sc: Scenario, rows: list[dict], out: Path) -> None:
    """The tracks over the path (they overlap at full scale), then cross-track error against
    time per law, whole and zoomed on the join (to 20 s after the latest join, +-10 m)."""
    from autopilot.guidance.paths import path_from_spec
    from sitl.runners.tracking import cross_track

    out = Path(out)
    path = path_from_spec(sc.path)
    pn, pe = _path_xy(sc)
    fig = plt.figure(figsize=(14, 8))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.3))
    ax_map, ax_err, ax_zoom = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    ax_map.plot(pe, pn, "k--", lw=1.2, label="desired path")
    latest_join = 0.0
    for i, row in enumerate(rows):
        folder = out / f"{row['law']}_wind{row['wind_mps']:g}"
        truth = json.loads((folder / "truth.json").read_text())
        rms = row["xtrack_rms_m"]
        label = (
            f"{row['law']} wind {row['wind_mps']:g} m/s, rms {rms:.2f} m"
            if rms is not None
            else f"{row['law']} wind {row['wind_mps']:g} m/s, never joined"
        )
        color = f"C{i % 10}"
        ax_map.plot(truth["east_m"], truth["north_m"], lw=1.0, color=color, label=label)
        xtrack, _ = cross_track(path, truth["north_m"], truth["east_m"])
        for ax in (ax_err, ax_zoom):
            ax.plot(truth["t_s"], xtrack, lw=0.9, color=color, label=label)
        if row["join_time_s"] is not None:
            latest_join = max(latest_join, row["join_time_s"])
    ax_map.set_xlabel("east [m]")
    ax_map.set_ylabel("north [m]")
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_title(f"laws compared on {sc.name}")
    ax_map.legend(fontsize=7)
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
    _save(fig, out, "compare.png")
