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
