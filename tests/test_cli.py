"""The command line: every command's help works, and `python -m console` is the same CLI."""

import subprocess
import sys
from pathlib import Path

import pytest

from console.cli import COMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name, _ in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", [n for n, _ in COMMANDS])
def test_each_command_has_help(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    assert "usage: dishbot" in capsys.readouterr().out


def test_every_listed_command_exists():
    parser = build_parser()
    choices = next(a for a in parser._actions if a.dest == "command").choices
    assert set(choices) == {n for n, _ in COMMANDS}


def test_python_dash_m_console_runs_plan():
    proc = subprocess.run([sys.executable, "-m", "console", "plan", "single-cup", "--json"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert '"action"' in proc.stdout


def test_run_sh_keeps_relative_paths_relative_to_where_it_was_started(tmp_path):
    """`./run.sh ... --record run.mcap` writes run.mcap where the user is, not in the checkout,
    and a relative input file is read from there too."""
    import json

    from planning.world import load_world

    (tmp_path / "w.json").write_text(json.dumps(load_world("worked-example").to_json()))
    proc = subprocess.run(["bash", str(ROOT / "run.sh"), "run", "w.json", "--env", "simulated",
                           "--planner", "heuristic", "--record", "rel.mcap"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "rel.mcap").is_file()
    assert not (ROOT / "rel.mcap").exists()
