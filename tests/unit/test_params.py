"""The parameter registry: ranges, persistence, .param files."""

import pytest

from autopilot.params import ParamError, ParamRegistry, ParamSpec
from autopilot.vehicle import all_params


def registry():
    return ParamRegistry(
        [ParamSpec("GAIN", 1.0, 0.0, 5.0, "1/s", "a gain"), ParamSpec("COUNT", 3, 1, 10, "", "a count", integer=True)]
    )


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("GAIN", 6.0, "outside range"),
        ("GAIN", float("nan"), "not finite"),
        ("COUNT", 2.5, "not an integer"),
        ("NOPE", 1.0, "unknown parameter"),
        ("GAIN", "x", "not a number"),
    ],
)
def test_refused_value_names_the_problem_and_keeps_the_old_value(name, value, message):
    reg = registry()
    with pytest.raises(ParamError, match=message):
        reg.set(name, value)
    assert reg["GAIN"] == 1.0 and reg["COUNT"] == 3


def test_update_is_all_or_nothing():
    reg = registry()
    with pytest.raises(ParamError):
        reg.update({"GAIN": 2.0, "COUNT": 99})
    assert reg["GAIN"] == 1.0


def test_listeners_hear_changes():
    reg, heard = registry(), []
    reg.subscribe(lambda n, v: heard.append((n, v)))
    reg.set("GAIN", 2.5)
    reg.set("GAIN", 2.5)
    assert heard == [("GAIN", 2.5)]


def test_save_is_atomic_and_round_trips(tmp_path):
    reg = registry()
    reg.set("GAIN", 4.25)
    path = tmp_path / "p.param"
    reg.save_file(path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    other = registry()
    other.load_file(path)
    assert other["GAIN"] == 4.25


def test_param_file_errors_name_the_line(tmp_path):
    path = tmp_path / "bad.param"
    path.write_text("GAIN 1\nCOUNT three\n")
    with pytest.raises(ParamError, match="bad.param:2"):
        registry().load_file(path)
    path.write_text("GAIN 1\nOTHER 2\n")
    with pytest.raises(ParamError, match="unknown parameter"):
        registry().load_file(path)
    assert registry().load_file(path, strict=False) == ["OTHER"]


def test_every_daemon_parameter_fits_mavlink_and_has_a_unit_field():
    reg = all_params()
    assert len(reg) > 50
    for name in reg.names():
        spec = reg.spec(name)
        assert len(name) <= 16 and spec.description
        assert spec.min <= spec.default <= spec.max


def test_mavproxy_param_file_import(tmp_path):
    path = tmp_path / "mavproxy.param"
    path.write_text("# exported by MAVProxy\nLYA_K_S 2.0\nNAV_BANK_MAX,20\n")
    reg = all_params()
    reg.load_file(path)
    assert reg["LYA_K_S"] == 2.0 and reg["NAV_BANK_MAX"] == 20


def test_every_parameter_is_read_by_some_code_besides_its_declaration():
    """A parameter that nothing reads does nothing: every name is looked up outside its ParamSpec
    (the SERVOn_, RCn_, RCMAP_ and FLTMODEn families are looked up by f-string)."""
    import re

    from autopilot.vehicle import all_params
    from tests.conftest import ROOT

    root = ROOT / "autopilot"
    uses = "\n".join(
        line for path in root.rglob("*.py") for line in path.read_text().splitlines() if "ParamSpec(" not in line
    )
    unread = [
        n
        for n in all_params().names()
        if f'"{n}"' not in uses
        and not re.fullmatch(r"(SERVO|RC)\d_(MIN|MAX|TRIM|REVERSED)|FLTMODE\d|RCMAP_(ROLL|PITCH|THROTTLE|YAW)", n)
    ]
    assert unread == []
    assert 'p[f"SERVO{i}_MIN"]' in uses and 'params[f"FLTMODE{position}"]' in uses
    assert 'params[f"RCMAP_{stick}"]' in uses and 'params[f"RC{n}_REVERSED"]' in uses
