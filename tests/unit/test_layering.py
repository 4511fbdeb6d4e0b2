"""The floors and the daemon's imports: each floor imports only the floors below it (inside
functions too), no module imports another's private names, and the core dependencies are
exactly what the daemon imports."""

import ast
import re
import subprocess
import sys
import tomllib

import pytest

from tests.conftest import ROOT


def test_the_daemon_import_graph_never_reaches_sitl_or_jsbsim():
    code = (
        "import sys; import minave.cli, autopilot.daemon, hal.mnav, hal.linux.board; "
        "import autopilot.link.adapter; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('sitl', 'jsbsim', 'matplotlib', 'dask')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


FLOORS = ("hal", "autopilot", "sitl", "minave")  # each may import only the floors below it
# the browser view (minave/view): above autopilot, beside sitl (neither imports the other),
# under the CLI; of its own package it imports only itself
FORBIDDEN = {floor: set(FLOORS[i + 1 :]) for i, floor in enumerate(FLOORS[:-1])}
FORBIDDEN["minave/view"] = {"sitl", "minave"}
OWN_PACKAGE = {"minave/view": "minave.view"}


def _forbidden(floor, module):
    own = OWN_PACKAGE.get(floor)
    if own and (module == own or module.startswith(own + ".")):
        return False
    return module.split(".")[0] in FORBIDDEN[floor]


def _imports(path):
    """(line, module) of every import in ``path``, function-local ones included."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module


@pytest.mark.parametrize("floor", sorted(FORBIDDEN))
def test_no_module_imports_an_upper_floor_even_inside_a_function(floor):
    offences = [
        f"{path.relative_to(ROOT)}:{lineno}: imports {module}"
        for path in (ROOT / floor).rglob("*.py")
        for lineno, module in _imports(path)
        if _forbidden(floor, module)
    ]
    assert offences == []


# sitl's rooms, one way: the simulator proper, the runners on it, the benchmarks on both
SITL_ROOMS = ("sim", "runners", "benches")


@pytest.mark.parametrize("room", SITL_ROOMS[:-1])
def test_no_sitl_room_imports_a_room_above_it(room):
    above = {f"sitl.{r}" for r in SITL_ROOMS[SITL_ROOMS.index(room) + 1 :]}
    offences = [
        f"{path.relative_to(ROOT)}:{lineno}: imports {module}"
        for path in (ROOT / "sitl" / room).rglob("*.py")
        for lineno, module in _imports(path)
        if ".".join(module.split(".")[:2]) in above
    ]
    assert offences == []


def test_every_sitl_module_lives_in_a_room():
    loose = [p.name for p in (ROOT / "sitl").glob("*.py") if p.name != "__init__.py"]
    assert loose == []
    assert sorted(p.name for p in (ROOT / "sitl").iterdir() if p.is_dir() and p.name != "__pycache__") == sorted(
        SITL_ROOMS
    )


def test_command_lines_are_parsed_only_by_the_cli():
    """argparse belongs to the top floor: every other floor takes typed arguments."""
    offences = [
        f"{path.relative_to(ROOT)}:{lineno}: imports {module}"
        for floor in ("hal", "autopilot", "sitl", "minave/view")
        for path in (ROOT / floor).rglob("*.py")
        for lineno, module in _imports(path)
        if module == "argparse"
    ]
    assert offences == []


DIST_OF_IMPORT = {"pymavlink": "pymavlink", "serial": "pyserial", "pyubx2": "pyubx2", "smbus2": "smbus2"}


def test_core_dependencies_are_exactly_what_the_daemon_imports():
    """hal and autopilot (every import, function-local ones too) and the CLI's module level:
    their third-party imports are the core dependencies, nothing more (numpy, jsbsim... are sitl's)."""

    first_party = {"hal", "autopilot", "sitl", "minave", "minave_data"}
    imported = set()
    files = [*(ROOT / "hal").rglob("*.py"), *(ROOT / "autopilot").rglob("*.py"), *(ROOT / "config").glob("*.py")]
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split(".")[0])
    cli = ast.parse((ROOT / "minave" / "cli.py").read_text())
    for node in cli.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            imported |= {n.split(".")[0] for n in names}
    third_party = {m for m in imported - first_party if m not in sys.stdlib_module_names and m != "__future__"}
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {re.split(r"[<>=\[ ]", d)[0] for d in meta["dependencies"]}
    assert {DIST_OF_IMPORT.get(m, m) for m in third_party} == declared


def test_no_module_imports_a_private_name_from_another_module():

    offences = []
    for floor in (*FLOORS, "tests"):
        for path in (ROOT / floor).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                    if private:
                        offences.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.module} {private}")
    assert offences == []


# the link's rooms, one way: the core imports the rooms; a room knows only the context contract
LINK_ROOMS = ("commands", "streams", "mission_protocol", "param_protocol", "log_protocol", "context")


def _imports_link_core(node):
    if isinstance(node, ast.Import):
        return any(a.name == "autopilot.link.core" for a in node.names)
    if not isinstance(node, ast.ImportFrom):
        return False
    base = "autopilot.link" if node.level == 1 else ""  # a room's own package, relatively
    module = ".".join(p for p in (base if node.level else "", node.module or "") if p)
    return module == "autopilot.link.core" or (module == "autopilot.link" and any(a.name == "core" for a in node.names))


@pytest.mark.parametrize("room", LINK_ROOMS)
def test_no_link_room_imports_the_link_core_even_for_type_checking(room):
    tree = ast.parse((ROOT / "autopilot" / "link" / f"{room}.py").read_text())
    offences = [node.lineno for node in ast.walk(tree) if _imports_link_core(node)]
    assert offences == []
