"""``minave bench armhf``: the daemon installed on Debian armhf from wheels, flying SITL under
ARM emulation.

Theory of operation
-------------------
1. A Debian bookworm armhf root file system is built once with ``debootstrap --foreign`` (its
   first stage downloads and unpacks the base from Debian's packages) and cached; this
   machine has no binfmt_misc, so the second stage, which runs ARM binaries, cannot run:
   every downloaded package (python3 and its libraries among them) is unpacked into the root
   with ``dpkg-deb -x`` instead. That is enough for Python; maintainer scripts do not run.
2. The minave wheel and its core dependencies are installed into ``<root>/opt/minave`` by
   pip for the armv7l platform with ``--only-binary=:all:``: from wheels only, as a board
   would get them (``pip download --platform`` of the same set is recorded).
3. ``minave sitl`` runs on the host in lockstep; its daemon is the armhf Python 3.11 of the
   root under ``qemu-arm-static -L <root>`` (the library prefix stands in for binfmt), so
   every instruction of the daemon runs as ARM code, on the emulator.
4. The same flight with the host's own daemon gives the host cycle time for comparison.

The figures: whether it installed and completed, the cross-track RMS, and the daemon's
busy time per scheduler call (``cycle_us_*``, from its report) under emulation and on the
host. Emulation speed says nothing exact about a Cortex-A8; ``A8_SCALING`` states the
factor the bench uses to estimate the board from the host figure (``a8_cycle_us_estimate``), and why.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sitl.runners.orchestrate import run_sitl
from sitl.sim.scenario import load_scenario

__all__ = ["bench_armhf", "ArmCheckError", "DEFAULT_ROOT", "A8_SCALING", "ARMV7_PLATFORMS"]

DEFAULT_ROOT = Path.home() / ".cache" / "minave" / "armhf-bookworm"
SUITE = "bookworm"
ARMV7_PLATFORMS = (
    "manylinux_2_31_armv7l",
    "manylinux_2_28_armv7l",
    "manylinux_2_17_armv7l",
    "manylinux2014_armv7l",
    "linux_armv7l",
)
AARCH64_PLATFORMS = ("manylinux_2_28_aarch64", "manylinux_2_17_aarch64", "manylinux2014_aarch64", "linux_aarch64")
# CPython on a 600 MHz in-order Cortex-A8 against one core of this x86 host: ~5x the clock and
# ~4x the work per clock (in-order dual issue, 256 kB L2, no branch predictor worth the name
# against a wide out-of-order core) — about 20x; published CPython timings on A8/ARM11 boards
# against desktop cores put it between 15x and 30x.
A8_SCALING = (20.0, 15.0, 30.0)
REQUIRED_TOOLS = {"debootstrap": "debootstrap", "qemu-arm-static": "qemu-user-static", "dpkg-deb": "dpkg"}


class ArmCheckError(RuntimeError):
    """The ARM check cannot run here; the message says what to install."""


def _require_tools() -> None:
    missing = [pkg for tool, pkg in REQUIRED_TOOLS.items() if shutil.which(tool) is None]
    if missing:
        raise ArmCheckError(
            f"the ARM check needs the Debian package(s) {', '.join(missing)}: apt-get install {' '.join(missing)}"
        )


def build_root(root: Path) -> Path:
    """The cached armhf root with python3 unpacked (built when absent)."""
    python = root / "usr" / "bin" / "python3.11"
    if python.exists():
        return python
    if os.geteuid() != 0:
        raise ArmCheckError("building the armhf root needs root (debootstrap); run once as root or pass --root")
    partial = root.with_name(root.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.parent.mkdir(parents=True, exist_ok=True)
    result = subprocess.run(
        ["debootstrap", "--foreign", "--arch=armhf", "--variant=minbase", "--include=python3", SUITE, str(partial)],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise ArmCheckError(f"debootstrap failed: {result.stdout[-1500:]}{result.stderr[-1500:]}")
    for deb in sorted((partial / "var" / "cache" / "apt" / "archives").glob("*.deb")):
        subprocess.run(["dpkg-deb", "-x", str(deb), str(partial)], check=True)
    if not (partial / "usr" / "bin" / "python3.11").exists():
        raise ArmCheckError(f"{partial}: python3.11 missing after unpacking")
    shutil.rmtree(root, ignore_errors=True)
    partial.rename(root)
    return python


def _platform_args(platforms: tuple[str, ...]) -> list[str]:
    return [arg for p in platforms for arg in ("--platform", p)] + [
        "--only-binary=:all:",
        "--python-version",
        "3.11",
        "--implementation",
        "cp",
        "--abi",
        "cp311",
    ]


def build_wheel(folder: Path) -> Path:
    project = Path(__file__).resolve().parents[2]
    if not (project / "pyproject.toml").exists():
        raise ArmCheckError("the ARM check builds the wheel from a checkout of minave")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(folder), str(project)],
        check=True,
        capture_output=True,
    )
    return next(folder.glob("minave-*.whl"))


def wheel_availability(wheel: Path, folder: Path) -> dict[str, list[str]]:
    """``pip download --only-binary`` of the core set for armv7l and aarch64: the files it found."""
    found = {}
    for arch, platforms in (("armv7l", ARMV7_PLATFORMS), ("aarch64", AARCH64_PLATFORMS)):
        dest = folder / arch
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "download",
                "-q",
                "--dest",
                str(dest),
                *_platform_args(platforms),
                str(wheel),
            ],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            raise ArmCheckError(f"no {arch} wheels for the core dependencies: {result.stderr[-1500:]}")
        found[arch] = sorted(p.name for p in dest.glob("*.whl") if not p.name.startswith("minave-"))
    return found


def install(wheel: Path, root: Path) -> Path:
    target = root / "opt" / "minave"
    shutil.rmtree(target, ignore_errors=True)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--target",
            str(target),
            *_platform_args(ARMV7_PLATFORMS),
            str(wheel),
        ],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise ArmCheckError(f"installing from armv7l wheels failed: {result.stderr[-2000:]}")
    return target


def bench_armhf(root: Path = DEFAULT_ROOT, seconds: float = 60.0, scenario: str = "paper_sinusoid") -> dict:
    _require_tools()
    root = Path(root)
    python = build_root(root)
    with tempfile.TemporaryDirectory(prefix="minave-armhf-") as tmp:
        folder = Path(tmp)
        wheel = build_wheel(folder / "wheel")
        wheels = wheel_availability(wheel, folder / "download")
        target = install(wheel, root)
        sc = load_scenario(scenario)
        t0 = time.perf_counter()
        arm = run_sitl(
            sc,
            lockstep=True,
            out=folder / "arm",
            gcs=None,
            duration_s=seconds,
            report=False,
            progress=False,
            daemon_prefix=["qemu-arm-static", "-L", str(root), str(python)],
            daemon_extra_env={"PYTHONPATH": str(target), "PYTHONDONTWRITEBYTECODE": "1"},
        )
        arm_wall = time.perf_counter() - t0
        arm_daemon = json.loads((folder / "arm" / "daemon.json").read_text())
        run_sitl(sc, lockstep=True, out=folder / "host", gcs=None, duration_s=seconds, report=False, progress=False)
        host_daemon = json.loads((folder / "host" / "daemon.json").read_text())
    host_median = host_daemon["cycle_us_median"]
    factor, low, high = A8_SCALING
    return {
        "installed": True,
        "completed": arm["completed"],
        "xtrack_rms_m": arm["xtrack_rms_m"],
        "cycle_us_median": arm_daemon["cycle_us_median"],
        "cycle_us_p99": arm_daemon["cycle_us_p99"],
        "host_cycle_us_median": host_median,
        "host_cycle_us_p99": host_daemon["cycle_us_p99"],
        "emulation_slowdown": round(arm_daemon["cycle_us_median"] / host_median, 1),
        "a8_cycle_us_estimate": round(host_median * factor),
        "a8_cycle_us_range": [round(host_median * low), round(host_median * high)],
        "a8_loop_budget_pct": round(100 * host_median * factor / 10_000, 1),
        "arm_flight_wall_s": round(arm_wall, 1),
        "sim_seconds": seconds,
        "arm_wheels": wheels["armv7l"],
        "aarch64_wheels": wheels["aarch64"],
    }
