"""Scenario files: TOML in ``config/scenarios``, checked key by key.

    [start]  lat_deg lon_deg alt_m heading_deg airspeed_mps north_m east_m on_ground terrain_m
    [launch] kind (hand|catapult|bungee) accel_mps2 duration_s pitch_deg height_m
             trigger (armed|servo) after_s servo_channel bad (none|slow|nose_down)   (sitl.sim.launch)
    [landing] go_around_below_m (on the approach, below this height, the ground station sends
             MAV_CMD_DO_GO_AROUND once; 0: never) after_disarm_s (the run goes on this long
             after the disarm on the ground; 0: it ends there)
    [[mission.item]] command (a MAV_CMD name without the prefix) north_m east_m alt_m p1 p2 p3 p4
    [path]   type + that type's fields (autopilot.guidance.paths.path_from_spec)
    [wind]   speed_mps from_deg turbulence (none|light|moderate|severe) gust_mps gust_every_s
    [run]    duration_s seed law
    [sensors] noise (bool), rc_receiver (bool: emulate a PPM receiver with signal; without it
             the GCS joystick, MANUAL_CONTROL or RC_CHANNELS_OVERRIDE, is the RC input)
    [[faults]] kind start_s duration_s + the kind's own fields

``[start]`` lat/lon is home and the path origin; the aircraft starts ``north_m``/``east_m``
from it, ``alt_m`` above the ground at ``airspeed_mps`` or, with ``on_ground``, at rest on its
belly (alt_m and airspeed_mps then unused). ``terrain_m`` is the ground's height above sea
level (flat), home's altitude. ``[[mission.item]]`` is the mission the daemon finds on its disk at
boot, its positions north/east of home and its altitudes above home (item 0, home, is added).
An unknown section or key, a wrong type or an out-of-range value is a ScenarioError naming
the file, the key and what was expected. Nothing is guessed.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, NamedTuple

from minave_data import SCENARIOS, data_path

from autopilot.config import toml_table, toml_value
from autopilot.estimation.geodesy import LocalFrame
from autopilot.guidance import LAWS
from autopilot.guidance.paths import PathSpecError, path_from_spec
from autopilot.mission import Frame, MissionItem
from sitl.sim.faults import INJECTORS, Fault, FaultKind
from sitl.sim.launch import LaunchError, LaunchSpec, parse_launch

__all__ = [
    "Scenario",
    "ScenarioError",
    "MissionStep",
    "load_scenario",
    "parse_scenario",
    "mission_items",
    "SCENARIO_DIR",
    "KEY_HELP",
    "key_reference",
]

SCENARIO_DIR = data_path(SCENARIOS)


class ScenarioError(ValueError):
    """A scenario file is invalid; the message names the file, section and key."""


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario; every optional key's default is the field's default, here only."""

    name: str
    lat_deg: float
    lon_deg: float
    path: dict[str, Any]
    alt_m: float = 100.0
    heading_deg: float = 0.0
    airspeed_mps: float = 17.0
    north_m: float = 0.0
    east_m: float = 0.0
    on_ground: bool = False
    terrain_m: float = 0.0
    launch: LaunchSpec | None = None
    go_around_below_m: float = 0.0
    after_disarm_s: float = 0.0
    mission: tuple[MissionStep, ...] = ()
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    turbulence: str = "none"
    gust_mps: float = 0.0
    gust_every_s: float = 20.0
    duration_s: float = 300.0
    seed: int = 1
    law: str = "lyapunov"
    noise: bool = True
    rc_receiver: bool = False
    battery_capacity_mah: float = 2200.0
    battery_cells: int = 3
    battery_resistance_ohm: float = 0.05
    battery_avionics_a: float = 0.4
    mission_file: str = ""  # [mission]: a ground station's plan, flown instead of the path
    mission_fence: str = ""
    mission_rally: str = ""
    faults: tuple[Fault, ...] = ()
    params: dict[str, float] = field(default_factory=dict)  # daemon parameters for this flight
    aircraft: dict[str, Any] = field(default_factory=dict)  # [aircraft]: model, root, coefficients, mass
    source: str = "<scenario>"

    @property
    def wind_ned_mps(self) -> tuple[float, float]:
        """Velocity of the air mass (toward), from the meteorological 'from' direction."""
        to = math.radians(self.wind_from_deg + 180.0)
        return self.wind_speed_mps * math.cos(to), self.wind_speed_mps * math.sin(to)

    def aircraft_spec(self) -> Any:  # sitl.sim.jsbsim_model.AircraftSpec
        from sitl.sim.jsbsim_model import AircraftSpec

        a = self.aircraft
        return AircraftSpec(
            a.get("model", "minave"),
            a.get("root"),
            tuple((k, float(v)) for k, v in a.get("coefficients", {}).items()),
            tuple((k, float(v)) for k, v in a.get("mass", {}).items()),
        )

    def _aircraft_toml(self) -> list[str]:
        a = self.aircraft
        if not a:
            return []
        plain = {k: v for k, v in a.items() if not isinstance(v, dict)}
        out = [toml_table("aircraft", plain)]
        out += [toml_table(f"aircraft.{k}", v) for k, v in a.items() if isinstance(v, dict)]
        return out

    def to_toml_path(self) -> str:
        """The ``[path]`` table as TOML, for the daemon's config."""
        return toml_table("path", self.path)

    def to_toml(self) -> str:
        """The scenario as a file that parses back to an equal Scenario (name and source aside)."""
        tables = {
            section: {key: getattr(self, name) for key, name in keys.items()} for section, keys in _FIELD_OF.items()
        }
        text = "\n".join(
            [toml_table(section, table) for section, table in tables.items() if section != "path"]
            + [self.to_toml_path()]
            + ([toml_table("params", self.params)] if self.params else [])
            + self._aircraft_toml()
        )
        if self.launch is not None:
            text += "\n" + toml_table("launch", self.launch.table())
        for step in self.mission:
            text += "\n[[mission.item]]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in step.table().items())
        for fault in self.faults:
            entry = {"kind": fault.kind, "start_s": fault.start_s, "duration_s": fault.duration_s, **fault.options}
            text += "\n[[faults]]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in entry.items())
        return text


