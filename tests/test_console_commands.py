"""`dishbot console` / `dishbot main`: bad input is one clear line and exit status 2."""

from __future__ import annotations

import pytest

from console.cli import main


@pytest.mark.parametrize("argv, expected", [
    (["console", "no-such-scene", "--env", "simulated", "--planner", "heuristic"],
     "no-such-scene: no such file or built-in world"),
    (["console", "no-such-scene", "--env", "drake"], "no built-in scenario or file 'no-such-scene'"),
    (["console", "--env", "simulated", "--meshcat"], "--meshcat needs the Drake environment"),
    (["console", "--env", "simulated", "--planner", "heuristic", "--record", "/no/such/dir/s.mcap"],
     "--record /no/such/dir/s.mcap: the folder /no/such/dir does not exist"),
    (["console", "--env", "simulated", "--planner", "nope"], "unknown planner 'nope'"),
    (["console", "--env", "simulated", "--horizon", "0"], "--horizon must be 1 or more"),
    (["console", "--env", "simulated", "--planner", "heuristic"], "needs an interactive terminal"),
])
def test_bad_input_is_one_clear_line(argv, expected, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0] and err[0].startswith(f"dishbot {argv[0]}: error: ")


def test_record_path_that_is_a_directory(tmp_path, capsys):
    assert main(["console", "--env", "simulated", "--planner", "heuristic",
                 "--record", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
