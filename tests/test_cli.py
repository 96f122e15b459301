"""The command line: every command's help works, and `python -m console` is the same CLI."""

import copy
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


def _defaults_of(parser) -> list:
    """Every action's default and every set_defaults of `parser` and its subcommands' parsers."""
    import argparse

    out = [sorted((k, repr(v)) for k, v in parser._defaults.items())]
    for a in parser._actions:
        out.append((a.dest, repr(a.default)))
        if isinstance(a, argparse._SubParsersAction):
            out += [(name, _defaults_of(p)) for name, p in a.choices.items()]
    return out


def test_main_calls_in_one_process_do_not_leak_into_each_other(monkeypatch):
    """main() builds its parser once per process and parses every later call with it
    (console/cli.py, _shared_parser): each call must still see only its own command line -
    no option of an earlier call, no default list an earlier command changed in place - and
    the parser must be left as built."""
    import argparse

    from console import cli

    parser = cli._shared_parser()
    assert cli._shared_parser() is parser
    fresh_defaults = _defaults_of(build_parser())
    assert _defaults_of(parser) == fresh_defaults
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    seen = []

    def record(args):
        seen.append(copy.deepcopy({k: v for k, v in vars(args).items() if k != "_run"}))
        for value in vars(args).values():  # a command that changes its arguments in place
            if isinstance(value, list):
                value.append("changed")
        args.horizon = 99
        return 0

    for name in ("plan", "experiment"):
        monkeypatch.setitem(subs[name]._defaults, "_run", record)

    def expected(argv):
        args = vars(build_parser().parse_args(argv))
        args.pop("_run")
        return {**args, "argv": argv}

    calls = [
        ["experiment", "robot", "--scenes", "2", "3", "--runs", "3", "--params", "a.json", "--params", "b.json",
         "--horizon", "2", "--json"],
        ["experiment", "robot"],                       # the default --scenes list, unchanged
        ["experiment", "robot"],
        ["experiment", "simulated", "--width", "5"],   # nothing of robot's options
        ["plan", "single-cup", "--horizon", "2", "--width", "4", "--json"],
        ["plan", "eight-cups"],                        # horizon, width and --json back to their defaults
    ]
    for argv in calls:
        assert main(list(argv)) == 0
    assert seen == [expected(argv) for argv in calls]
    assert seen[1]["scenes"] == ["1,2,3,4"] and "scenes" not in seen[3] and seen[5]["horizon"] is None
    monkeypatch.undo()
    assert _defaults_of(parser) == fresh_defaults
