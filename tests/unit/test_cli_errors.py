"""Every ``minave`` sub-command refuses a bad value with exit status 2 and one line on stderr
that names the problem and the option: negative, zero and non-finite numbers, unknown names,
a taken port, a missing file, a file of random bytes. No traceback, no flight started."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from minave.cli import build_parser, main


@pytest.fixture
def files(tmp_path):
    noise = tmp_path / "noise.toml"
    noise.write_bytes(bytes(range(256)) * 4)  # random bytes: no text, let alone TOML or WPL
    existing = tmp_path / "minave1.toml"
    existing.write_text("# mine\n")
    return {"missing": str(tmp_path / "absent.toml"), "noise": str(noise), "existing": str(existing)}


@pytest.fixture
def taken_tcp():
    with socket.create_server(("127.0.0.1", 0)) as s:
        yield s.getsockname()[1]


@pytest.fixture
def taken_udp():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as pymavlink and MAVProxy bind
        s.bind(("127.0.0.1", 0))
        yield s.getsockname()[1]


BAD = [
    # (argv, what the one line must say); {name} is filled from the fixtures
    (["nonsense"], "invalid choice"),
    (["fly", "--board", "nope"], "--board"),
    (["fly", "--set", "link.gcs=udpout:127.0.0.1:14560"], "--set"),
    (["fly", "--set", "nonsense"], "SECTION.KEY=VALUE"),
    (["fly", "--set", "params.file=x", "--config", "{missing}"], "cannot read config"),
    (["fly", "--config", "{noise}"], "noise.toml"),
    (["sitl", "--duration", "-5"], "--duration"),
    (["sitl", "--duration", "0"], "--duration"),
    (["sitl", "--duration", "nan"], "--duration"),
    (["sitl", "--duration", "inf"], "--duration"),
    (["sitl", "--speedup", "0"], "--speedup"),
    (["sitl", "--seed", "-1"], "--seed"),
    (["sitl", "--seed", "many"], "--seed"),
    (["sitl", "--law", "nope"], "--law"),
    (["sitl", "--scenario", "no_such_scenario"], "--scenario"),
    (["sitl", "--scenario", "{missing}"], "--scenario"),
    (["sitl", "--scenario", "{noise}"], "--scenario"),
    (["sitl", "--gcs", "127.0.0.1:14550"], "--gcs"),
    (["sitl", "--gcs", "udpout:127.0.0.1:99999"], "--gcs"),
    (["sitl", "--gcs", "tcp:127.0.0.1:5760"], "--gcs"),
    (["sitl", "--gcs", "serial:/dev/ttyUSB0:fast"], "--gcs"),
    (["sitl", "--view-port", "0"], "--view-port"),
    (["sitl", "--view", "--view-port", "{taken_tcp}"], "--view-port"),
    (["sitl", "--out", "{noise}"], "--out"),
    (["sitl", "--mission", "{missing}"], "--mission"),
    (["sitl", "--mission", "{noise}"], "--mission"),
    (["sitl", "--out", "{noise}/flight"], "not a folder"),
    (["compare", "--out", "{noise}"], "--out"),
    (["campaign", "--out", "{noise}"], "--out"),
    (["bench", "faults", "--out", "{noise}"], "--out"),
    (["bench", "guidance", "--json", "{noise}/x.json"], "--json"),
    (["mission", "convert", "{missing}", "--out", "{noise}/m.txt"], "--out"),
    (["config", "init", "--out", "{noise}/minave1.toml"], "--out"),
    (["simulator", "--scenario", "quick_line", "--out", "{noise}"], "--out"),
    (["view", "--port", "-1"], "--port"),
    (["view", "--rate", "0"], "--rate"),
    (["view", "--gcs", "nowhere"], "--gcs"),
    (["view", "--gcs", "/dev/ttyUSB0,fast"], "baud"),
    (["view", "--gcs", "/dev/no_such_xbee,57600", "--port", "{free_tcp}"], "--gcs"),
    (["view", "--gcs", "udpin:127.0.0.1:{free_udp}", "--port", "{taken_tcp}"], "--port"),
    (["view", "--gcs", "udpin:127.0.0.1:{taken_udp}"], "--gcs"),
    (["compare", "--laws", "lyapunov,nope"], "--laws"),
    (["compare", "--wind", "-3"], "--wind"),
    (["compare", "--duration", "0"], "--duration"),
    (["campaign", "--runs", "0"], "--runs"),
    (["campaign", "--workers", "-2"], "--workers"),
    (["campaign", "--wind-max", "nan"], "--wind-max"),
    (["campaign", "--scenario", "{noise}"], "--scenario"),
    (["campaign", "--vary", "colour"], "--vary"),
    (["campaign", "--law", "lyapunov,warp"], "--law"),
    (["bench", "nope"], "invalid choice"),
    (["bench", "guidance", "--duration", "0"], "--duration"),
    (["bench", "guidance", "--workers", "0"], "--workers"),
    (["bench", "sitl", "--seconds", "-1"], "--seconds"),
    (["bench", "loop", "--seconds", "nan"], "--seconds"),
    (["bench", "flood", "--rate", "0"], "--rate"),
    (["bench", "durability", "--trials", "0"], "--trials"),
    (["bench", "view", "--flight-seconds", "-1"], "--flight-seconds"),
    (["bench", "armhf", "--seconds", "0"], "--seconds"),
    (["bench", "landing", "--runs", "0"], "--runs"),
    (["bench", "landing", "--out", "{noise}"], "--out"),
    (["bench", "landing", "--json", "{noise}/x.json"], "--json"),
    (["bench", "survey", "--runs", "0"], "--runs"),
    (["bench", "survey", "--seed", "x"], "--seed"),
    (["bench", "campaign", "--runs", "0"], "--runs"),
    (["bench", "campaign", "--workers", "0"], "--workers"),
    (["bench", "faults", "--json"], "--json"),
    (["bench", "airframe", "--bogus"], "unrecognized"),
    (["bench", "link", "--bogus"], "unrecognized"),
    (["simulator", "--out", "x"], "--scenario"),
    (["simulator", "--scenario", "quick_line", "--out", "x", "--autopilot", "here"], "--autopilot"),
    (["simulator", "--scenario", "quick_line", "--out", "x", "--spin-us", "-1"], "--spin-us"),
    (["simulator", "--scenario", "quick_line", "--out", "x", "--watch-port", "70000"], "--watch-port"),
    (["flood", "--seconds", "1"], "--port"),
    (["flood", "--port", "0"], "--port"),
    (["flood", "--port", "14550", "--pid", "0"], "--pid"),
    (["fuzz", "--cases", "0"], "--cases"),
    (["fuzz", "--cases", "1", "--parser", "nonsense"], "nonsense"),
    (["mission", "show", "{missing}"], "absent.toml"),
    (["mission", "show", "{noise}"], "not a text file"),
    (["mission", "convert", "{noise}", "--out", "{missing}"], "not a text file"),
    (["mission", "erase", "{missing}"], "invalid choice"),
    (["log", "download"], "a log ID or --last"),
    (["log", "download", "3", "--last"], "a log ID or --last"),
    (["log", "download", "0"], "argument id"),
    (["log", "list", "--link", "udpout:nowhere"], "--link"),
    (["log", "download", "--last", "--out", "{noise}/x.bin"], "--out"),
    (["log", "dump", "{missing}"], "is not a file"),
    (["log", "dump", "{noise}", "--type"], "--type"),
    (["report", "{missing}"], "is not a file"),
    (["report", "{noise}", "--out", "{noise}"], "--out"),
    (["bench", "logging", "--json"], "--json"),
    (["bench", "logdownload", "--bogus"], "unrecognized"),
    (["config", "nope"], "invalid choice"),
    (["config", "init", "--out", "{existing}"], "--force"),
    (["check", "--only", "nope"], "invalid choice"),
]


@pytest.mark.parametrize("argv, says", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_a_bad_value_is_refused_in_one_line_with_exit_status_2(argv, says, files, taken_tcp, taken_udp, capsys):
    from sitl.runners.orchestrate import free_tcp_port, free_udp_port

    values = {
        **files,
        "taken_tcp": taken_tcp,
        "taken_udp": taken_udp,
        "free_udp": free_udp_port(),
        "free_tcp": free_tcp_port(),
    }
    argv = [a.format(**values) for a in argv]
    try:
        status = main(argv)
    except SystemExit as stop:  # argparse's refusal
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and says in err


def test_check_outside_a_source_checkout_says_what_it_needs_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))  # no ruff, mypy or pytest: a wheel's environment
    assert main(["check"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "source checkout" in err and "ruff" in err


def test_the_command_line_itself_prints_one_line_and_exits_2():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run(
        [sys.executable, "-m", "minave", "sitl", "--duration", "-5"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "minave sitl: error: argument --duration: -5 must be above 0 (see minave sitl --help)"
    ]


def _options(parser):
    """(sub-command, action) for every option of every sub-command, nested ones too."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                for prog, option in _options(sub):
                    yield f"{name} {prog}".strip(), option
        elif action.option_strings and action.help != argparse.SUPPRESS:
            yield "", action


