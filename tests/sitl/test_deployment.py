"""What the board gets: the daemon's import graph, its config, its systemd unit."""

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from autopilot.daemon import ConfigError, load_config
from sitl.runners.launch import daemon_command
from tests.conftest import ROOT


def test_board_config_is_valid_and_complete():
    cfg = load_config(ROOT / "config" / "minave1.toml")
    assert cfg.board["type"] == "linux" and cfg.link.urls[0].startswith("serial:")


@pytest.mark.parametrize(
    "override, message",
    [
        (["link.system_id='one'"], "system_id"),
        (["vehicle.auto_arm=3"], "auto_arm"),
        (["path_origin.lat_deg=10.0"], "needs lon_deg"),
        (["colour.red=1"], "unknown section"),
        (["board.bogus=1"], "unknown key"),
        (["nodot"], "SECTION.KEY"),
    ],
)
def test_bad_config_is_a_clear_error(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, override)


def test_fly_reports_a_missing_device_and_exits_2(tmp_path):
    cfg = tmp_path / "c.toml"
    text = (ROOT / "config" / "minave1.toml").read_text().replace("/dev/ttyO0", str(tmp_path / "no_tty"))
    cfg.write_text(text)
    result = subprocess.run(
        daemon_command(cfg, board="linux"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "CHR-6d serial port" in result.stderr


def test_systemd_unit_uses_the_watchdog():
    unit = (ROOT / "config" / "systemd" / "minave.service").read_text()
    assert "Type=notify" in unit and "WatchdogSec=" in unit


def test_pyproject_keeps_jsbsim_out_of_the_board_install():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not any("jsbsim" in d for d in meta["dependencies"])
    assert any("jsbsim" in d for d in meta["optional-dependencies"]["sitl"])


def test_bad_bus_spin_time_is_a_clear_error():
    from hal.boards import BoardConfigError, build_board

    with pytest.raises(BoardConfigError, match="spin_us"):
        build_board("sitl-udp", {"listen": "127.0.0.1:0", "spin_us": -5})
    with pytest.raises(BoardConfigError, match="unknown; expected linux, sitl-udp, mnav-serial"):
        build_board("pixhawk", {})


def test_servo_commands_leave_right_after_control_before_telemetry():
    from autopilot.daemon import Daemon
    from hal.clock import MonotonicClock
    from hal.contracts import Board
    from hal.mnav import MnavBackend

    calls = []
    backend = MnavBackend(MonotonicClock())
    board = Board(
        "order",
        backend.clock,
        backend.imu,
        backend.gnss,
        backend.baro,
        backend.airspeed,
        backend,
        backend.rc,
        end_cycle=lambda: calls.append("servo output"),
    )
    daemon = Daemon({"link": {"urls": []}}, board)
    for task in daemon.scheduler.tasks:
        if task.name in ("control", "telemetry"):
            task.run = lambda now_us, run=task.run, name=task.name: (run(now_us), calls.append(name))
    daemon.scheduler.run_due(10_000)
    assert calls == ["control", "servo output", "telemetry"]
    daemon.adapter.close()


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze is not installed here")
def test_the_systemd_unit_passes_systemd_analyze_verify(tmp_path):
    unit = tmp_path / "minave.service"
    subprocess.run(
        [sys.executable, "-m", "minave", "config", "unit", "--out", str(unit)], check=True, capture_output=True
    )
    result = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    text = unit.read_text()
    assert "Restart=always" in text and "StartLimitIntervalSec=0" in text and "RuntimeDirectoryPreserve=yes" in text


def test_config_init_writes_the_board_configuration_and_never_overwrites(tmp_path):
    out = tmp_path / "etc" / "minave1.toml"
    run = [sys.executable, "-m", "minave", "config", "init", "--out", str(out)]
    assert subprocess.run(run, capture_output=True).returncode == 0
    assert load_config(out).board["type"] == "linux"
    again = subprocess.run(run, capture_output=True, text=True)
    assert again.returncode == 2 and "exists" in again.stderr


def test_a_built_wheel_flies_sitl_from_a_fresh_venv_outside_the_checkout(tmp_path):
    """pip install minave-<version>.whl, then minave sitl and minave fly --board linux from
    another folder: scenarios, the board configuration and the unit come from the package."""
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("minave-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    # nothing of the checkout on the path: pip would take a source tree there for the installed package
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    subprocess.run(
        [str(py), "-m", "pip", "install", "-q", f"{wheel}[sitl]"], check=True, capture_output=True, timeout=600, env=env
    )
    away = tmp_path / "elsewhere"
    away.mkdir()
    minave = str(venv / "bin" / "minave")
    flight = subprocess.run(
        [
            minave,
            "sitl",
            "--lockstep",
            "--scenario",
            "quick_line",
            "--duration",
            "20",
            "--no-report",
            "--gcs",
            "",
            "--out",
            str(away / "run"),
        ],
        cwd=away,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert flight.returncode == 0, flight.stdout[-2000:] + flight.stderr[-2000:]
    assert (
        "site-packages"
        in subprocess.run(
            [str(py), "-c", "import sitl; print(sitl.__file__)"], cwd=away, capture_output=True, text=True, env=env
        ).stdout
    )
    board = subprocess.run(
        [minave, "fly", "--board", "linux"], cwd=away, env=env, capture_output=True, text=True, timeout=60
    )
    assert "shipped board configuration" in board.stdout and board.returncode == 2
    assert "CHR-6d serial port" in board.stderr  # it got as far as opening the board's devices


def test_the_typed_daemon_config_writes_itself_back_the_one_way():
    from autopilot.config import DaemonConfig
    from sitl.runners.orchestrate import daemon_config
    from sitl.sim.scenario import load_scenario

    cfg = daemon_config(
        load_scenario("sinusoid_crosswind"), "npfg", Path("/tmp/x"), 5000, None, True, True, 200, {"LYA_K_S": 2.0}
    )
    assert DaemonConfig.from_dict(tomllib.loads(cfg.to_toml())) == cfg
    board = load_config(ROOT / "config" / "minave1.toml")
    assert DaemonConfig.from_dict(tomllib.loads(board.to_toml())) == board
