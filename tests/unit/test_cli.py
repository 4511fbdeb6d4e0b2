"""The minave command's small paths: missions from the CLI and clear errors."""

import pytest

from minave.cli import main

WPL = (
    "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t19.51\t-99.13\t0\t1\n"
    "1\t0\t3\t16\t0\t0\t0\t0\t19.516\t-99.13\t100\t1\n2\t0\t3\t17\t0\t0\t0\t0\t19.516\t-99.124\t100\t1\n"
)


def test_mission_show_and_convert_round_trip(tmp_path, capsys):
    src, out = tmp_path / "m.txt", tmp_path / "out.txt"
    src.write_text(WPL)
    assert main(["mission", "show", str(src)]) == 0
    assert "LOITER_UNLIM" in capsys.readouterr().out
    assert main(["mission", "convert", str(src), "--out", str(out)]) == 0
    assert main(["mission", "show", str(out)]) == 0


def test_missing_or_bad_inputs_exit_2_with_a_reason(tmp_path, capsys):
    assert main(["mission", "show", str(tmp_path / "none.txt")]) == 2
    assert main(["mission", "convert", str(tmp_path / "none.txt")]) == 2
    with pytest.raises(SystemExit) as refused:  # at argument parsing
        main(["sitl", "--scenario", "no_such_scenario"])
    assert refused.value.code == 2
    assert main(["fuzz", "--cases", "1", "--parser", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario" in err and "nonsense" in err