def test_every_option_shows_its_default_or_says_what_its_absence_means():
    undocumented = []
    for prog, action in _options(build_parser()):
        if action.nargs == 0 or action.required:  # a switch, or an option that must be given
            continue
        if action.default is None and "default" not in (action.help or ""):
            undocumented.append(f"{prog} {action.option_strings[0]}")
    assert undocumented == []
    assert "(default: 8080)" in build_parser()._subparsers._group_actions[0].choices["view"].format_help()


def test_the_override_that_fly_help_shows_is_accepted_on_the_shipped_config():
    import shlex

    from minave_data import BOARD_CONFIG, data_path

    from autopilot.daemon import load_config

    fly = build_parser()._subparsers._group_actions[0].choices["fly"]
    option = next(a for a in fly._actions if "--set" in a.option_strings)
    example = shlex.split(option.help.split("e.g. ", 1)[1])
    args = fly.parse_args(example)
    cfg = load_config(data_path(BOARD_CONFIG), args.set)
    assert cfg.link.urls == ("udpout:127.0.0.1:14560",)


def _leaves(parser, prefix=()):
    """Every sub-command that runs something, as its words (``("bench", "loop")``)."""
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix
    for action in subs:
        for name, sub in action.choices.items():
            yield from _leaves(sub, (*prefix, name))


def test_every_sub_command_has_a_bad_value_case_above():
    tried = {tuple(argv[:2]) for argv, _ in BAD} | {tuple(argv[:1]) for argv, _ in BAD}
    untried = [" ".join(words) for words in _leaves(build_parser()) if words not in tried]
    assert not untried, f"add a bad-value case for: {untried}"