_SCHEMA: dict[str, dict[str, tuple[type, float | None, float | None]]] = {
    "start": {
        "lat_deg": (float, -89.0, 89.0),
        "lon_deg": (float, -180.0, 180.0),
        "alt_m": (float, 10.0, 5000.0),
        "heading_deg": (float, -360.0, 360.0),
        "airspeed_mps": (float, 10.0, 25.0),
        "north_m": (float, -20000.0, 20000.0),
        "east_m": (float, -20000.0, 20000.0),
        "on_ground": (bool, None, None),
        "terrain_m": (float, -400.0, 5000.0),
    },
    "wind": {
        "speed_mps": (float, 0.0, 25.0),
        "from_deg": (float, -360.0, 360.0),
        "turbulence": (str, None, None),
        "gust_mps": (float, 0.0, 10.0),
        "gust_every_s": (float, 2.0, 600.0),
    },
    "run": {"duration_s": (float, 1.0, 7200.0), "seed": (int, 0, 2**31 - 1), "law": (str, None, None)},
    "landing": {"go_around_below_m": (float, 0.0, 100.0), "after_disarm_s": (float, 0.0, 600.0)},
    "sensors": {"noise": (bool, None, None), "rc_receiver": (bool, None, None)},
    "battery": {
        "capacity_mah": (float, 10.0, 50_000.0),
        "cells": (int, 1, 12),
        "resistance_ohm": (float, 0.0, 2.0),
        "avionics_a": (float, 0.0, 20.0),
    },
    "mission": {"file": (str, None, None), "fence": (str, None, None), "rally": (str, None, None)},
}
_TURBULENCE = ("none", "light", "moderate", "severe")
# what each key means (the documentation's scenario reference is generated from these tables)
KEY_HELP: dict[str, dict[str, str]] = {
    "start": {
        "lat_deg": "latitude of home and of the path's origin (required)",
        "lon_deg": "longitude of home and of the path's origin (required)",
        "alt_m": "starting altitude above home; the daemon holds it",
        "heading_deg": "starting heading, clockwise from north",
        "airspeed_mps": "starting airspeed",
        "north_m": "starting position north of home",
        "east_m": "starting position east of home",
        "on_ground": "start at rest on the belly at the start position (alt_m and airspeed_mps unused)",
        "terrain_m": "the ground's height above sea level (flat): home's altitude, the field's elevation (thinner air)",
    },
    "wind": {
        "speed_mps": "steady wind speed",
        "from_deg": "direction the wind blows from, clockwise from north",
        "turbulence": "JSBSim's MIL-spec turbulence: none, light, moderate or severe",
        "gust_mps": "amplitude of the 1-cos gusts on the steady wind (0: none)",
        "gust_every_s": "mean time between gusts",
    },
    "run": {
        "duration_s": "seconds of flight",
        "seed": "the simulator's noise and turbulence seed",
        "law": "the guidance law the daemon flies (NAV_LAW)",
    },
    "landing": {
        "go_around_below_m": "on the approach below this height the ground station sends DO_GO_AROUND once (0: never)",
        "after_disarm_s": "the run goes on this long after the disarm on the ground (0: it ends at the disarm)",
    },
    "sensors": {
        "noise": "add the sensor models' noise and biases (false: perfect sensors)",
        "rc_receiver": "emulate a PPM receiver with signal (false: the ground station's joystick is the RC input)",
    },
    "battery": {
        "capacity_mah": "the simulated pack's capacity",
        "cells": "its cells in series",
        "resistance_ohm": "its internal resistance",
        "avionics_a": "the current drawn besides the motor's",
    },
    "mission": {
        "file": "a .plan or .waypoints file flown from its home (relative to the scenario; empty: the path)",
        "fence": "a fence file for it (.plan or .waypoints)",
        "rally": "a rally file for it (.plan or .waypoints)",
    },
}
# [section] key -> the Scenario field it fills
_FIELD_OF: dict[str, dict[str, str]] = {
    "start": {
        "lat_deg": "lat_deg",
        "lon_deg": "lon_deg",
        "alt_m": "alt_m",
        "heading_deg": "heading_deg",
        "airspeed_mps": "airspeed_mps",
        "north_m": "north_m",
        "east_m": "east_m",
        "on_ground": "on_ground",
        "terrain_m": "terrain_m",
    },
    "wind": {
        "speed_mps": "wind_speed_mps",
        "from_deg": "wind_from_deg",
        "turbulence": "turbulence",
        "gust_mps": "gust_mps",
        "gust_every_s": "gust_every_s",
    },
    "run": {"duration_s": "duration_s", "seed": "seed", "law": "law"},
    "landing": {"go_around_below_m": "go_around_below_m", "after_disarm_s": "after_disarm_s"},
    "sensors": {"noise": "noise", "rc_receiver": "rc_receiver"},
    "battery": {
        "capacity_mah": "battery_capacity_mah",
        "cells": "battery_cells",
        "resistance_ohm": "battery_resistance_ohm",
        "avionics_a": "battery_avionics_a",
    },
    "mission": {"file": "mission_file", "fence": "mission_fence", "rally": "mission_rally"},
}


