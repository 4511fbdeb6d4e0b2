"""The shipped configuration as package data: the MINAVE I board configuration, the SITL
scenarios and the systemd unit. In a checkout this folder is ``config/``; installed (from the
wheel or editable) it is the package ``minave_data``, so every floor finds these files through
the package, never through the checkout."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["data_path", "BOARD_CONFIG", "SCENARIOS", "SYSTEMD_UNIT"]

BOARD_CONFIG = "minave1.toml"  # the MINAVE I on its Gumstix Overo
SCENARIOS = "scenarios"  # SITL scenarios, one TOML each
SYSTEMD_UNIT = "systemd/minave.service"


def data_path(name: str) -> Path:
    """The installed file or folder ``name`` (wheels install package data as plain files)."""
    return Path(str(files(__name__).joinpath(*name.split("/"))))
