"""What the board gets: the daemon's import graph, its config, its systemd unit."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from autopilot.daemon import ConfigError, load_config

ROOT = Path(__file__).resolve().parent.parent


def test_the_daemon_import_graph_never_reaches_sitl_or_jsbsim():
    code = (
        "import sys; import minave.cli, autopilot.daemon, hal.mnav, hal.linux.board; "
        "import autopilot.link.mavlink_adapter; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('sitl', 'jsbsim', 'matplotlib', 'dask')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


FLOORS = ("hal", "autopilot", "sitl", "minave")  # each may import only the floors below it


@pytest.mark.parametrize("floor", FLOORS[:-1])
def test_no_module_imports_an_upper_floor_even_inside_a_function(floor):
    forbidden = FLOORS[FLOORS.index(floor) + 1 :]
    offences = []
    for path in (ROOT / floor).rglob("*.py"):
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            words = line.split()
            if len(words) >= 2 and words[0] in ("import", "from") and words[1].split(".")[0] in forbidden:
                offences.append(f"{path.relative_to(ROOT)}:{lineno}: {line.strip()}")
    assert offences == []


def test_board_config_is_valid_and_complete():
    cfg = load_config(ROOT / "config" / "minave1.toml")
    assert cfg["board"]["type"] == "linux" and cfg["link"]["urls"][0].startswith("serial:")


@pytest.mark.parametrize(
    "override, message",
    [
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
        [sys.executable, "-m", "minave", "fly", "--board", "linux", "--config", str(cfg)],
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
    from autopilot.daemon import build_board

    with pytest.raises(ConfigError, match="spin_us"):
        build_board({"board": {"listen": "127.0.0.1:0", "spin_us": -5}}, "sitl-udp")


def test_servo_commands_leave_right_after_control_before_telemetry():
    from autopilot.daemon import Daemon
    from hal.contracts import Board
    from hal.mnav import MnavBackend, MonotonicClock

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