class KeyDoc(NamedTuple):
    """One scenario key as its reference lists it."""

    section: str
    key: str
    type: str
    allowed: str
    default: Any  # "required" for a key without one
    meaning: str


def key_reference() -> list[KeyDoc]:
    """Every key of every plain section: type, what values it takes, default and meaning."""
    defaults = {f.name: f.default for f in fields(Scenario)}
    choices = {"turbulence": ", ".join(_TURBULENCE), "law": ", ".join(LAWS)}
    out = []
    for section, keys in _SCHEMA.items():
        for key, (kind, lo, hi) in keys.items():
            default = defaults[_FIELD_OF[section][key]]
            if key in choices:
                allowed = choices[key]
            elif kind is bool:
                allowed = "true, false"
            elif kind is str:
                allowed = "a file name"
            else:
                allowed = f"{lo:g} … {hi:g}"
            required = default is MISSING
            out.append(
                KeyDoc(
                    section, key, kind.__name__, allowed, "required" if required else default, KEY_HELP[section][key]
                )
            )
    return out


def _check(source: str, section: str, key: str, value: Any, kind: type, lo, hi) -> Any:
    where = f"{source}: [{section}] {key}"
    if kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where} must be true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where} must be a number, got {value!r}")
    if kind is int and not isinstance(value, int):
        raise ScenarioError(f"{where} must be an integer, got {value!r}")
    if not math.isfinite(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ScenarioError(f"{where} = {value} outside [{lo}, {hi}]")
    return kind(value)


def parse_scenario(data: dict[str, Any], source: str = "<scenario>", name: str = "scenario") -> Scenario:
    known = set(_SCHEMA) | {"path", "faults", "params", "aircraft", "launch", "mission"}
    unknown = set(data) - known
    if unknown:
        raise ScenarioError(
            f"{source}: unknown section(s) {', '.join(sorted(unknown))}; expected {', '.join(sorted(known))}"
        )
    values: dict[str, Any] = {}
    for section, keys in _SCHEMA.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: [{section}] must be a table")
        if section == "mission":  # beside [mission]'s keys, its items: [[mission.item]]
            table = {k: v for k, v in table.items() if k != "item"}
        for key in table:
            if key not in keys:
                raise ScenarioError(f"{source}: unknown key [{section}] {key}; expected one of {', '.join(keys)}")
        for key, (kind, lo, hi) in keys.items():
            if key in table:
                values[(section, key)] = _check(source, section, key, table[key], kind, lo, hi)
    for key in ("lat_deg", "lon_deg"):
        if ("start", key) not in values:
            raise ScenarioError(f"{source}: [start] {key} is required")
    if "path" not in data:
        raise ScenarioError(f"{source}: a [path] section is required")
    try:
        path_from_spec(data["path"])
    except PathSpecError as err:
        raise ScenarioError(f"{source}: {err}") from None
    law = values.get(("run", "law"), Scenario.law)
    if law not in LAWS:
        raise ScenarioError(f"{source}: [run] law {law!r} unknown; expected one of {', '.join(LAWS)}")
    turbulence = values.get(("wind", "turbulence"), Scenario.turbulence)
    if turbulence not in _TURBULENCE:
        raise ScenarioError(
            f"{source}: [wind] turbulence {turbulence!r} unknown; expected one of {', '.join(_TURBULENCE)}"
        )
    faults = tuple(_parse_fault(source, i, f) for i, f in enumerate(data.get("faults", [])))
    launch = None
    if "launch" in data:
        if not isinstance(data["launch"], dict):
            raise ScenarioError(f"{source}: [launch] must be a table")
        if not values.get(("start", "on_ground"), False):
            raise ScenarioError(f"{source}: [launch] needs [start] on_ground = true (a launch starts at rest)")
        try:
            launch = parse_launch(data["launch"])
        except LaunchError as err:
            raise ScenarioError(f"{source}: [launch] {err}") from None
    mission = data.get("mission", {}).get("item", [])
    if not isinstance(mission, list):
        raise ScenarioError(f"{source}: [[mission.item]] must be an array of tables")
    if mission and values.get(("mission", "file")):
        raise ScenarioError(f"{source}: [mission] file or [[mission.item]], not both")
    steps = tuple(_parse_step(source, i, item) for i, item in enumerate(mission))
    given = {_FIELD_OF[section][key]: value for (section, key), value in values.items()}
    params = data.get("params", {})
    if not isinstance(params, dict) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in params.values()
    ):
        raise ScenarioError(f"{source}: [params] must map parameter names to numbers")
    return Scenario(
        name=name,
        path=dict(data["path"]),
        faults=faults,
        launch=launch,
        mission=steps,
        params=dict(params),
        aircraft=_parse_aircraft(source, data.get("aircraft", {})),
        source=source,
        **given,
    )


