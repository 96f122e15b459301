"""The command line's help and small promises: help texts and metavars, --seed explained on
every command that has it, `run` without --auto, `replay FILE --json` without a terminal."""

from __future__ import annotations

import json

import pytest

from console.cli import build_parser, main


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


def test_help_is_printed_as_written(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = capsys.readouterr().out
    assert "95% CI" in out and "%%" not in out
    from planning.pgi import DEFAULT_HORIZON, DEFAULT_PARTICLES, DEFAULT_WIDTH

    # one wording of the planner's options (console.options.add_planner_options), whose
    # defaults are written there without importing the planner: they must be the planner's
    for command, has_particles in (("plan", True), ("simulate", True), ("run", False), ("console", False)):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert f"horizon T (default: {DEFAULT_HORIZON})" in out, command
        assert f"width W (default: {DEFAULT_WIDTH})" in out, command
        assert (f"particles (default: {DEFAULT_PARTICLES})" in out) == has_particles, command


def all_parsers():
    for name, parser in subcommands().items():
        yield name, parser
        for action in parser._actions:  # subcommands of subcommands (experiment robot|simulated)
            choices = getattr(action, "choices", None)
            if isinstance(choices, dict):
                for sub_name, sub in choices.items():
                    yield f"{name} {sub_name}", sub


def test_every_seed_option_is_explained_with_one_metavar():
    for name, parser in all_parsers():
        for action in parser._actions:
            if "--seed" in action.option_strings:
                assert action.help and action.metavar == "S", name
            if "--horizon" in action.option_strings:
                assert action.metavar == "T" and action.option_strings == ["--horizon"], name
    assert "main" not in subcommands()  # `dishbot console` is the console's one name


def test_replay_json_needs_no_terminal(tmp_path, capsys):
    path = str(tmp_path / "s.mcap")
    assert main(["run", "worked-example", "--env", "simulated", "--planner", "heuristic",
                 "--record", path]) == 0
    capsys.readouterr()
    assert main(["replay", path, "--json"]) == 0  # implies --headless
    data = json.loads(capsys.readouterr().out)
    assert data["steps"] and data["complete"]
