"""The documentation's generated pages, and the MkDocs hook that renders them.

Theory of operation
-------------------
A page under ``docs/`` holds a marker line ``<!-- minave:NAME -->`` where a generated table
belongs; ``mkdocs.yml`` names this file under ``hooks:``, and MkDocs calls ``on_page_markdown``
for every page, which replaces each marker by ``GENERATORS[NAME]()``. The generators read the
facts where they live: the parameter specs (``autopilot.vehicle.all_params``), the scenario
schema (``sitl.sim.scenario``), the path builders, the fault injectors, the daemon's
configuration dataclasses, the MAVLink link's handler, command and stream tables, and the
benchmarks' JSON in ``bench/``. So ``mkdocs build --strict`` always renders the tree it is run
in, and no figure or key is written twice. An unknown marker, or a benchmark file whose
command is not known, stops the build with an error naming it.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BENCH_DIR = ROOT / "bench"
MARKER = re.compile(r"^<!-- minave:([a-z_]+) -->$", re.MULTILINE)
# benchmark files no `minave bench NAME` writes: the command that produced each
BENCH_SOURCES = {
    "paper_truth_metrics": "minave sitl --lockstep --truth",
    "paper_estimator_metrics": "minave sitl --lockstep",
    "compare_crosswind": "minave compare --scenario sinusoid_crosswind --truth",
}
ROWS_AS_TABLE_MAX = 40  # a longer list of records is shown as its bench's own summary
RECORDS_AS_COLUMNS_MAX = 8  # up to this many records are shown as columns, one row a field


class DocsError(ValueError):
    """A page or a benchmark file cannot be rendered; the message names it."""


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}"
    if value is None:
        return "-"
    if isinstance(value, list | tuple):
        return ", ".join(_cell(v) for v in value)
    return str(value).replace("|", "\\|").replace("\n", " ")


def _table(head: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _first_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return " ".join(doc.split("\n\n")[0].split())


# --- parameters -------------------------------------------------------------------------------
def _num(value: float, integer: bool) -> str:
    return str(int(value)) if integer or value == int(value) and abs(value) < 1e15 else f"{value:g}"


def parameters() -> str:
    """Every parameter of the daemon, in declaration order, grouped by the prefix of its name
    (as ground stations and ArduPilot's reference group them)."""
    from autopilot.vehicle.core import all_params

    registry = all_params()
    prefixes = {name.split("_")[0] for name in registry.names()}

    def group(name: str) -> str:  # RC1_MIN and RC2_MIN together, L1_PERIOD alone
        prefix = name.split("_")[0]
        base = prefix.rstrip("0123456789")
        return base if sum(p.rstrip("0123456789") == base for p in prefixes) > 1 else prefix

    groups: dict[str, list[list[Any]]] = {}
    for name in registry.names():
        spec = registry.spec(name)
        allowed = (
            ", ".join(_num(c, spec.integer) for c in spec.choices)
            if spec.choices
            else f"{_num(spec.min, spec.integer)} … {_num(spec.max, spec.integer)}"
        )
        row = [f"`{name}`", spec.description, spec.unit or "-", allowed, _num(spec.default, spec.integer)]
        groups.setdefault(group(name), []).append(row + ["integer" if spec.integer else "real"])
    pairs = [
        f"* `{p.lower}` stays below `{p.upper}`" + (f" by at least {p.margin:g}" if p.margin else "")
        for p in registry.pairs()
    ]
    head = ["name", "description", "unit", "range or values", "default", "type"]
    return (
        f"{len(registry)} parameters.\n\n"
        + "\n\n".join(f"## {prefix}\n\n" + _table(head, rows) for prefix, rows in groups.items())
        + "\n\n## Limit pairs\n\nPairs that must stay ordered (a set that would cross one is refused, naming both):\n\n"
        + "\n".join(pairs)
    )


# --- scenarios --------------------------------------------------------------------------------
def scenario_keys() -> str:
    """Every scenario section and key: type, range, default and meaning, from the schema."""
    from sitl.sim.scenario import key_reference

    out = []
    by_section: dict[str, list[list[Any]]] = {}
    for k in key_reference():
        by_section.setdefault(k.section, []).append([f"`{k.key}`", k.type, k.allowed, k.default, k.meaning])
    for section, rows in by_section.items():
        out.append(f"### `[{section}]`\n\n" + _table(["key", "type", "range or values", "default", "meaning"], rows))
    return "\n\n".join(out)


def path_types() -> str:
    """The ``[path]`` types: required and optional keys, with the builder's defaults."""
    from autopilot.guidance.paths import path_types as types

    rows = []
    for kind, (required, optional, builder) in types().items():
        params = inspect.signature(builder.__init__).parameters
        shown = [
            f"`{k}` ({params[k].default!r})"
            if k in params and params[k].default is not inspect.Parameter.empty
            else f"`{k}`"
            for k in sorted(optional)
        ]
        rows.append(
            [f"`{kind}`", ", ".join(f"`{k}`" for k in sorted(required)), ", ".join(shown) or "-", _first_line(builder)]
        )
    return _table(["type", "required keys", "optional keys (default)", "the path"], rows)


def fault_kinds() -> str:
    """The ``[[faults]]`` kinds: what each does and its own keys."""
    from sitl.sim.faults import INJECTORS

    rows = []
    for kind, injector in INJECTORS.items():
        options = ", ".join(
            f"`{k}` ({o.type.__name__}, {o.lo:g} … {o.hi:g}, default {_cell(o.default)})"
            for k, o in injector.OPTIONS.items()
        )
        rows.append([f"`{kind}`", _first_line(injector), options or "-"])
    return _table(["kind", "what it does", "its own keys"], rows)


def scenarios() -> str:
    """The shipped scenarios, each with its file's opening comment."""
    from sitl.sim.scenario import SCENARIO_DIR

    rows = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        comment = []
        for line in path.read_text().splitlines():
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("# ").strip())
        rows.append([f"`{path.stem}`", " ".join(comment) or "-"])
    return _table(["scenario", "what it flies"], rows)