_AIRCRAFT_KEYS = {"model": str, "root": str, "coefficients": dict, "mass": dict}


def _parse_aircraft(source: str, table: Any) -> dict[str, Any]:
    """[aircraft]: which JSBSim aircraft and what of it to override (checked against the model
    when the simulator loads it: sitl.sim.jsbsim_model.AircraftSpec)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [aircraft] must be a table")
    for key, value in table.items():
        kind = _AIRCRAFT_KEYS.get(key)
        if kind is None:
            raise ScenarioError(f"{source}: unknown key [aircraft] {key}; expected one of {', '.join(_AIRCRAFT_KEYS)}")
        if not isinstance(value, kind):
            raise ScenarioError(f"{source}: [aircraft] {key} must be a {kind.__name__}")
        if kind is dict and not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value.values()
        ):
            raise ScenarioError(f"{source}: [aircraft.{key}] must map names to finite numbers")
    return dict(table)


# MAV_CMD ids a scenario's mission may name (the daemon decides which it flies)
MISSION_COMMANDS = {
    "NAV_WAYPOINT": 16,
    "NAV_LOITER_UNLIM": 17,
    "NAV_LOITER_TURNS": 18,
    "NAV_LOITER_TIME": 19,
    "NAV_RETURN_TO_LAUNCH": 20,
    "NAV_LAND": 21,
    "NAV_TAKEOFF": 22,
    "NAV_LOITER_TO_ALT": 31,
    "DO_LAND_START": 189,
    "DO_GO_AROUND": 191,
    "DO_JUMP": 177,
    "DO_CHANGE_SPEED": 178,
    "DO_SET_SERVO": 183,
}
_STEP_SCHEMA = {
    "north_m": (float, -20000.0, 20000.0),
    "east_m": (float, -20000.0, 20000.0),
    "alt_m": (float, -100.0, 5000.0),
    "p1": (float, -1e7, 1e7),
    "p2": (float, -1e7, 1e7),
    "p3": (float, -1e7, 1e7),
    "p4": (float, -1e7, 1e7),
}


@dataclass(frozen=True)
class MissionStep:
    """One ``[[mission.item]]`` item: a MAV_CMD by name, its position from home (m) and altitude above
    home, and its params 1-4."""

    command: str
    north_m: float = 0.0
    east_m: float = 0.0
    alt_m: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    p3: float = 0.0
    p4: float = 0.0

    @property
    def command_id(self) -> int:
        return MISSION_COMMANDS[self.command]

    def table(self) -> dict[str, Any]:
        return {"command": self.command} | {k: getattr(self, k) for k in _STEP_SCHEMA}


POSITIONLESS = {"DO_JUMP", "DO_CHANGE_SPEED", "DO_SET_SERVO", "DO_GO_AROUND"}


def mission_items(sc: Scenario) -> list[MissionItem]:
    """The scenario's mission as the daemon reads it from its disk: item 0 home (on the ground
    at home), then each step, positions from home converted to latitude and longitude."""
    frame = LocalFrame(sc.lat_deg, sc.lon_deg, sc.terrain_m)
    home = MissionItem(
        0, 16, Frame.GLOBAL, lat_e7=round(sc.lat_deg * 1e7), lon_e7=round(sc.lon_deg * 1e7), alt_m=sc.terrain_m
    )
    items = [home]
    for seq, step in enumerate(sc.mission, 1):
        lat = lon = 0.0
        if step.command not in POSITIONLESS:
            lat, lon, _ = frame.to_lla(step.north_m, step.east_m, 0.0)
        items.append(
            MissionItem(
                seq,
                step.command_id,
                Frame.GLOBAL_RELATIVE_ALT,
                step.p1,
                step.p2,
                step.p3,
                step.p4,
                round(lat * 1e7),
                round(lon * 1e7),
                step.alt_m,
            )
        )
    return items


def _parse_step(source: str, index: int, table: Any) -> MissionStep:
    where = f"[[mission.item]] #{index + 1}"
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: {where} must be a table")
    command = table.get("command")
    if command not in MISSION_COMMANDS:
        raise ScenarioError(
            f"{source}: {where} command {command!r} unknown; expected one of {', '.join(MISSION_COMMANDS)}"
        )
    unknown = set(table) - set(_STEP_SCHEMA) - {"command"}
    if unknown:
        raise ScenarioError(
            f"{source}: {where}: unknown key(s) {', '.join(sorted(unknown))}; "
            f"allowed: command, {', '.join(_STEP_SCHEMA)}"
        )
    section = f"mission #{index + 1}"
    values = {k: _check(source, section, k, table[k], *_STEP_SCHEMA[k]) for k in _STEP_SCHEMA if k in table}
    return MissionStep(command, **values)


def _parse_fault(source: str, index: int, table: Any) -> Fault:
    where = f"{source}: [[faults]] #{index + 1}"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    kind = table.get("kind")
    if kind not in INJECTORS:
        raise ScenarioError(f"{where}: kind {kind!r} unknown; expected one of {', '.join(INJECTORS)}")
    kind = FaultKind(kind)
    extra = INJECTORS[kind].OPTIONS
    allowed = {"kind", "start_s", "duration_s"} | set(extra)
    unknown = set(table) - allowed
    if unknown:
        raise ScenarioError(
            f"{where} ({kind}): unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}"
        )
    for key in ("start_s", "duration_s"):
        if key not in table:
            raise ScenarioError(f"{where} ({kind}): {key} is required")
    start = _check(source, "faults", "start_s", table["start_s"], float, 0.0, 7200.0)
    duration = _check(source, "faults", "duration_s", table["duration_s"], float, 0.01, 7200.0)
    options = {}
    for key, (kind_t, lo, hi, default) in extra.items():
        options[key] = _check(source, "faults", key, table[key], kind_t, lo, hi) if key in table else default
    return Fault(kind, start, duration, options)


def load_scenario(name_or_path: str) -> Scenario:
    """Load a shipped scenario by name (``config/scenarios/NAME.toml``) or a file path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.toml"
    if not path.exists():
        available = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
        raise ScenarioError(f"scenario {name_or_path!r} not found (looked for {path}); available: {available}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    return parse_scenario(data, str(path), path.stem)
