"""The daemon's configuration, typed: one dataclass per section, each default written once.

``DaemonConfig.from_dict`` checks a parsed TOML document section by section and key by key
(an unknown section or key, or a value of the wrong type, is a :class:`ConfigError` naming
it); ``to_toml`` writes it back the one way every producer uses (``minave sitl``, the benches,
the tests). ``[board]`` is the board registry's (``hal.boards.BOARD_KEYS``); ``[path]`` is
checked by the guidance path builder.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from autopilot.link.ftp import FTP_QUOTA_BYTES
from hal.boards import BOARD_KEYS

__all__ = [
    "ConfigError",
    "DaemonConfig",
    "check_key",
    "toml_value",
    "toml_table",
    "LinkConfig",
    "ParamsConfig",
    "VehicleConfig",
    "PathOrigin",
    "LogConfig",
    "SchedulerConfig",
]


class ConfigError(ValueError):
    """The daemon's configuration is invalid; the message names the file, section and key."""


@dataclass(frozen=True)
class LinkConfig:
    urls: tuple[str, ...] = ("udpout:127.0.0.1:14550",)
    tlog: str | None = None
    signing_key: str | None = None
    require_signing: bool = False
    system_id: int = 1
    ftp_root: str | None = None  # the folder MAVLink FTP serves (logs, tlogs); None: only @PARAM
    ftp_quota_bytes: int = FTP_QUOTA_BYTES  # the largest file MAVLink FTP may write there


@dataclass(frozen=True)
class ParamsConfig:
    file: str | None = None
    set: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class VehicleConfig:
    initial_mode: str = "AUTO"
    auto_arm: bool = False
    truth: bool = False  # SITL only: the law flies the simulator's truth
    state_file: str | None = None  # in-flight restart state (persist.py)
    resume_max_age_s: float = 10.0
    mission_file: str | None = None
    fence_file: str | None = None  # QGC WPL 110, or MAVProxy's older point list
    rally_file: str | None = None  # QGC WPL 110, or MAVProxy's older RALLY lines


@dataclass(frozen=True)
class PathOrigin:
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True)
class LogConfig:
    dir: str | None = None  # the onboard log folder; its *.BIN logs download over MAVLink (LOG_REQUEST_*)
    rate_hz: float = 10.0


@dataclass(frozen=True)
class SchedulerConfig:
    loop_hz: float = 100.0
    nav_hz: float = 50.0
    fifo_priority: int | None = None


_SECTIONS: dict[str, type] = {
    "link": LinkConfig,
    "params": ParamsConfig,
    "vehicle": VehicleConfig,
    "path_origin": PathOrigin,
    "log": LogConfig,
    "scheduler": SchedulerConfig,
}


def check_key(section: str, key: str) -> None:
    """ConfigError unless ``[section] key`` is a key of the configuration (``[path]`` takes
    any: the path builder checks it)."""
    if section == "board":
        keys: Any = BOARD_KEYS
    elif section in _SECTIONS:
        keys = {f.name for f in dataclasses.fields(_SECTIONS[section])}
    elif section == "path":
        return
    else:
        raise ConfigError(f"unknown section [{section}]; expected {', '.join(('board', *_SECTIONS, 'path'))}")
    if key not in keys:
        raise ConfigError(f"unknown key [{section}] {key}; expected one of {', '.join(sorted(keys))}")


def _accepts(kind: Any, value: Any) -> bool:
    origin = typing.get_origin(kind)
    if origin in (types.UnionType, typing.Union):
        return any(_accepts(k, value) for k in typing.get_args(kind))
    if kind is type(None):
        return value is None
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind is str:
        return isinstance(value, str)
    if origin is tuple:
        return isinstance(value, list | tuple) and all(_accepts(typing.get_args(kind)[0], v) for v in value)
    if origin is dict:
        _, vkind = typing.get_args(kind)
        return isinstance(value, dict) and all(isinstance(k, str) and _accepts(vkind, v) for k, v in value.items())
    return False


def _section(cls: type, table: Any, source: str, name: str) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [{name}] must be a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in table.items():
        if key not in fields:
            raise ConfigError(f"{source}: unknown key [{name}] {key}; expected one of {', '.join(sorted(fields))}")
        if not _accepts(hints[key], value):
            raise ConfigError(f"{source}: [{name}] {key} = {value!r} is not {hints[key]}")
    missing = [
        k
        for k, f in fields.items()
        if k not in table and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{source}: [{name}] needs {', '.join(missing)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    return cls(**values)


def toml_value(v: Any) -> str:
    """A value as TOML (the writer every producer of minave's TOML uses)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, float) else str(v)


def toml_table(name: str, table: dict[str, Any]) -> str:
    return f"[{name}]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in table.items())


@dataclass(frozen=True)
class DaemonConfig:
    board: dict[str, Any] = field(default_factory=dict)
    link: LinkConfig = LinkConfig()
    params: ParamsConfig = ParamsConfig()
    vehicle: VehicleConfig = VehicleConfig()
    path: dict[str, Any] | None = None  # the path AUTO flies without a mission
    path_origin: PathOrigin | None = None
    log: LogConfig = LogConfig()
    scheduler: SchedulerConfig = SchedulerConfig()

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<config>") -> DaemonConfig:
        known = ("board", *_SECTIONS, "path")
        for name, table in data.items():
            if name not in known:
                raise ConfigError(f"{source}: unknown section [{name}]; expected {', '.join(known)}")
            if not isinstance(table, dict):
                raise ConfigError(f"{source}: [{name}] must be a table")
        board = dict(data.get("board", {}))
        for key in board:
            if key not in BOARD_KEYS:
                raise ConfigError(
                    f"{source}: unknown key [board] {key}; expected one of {', '.join(sorted(BOARD_KEYS))}"
                )
        sections = {name: _section(kind, data[name], source, name) for name, kind in _SECTIONS.items() if name in data}
        return cls(board=board, path=dict(data["path"]) if "path" in data else None, **sections)

    def to_toml(self) -> str:
        parts = []
        for name in ("board", *_SECTIONS, "path"):
            value = getattr(self, name)
            if value is None:
                continue
            table = value if isinstance(value, dict) else dataclasses.asdict(value)
            table = {k: v for k, v in table.items() if v is not None and v != {}}
            if table or name == "board":
                parts.append(toml_table(name, table))
        return "\n".join(parts)