# --- the daemon's configuration ----------------------------------------------------------------
def config_keys() -> str:
    """The daemon's configuration sections and keys, with their types and defaults."""
    from autopilot.config import DaemonConfig
    from hal.boards import BOARD_KEYS

    shipped = tomllib.loads((ROOT / "config" / "minave1.toml").read_text())
    out = []
    board = shipped.get("board", {})
    rows = [[f"`{k}`", board.get(k, "-")] for k in sorted(BOARD_KEYS)]
    out.append("### `[board]`\n\n" + _table(["key", "value in the shipped MINAVE I configuration"], rows))
    for section in dataclasses.fields(DaemonConfig):
        default = section.default_factory() if section.default_factory is not dataclasses.MISSING else section.default
        if not dataclasses.is_dataclass(default):
            continue
        rows = [
            [f"`{f.name}`", str(f.type), getattr(default, f.name), shipped.get(section.name, {}).get(f.name, "-")]
            for f in dataclasses.fields(default)
        ]
        out.append(f"### `[{section.name}]`\n\n" + _table(["key", "type", "default", "shipped MINAVE I value"], rows))
    return "\n\n".join(out)


def shipped_config() -> str:
    """The shipped board configuration, as ``minave config init`` writes it."""
    return "```toml\n" + (ROOT / "config" / "minave1.toml").read_text().rstrip() + "\n```"


def systemd_unit() -> str:
    """The shipped systemd unit, as ``minave config unit`` writes it (before its ExecStart is set)."""
    return "```ini\n" + (ROOT / "config" / "systemd" / "minave.service").read_text().rstrip() + "\n```"


# --- failsafes ----------------------------------------------------------------------------------
def failsafes() -> str:
    """The failsafe table: what triggers each row, after how long, what it does and from where."""
    from autopilot.vehicle.failsafes import ALL_MODES, FAILSAFES

    rows = []
    for row in FAILSAFES:
        if row.action is None:
            action, where = "no mode change", "-"
        else:
            action = row.action.name + (" (once a position estimate is there)" if row.needs_position else "")
            left_out = sorted(m.name for m in ALL_MODES - row.acts_in)
            where = (
                "every mode but " + ", ".join(left_out)
                if len(left_out) < len(row.acts_in)
                else ", ".join(sorted(m.name for m in row.acts_in))
            )
        rows.append(
            [
                f"`{row.name}`",
                f"`{row.message}`",
                f"`{row.delay_param}`" if row.delay_param else "at once",
                action,
                where,
                row.recovery.value,
            ]
        )
    return _table(["row", "STATUSTEXT", "after", "action", "acts in", "when it clears"], rows)


# --- logs --------------------------------------------------------------------------------------
def onboard_log() -> str:
    """The onboard log's columns, in order (units in their names)."""
    from autopilot.daemon import OnboardLog

    return ", ".join(f"`{name}`" for name in OnboardLog.FIELDS)


# --- MAVLink -----------------------------------------------------------------------------------
def _link_core() -> Any:
    from autopilot.link.core import LinkCore
    from autopilot.vehicle import Vehicle, all_params
    from hal.null import NullBoard

    return LinkCore(Vehicle(NullBoard("docs").board, all_params()))


def mavlink_messages() -> str:
    """The messages the link answers: its handler table, and the room that serves each."""
    core = _link_core()
    rows = []
    for name, handler in core.handlers.items():
        owner = type(getattr(handler, "__self__", None)).__name__
        note = _first_line(handler)
        rows.append([f"`{name}`", f"`{owner}.{handler.__name__}`" + (f": {note}" if note else "")])
    return _table(["message", "handled by"], rows)


