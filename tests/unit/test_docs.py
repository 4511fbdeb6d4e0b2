"""The documentation: its generated pages cover every parameter, scenario key, path type,
fault kind, MAVLink handler, failsafe and benchmark file; every marker a page uses is known;
the strict build passes; and no shipped file points at a file a clone does not have."""

import re
import subprocess
import sys
import tomllib

import pytest

from minave import docs_pages
from tests.conftest import ROOT

DOCS = ROOT / "docs"


def _rows(markdown: str) -> set[str]:
    """The first cell of every table row, without its backquotes."""
    return {m.group(1) for m in re.finditer(r"^\| `([^`]+)`", markdown, re.MULTILINE)}


def test_the_parameter_reference_lists_every_parameter_with_its_range_unit_and_default():
    from autopilot.vehicle import all_params

    registry = all_params()
    page = docs_pages.parameters()
    assert _rows(page) == set(registry.names())
    assert f"{len(registry)} parameters." in page
    row = next(line for line in page.splitlines() if line.startswith("| `NAV_BANK_MAX` |"))
    spec = registry.spec("NAV_BANK_MAX")
    assert spec.description in row and f"| {spec.unit} |" in row and f"{spec.min:g} … {spec.max:g}" in row


def test_the_scenario_reference_lists_every_key_and_every_listed_key_is_accepted():
    from sitl.sim.scenario import KEY_HELP, key_reference, parse_scenario

    keys = key_reference()
    assert {(k.section, k.key) for k in keys} == {(s, k) for s, table in KEY_HELP.items() for k in table}
    page = docs_pages.scenario_keys()
    for k in keys:
        assert f"| `{k.key}` |" in page and f"### `[{k.section}]`" in page
    # each documented key, set to its default (or to a value in range), parses
    data: dict = {"path": {"type": "line", "bearing_deg": 0.0}}
    for k in keys:
        value = k.default if k.default != "required" else 10.0
        data.setdefault(k.section, {})[k.key] = value
    parse_scenario(data, "documented-keys")


def test_every_key_a_shipped_scenario_uses_is_in_the_reference():
    from sitl.sim.scenario import SCENARIO_DIR, key_reference

    documented = {(k.section, k.key) for k in key_reference()}
    kinds = _rows(docs_pages.fault_kinds())
    types = _rows(docs_pages.path_types())
    for path in SCENARIO_DIR.glob("*.toml"):
        data = tomllib.loads(path.read_text())
        for section, table in data.items():
            if section in ("start", "wind", "run", "sensors", "battery"):
                assert {(section, key) for key in table} <= documented, path.name
        assert data["path"]["type"] in types
        assert {f["kind"] for f in data.get("faults", [])} <= kinds


def test_the_path_and_fault_references_list_every_type_and_kind():
    from autopilot.guidance.paths import path_types
    from sitl.sim.faults import INJECTORS

    assert _rows(docs_pages.path_types()) == set(path_types())
    page = docs_pages.fault_kinds()
    assert _rows(page) == {str(kind) for kind in INJECTORS}
    for injector in INJECTORS.values():
        for option in injector.OPTIONS:
            assert f"`{option}`" in page


def test_the_mavlink_reference_lists_every_handler_command_and_stream():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from autopilot.link.commands import COMMANDS
    from autopilot.link.core import LinkCore
    from autopilot.link.streams import STREAMS
    from autopilot.vehicle import Vehicle, all_params
    from hal.null import NullBoard

    handlers = LinkCore(Vehicle(NullBoard().board, all_params())).handlers
    assert _rows(docs_pages.mavlink_messages()) == set(handlers)
    commands = docs_pages.mavlink_commands()
    assert {f"{mavlink.enums['MAV_CMD'][n].name}" for n in COMMANDS} == _rows(commands)
    assert _rows(docs_pages.mavlink_streams()) == {s.name for s in STREAMS}


def test_the_failsafe_table_lists_every_row():
    from autopilot.vehicle.failsafes import FAILSAFES

    assert _rows(docs_pages.failsafes()) == {row.name for row in FAILSAFES}


def test_every_benchmark_file_is_rendered_with_the_command_that_wrote_it():
    page = docs_pages.benchmarks()
    for path in (ROOT / "bench").glob("*.json"):
        assert f"## {path.stem}\n" in page
        assert f"wrote `bench/{path.stem}.json`" in page
    assert "`minave bench loop` wrote" in page


def test_a_benchmark_file_no_known_command_wrote_stops_the_build(tmp_path, monkeypatch):
    (tmp_path / "mystery.json").write_text('{"x": 1}')
    monkeypatch.setattr(docs_pages, "BENCH_DIR", tmp_path)
    with pytest.raises(docs_pages.DocsError, match="mystery"):
        docs_pages.benchmarks()


def test_every_marker_in_the_pages_is_known_and_every_generator_is_used():
    used = {m.group(1) for page in DOCS.glob("*.md") for m in docs_pages.MARKER.finditer(page.read_text())}
    assert used == set(docs_pages.GENERATORS)
    with pytest.raises(docs_pages.DocsError, match="minave:nonsense"):
        docs_pages.render("<!-- minave:nonsense -->", "page.md")


def test_the_strict_documentation_build_passes(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    html = (tmp_path / "site" / "parameters.html").read_text()
    assert "NAV_BANK_MAX" in html and "<!-- minave:" not in html


def test_the_readme_is_a_short_guide_that_starts_with_the_two_quick_start_lines():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200
    start = lines.index("## Quick start")
    block = lines[start + 2 : start + 6]
    assert block[0] == "```" and block[3] == "```"
    assert block[1].endswith('pip install -e ".[sitl]" && minave sitl')
    assert block[2].endswith('pip install -e ".[test]" && minave check')


# The project's reference notes live outside the repository; a shipped file may name the
# project's own pages (docs/NAME.md) but never those notes, nor the folders that hold them.
REFERENCE_NOTES = (
    "airframe.md",
    "devices.md",
    "flight-cycle.md",
    "flight-notes.md",
    "gcs-contract.md",
    "guidance.md",
    "platform-notes.md",
    "style-by-example.md",
)
OUTSIDE = ("../shared", "shared/reference", "../seed")
SHIPPED = ("autopilot", "hal", "sitl", "minave", "config", "docs", "README.md")


def _shipped_text_files():
    for name in SHIPPED:
        top = ROOT / name
        for path in [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file()):
            try:
                yield path, path.read_text()
            except UnicodeDecodeError:
                continue  # a picture or another binary


def test_no_shipped_file_points_outside_the_repository():
    offences = []
    note = re.compile(r"([\w./-]*?)(" + "|".join(re.escape(n) for n in REFERENCE_NOTES) + r")")
    for path, text in _shipped_text_files():
        where = path.relative_to(ROOT)
        offences += [f"{where}: {bad}" for bad in OUTSIDE if bad in text]
        in_docs = where.parts[0] == "docs"
        for m in note.finditer(text):
            prefix, name = m.groups()
            own_page = (DOCS / name).is_file() and (prefix == "docs/" or (in_docs and prefix == ""))
            if not own_page:
                offences.append(f"{where}: {m.group(0)}")
    assert offences == []
