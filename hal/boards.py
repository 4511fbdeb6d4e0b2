"""The board registry: board type -> builder, with each board's configuration defaults.

``build_board(board_type, table)`` takes the configuration's ``[board]`` table and returns the
:class:`~hal.contracts.Board` the daemon flies: ``sitl-udp`` (the MNAV100CA bus of ``minave
sitl`` over UDP), ``mnav-serial`` (a real MNAV100CA) or ``linux`` (the MINAVE I's own devices).
A bad value is a :class:`BoardConfigError` naming the key; a device that cannot be opened
raises from its driver. Backends are imported when built, so a board never loads another's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from hal.contracts import Board

__all__ = ["BOARDS", "BOARD_KEYS", "BoardConfigError", "build_board"]

# every key a [board] table may hold, across the board types
BOARD_KEYS = frozenset(
    {
        "type",
        "listen",
        "lockstep",
        "spin_us",
        "mnav_port",
        "mnav_baud",
        "chr6d_port",
        "gps_port",
        "gps_baud",
        "i2c_bus",
        "pwm_chip",
        "pwm_channels",
        "gpio_dir",
        "relay_pins",
        "adc_device",
        "adc_channel",
        "adc_vs_channel",
        "battery_voltage_channel",
        "battery_current_channel",
        "ppm_port",
        "sysfs_root",
        "pitot_divider",
        "realtime",
        "magnetometer",
    }
)
SITL_LISTEN = "127.0.0.1:5770"
MNAV_PORT, MNAV_BAUD = "/dev/ttyS0", 57600


class BoardConfigError(ValueError):
    """The [board] table is invalid; the message names the key."""


def _sitl_udp(b: Mapping[str, Any]) -> Board:
    from hal.mnav import build_mnav_udp_board

    listen = str(b.get("listen", SITL_LISTEN))
    host, _, port = listen.rpartition(":")
    if not host or not port.isdigit():
        raise BoardConfigError(f"[board] listen {listen!r} must be HOST:PORT")
    spin_us = b.get("spin_us")
    if spin_us is not None and not (isinstance(spin_us, int | float) and 0 <= spin_us <= 100_000):
        raise BoardConfigError(f"[board] spin_us {spin_us!r} must be a number of microseconds, 0 to 100000")
    magnetometer = b.get("magnetometer", True)
    if not isinstance(magnetometer, bool):
        raise BoardConfigError(f"[board] magnetometer {magnetometer!r} must be true or false")
    return build_mnav_udp_board(
        (host, int(port)),
        lockstep=bool(b.get("lockstep", True)),
        spin_s=None if spin_us is None else spin_us * 1e-6,
        magnetometer=magnetometer,
    )


def _mnav_serial(b: Mapping[str, Any]) -> Board:
    from hal.mnav import build_mnav_serial_board

    return build_mnav_serial_board(str(b.get("mnav_port", MNAV_PORT)), int(b.get("mnav_baud", MNAV_BAUD)))


def _linux(b: Mapping[str, Any]) -> Board:
    from hal.linux.board import build_linux_board

    return build_linux_board(dict(b))


BOARDS: dict[str, Callable[[Mapping[str, Any]], Board]] = {
    "linux": _linux,
    "sitl-udp": _sitl_udp,
    "mnav-serial": _mnav_serial,
}


def build_board(board_type: str, table: Mapping[str, Any]) -> Board:
    builder = BOARDS.get(board_type)
    if builder is None:
        raise BoardConfigError(f"board type {board_type!r} unknown; expected {', '.join(BOARDS)}")
    return builder(table)