def mavlink_commands() -> str:
    """The commands (COMMAND_LONG and COMMAND_INT) the link answers; any other is UNSUPPORTED."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from autopilot.link.commands import COMMANDS

    rows = []
    for number, handler in COMMANDS.items():
        entry = mavlink.enums["MAV_CMD"][number]
        rows.append([f"`{entry.name}` ({number})", _first_line(handler) or entry.description.split(". ")[0]])
    return _table(["command", "what it does"], rows)


def mavlink_streams() -> str:
    """The telemetry the link streams: default rate and the REQUEST_DATA_STREAM group."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from autopilot.link.streams import STREAMS

    groups = mavlink.enums["MAV_DATA_STREAM"]
    rows = [
        [
            f"`{s.name}`",
            f"{s.default_hz:g}" if s.default_hz else "on request",
            groups[s.group].name if s.group is not None else "-",
        ]
        for s in STREAMS
    ]
    return _table(["message", "default rate (Hz)", "stream group"], rows)


# --- benchmarks --------------------------------------------------------------------------------
def _subcommands(parser: Any) -> dict[str, Any]:
    """A parser's sub-commands (argparse keeps them in its one action whose choices are parsers)."""
    return next(a.choices for a in parser._actions if isinstance(a.choices, dict))


def _bench_commands() -> dict[str, str]:
    """Each benchmark file's command: ``minave bench NAME`` for each of its sub-commands, and the rest."""
    from minave.cli import build_parser

    names = _subcommands(_subcommands(build_parser())["bench"])
    return {name: f"minave bench {name}" for name in names} | BENCH_SOURCES


def _render_bench(name: str, data: Any) -> str:
    if name == "campaign":  # {source: {path: {law: figures}}} beside the runs' settings
        from sitl.benches.campaign import table

        return table(data)
    if isinstance(data, dict):
        return _table(["figure", "value"], [[f"`{k}`", v] for k, v in data.items()])
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise DocsError(f"bench/{name}.json: neither an object nor a list of records")
    if name == "guidance":
        from sitl.benches.guidance import summarise

        return "```\n" + summarise(data).rstrip() + "\n```"
    if len(data) > ROWS_AS_TABLE_MAX:
        raise DocsError(f"bench/{name}.json: {len(data)} records; give it a summary in minave/docs_pages.py")
    head = [k for k in data[0] if all(not isinstance(r.get(k), dict | list) for r in data)]
    if len(data) <= RECORDS_AS_COLUMNS_MAX:  # a few wide records read best side by side, named by
        # their first field that tells them apart (a law, a fault), else numbered
        naming = next((k for k in head if len({str(r.get(k)) for r in data}) == len(data)), None)
        names = [str(r[naming]) if naming else f"#{i + 1}" for i, r in enumerate(data)]
        rows = [[f"`{k}`", *(r.get(k) for r in data)] for k in head if k != naming]
        return _table([naming or "figure", *names], rows)
    return _table(head, [[r.get(k) for k in head] for r in data])


def benchmarks() -> str:
    """Every ``bench/*.json``, each with the command that wrote it."""
    commands = _bench_commands()
    out = []
    for path in sorted(BENCH_DIR.glob("*.json")):
        name = path.stem
        command = commands.get(name)
        if command is None:
            raise DocsError(f"bench/{name}.json: no command known to produce it; add it to BENCH_SOURCES")
        body = _render_bench(name, json.loads(path.read_text()))
        out.append(f"## {name}\n\n`{command}` wrote `bench/{name}.json`:\n\n{body}")
    return "\n\n".join(out)


GENERATORS: dict[str, Callable[[], str]] = {
    "parameters": parameters,
    "scenario_keys": scenario_keys,
    "path_types": path_types,
    "fault_kinds": fault_kinds,
    "scenarios": scenarios,
    "config_keys": config_keys,
    "shipped_config": shipped_config,
    "systemd_unit": systemd_unit,
    "failsafes": failsafes,
    "onboard_log": onboard_log,
    "mavlink_messages": mavlink_messages,
    "mavlink_commands": mavlink_commands,
    "mavlink_streams": mavlink_streams,
    "benchmarks": benchmarks,
}


def render(markdown: str, where: str = "<page>") -> str:
    """``markdown`` with every marker replaced by its generated Markdown."""

    def generated(match: re.Match) -> str:
        name = match.group(1)
        if name not in GENERATORS:
            raise DocsError(f"{where}: unknown marker minave:{name}; known: {', '.join(GENERATORS)}")
        return GENERATORS[name]()

    return MARKER.sub(generated, markdown)


# pictures the pages show, kept where they were made (the site gets a copy at each build)
PICTURES = {"img/view.png": BENCH_DIR / "view.png"}


def on_files(files: Any, config: Any) -> Any:
    """MkDocs hook: add the pictures that live outside ``docs/``."""
    from mkdocs.structure.files import File

    for dest, source in PICTURES.items():
        files.append(File.generated(config, dest, abs_src_path=str(source)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """MkDocs hook: render the page's markers."""
    return render(markdown, page.file.src_path)
