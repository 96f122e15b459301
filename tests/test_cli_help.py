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
    from planning.pomdp_planner import (DEFAULT_HORIZON, DEFAULT_PARTICLES, EXACT_MAX_HORIZON, EXACT_WIDTH,
                                        PARTICLE_WIDTH)

    # one wording of the planner's options (console.options.add_planner_options), whose
    # defaults are written there without importing the planner: they must be the planner's
    for command in ("plan", "simulate", "run", "console"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert f"horizon T (default: {DEFAULT_HORIZON})" in out, command
        assert f"exact belief up to T = {EXACT_MAX_HORIZON}" in out, command
        assert f"width W (default: {EXACT_WIDTH} on the exact belief, {PARTICLE_WIDTH} with particles)" in out, command
        assert f"particles (default: {DEFAULT_PARTICLES})" in out, command
        assert "threads for the particle planners' compiled inner loop, 1..256 (default: 1," in out, command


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


def _parsers_below(parser, prefix="dishbot"):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield f"{prefix} {name}", sub
                yield from _parsers_below(sub, f"{prefix} {name}")


def test_one_metavar_per_option_across_every_subcommand():
    """`--width W` everywhere, never `--width WIDTH` in one command and `W` in another; every
    option that takes a value names it (no metavar made up from the option's own name), and
    choices are listed in one order."""
    import argparse
    from collections import defaultdict

    shown = defaultdict(set)   # option -> {(metavar or choices, command)}
    for command, parser in _parsers_below(build_parser()):
        for action in parser._actions:
            if action.nargs == 0 or isinstance(action, (argparse._SubParsersAction, argparse._HelpAction)):
                continue
            key = action.option_strings[-1] if action.option_strings else f"<{action.dest}>"
            if action.metavar is None and action.choices is None:
                raise AssertionError(f"{command} {key}: no metavar (argparse would show "
                                     f"{action.dest.upper()!r})")
            shown[key].add((action.metavar or tuple(action.choices), command))
    assert len(shown) > 40
    differ = {k: sorted(v) for k, v in shown.items() if len({m for m, _ in v}) > 1}
    assert not differ, differ
    assert {m for m, _ in shown["--width"]} == {"W"} and {m for m, _ in shown["--steps"]} == {"N"}
    assert {m for m, _ in shown["--runs"]} == {"N"} and {m for m, _ in shown["<scenario>"]} == {"SCENARIO"}


def test_experiment_robot_scenes_take_numbers_either_way():
    parser = build_parser()
    for argv in (["experiment", "robot", "--scenes", "1", "3"], ["experiment", "robot", "--scenes", "1,3"]):
        args = parser.parse_args(argv)
        from sessions.experiment_robot import parse_scenes

        assert parse_scenes(",".join(args.scenes)) == [1, 3]


@pytest.mark.parametrize("argv, command", [
    (["plan", "eight-cups", "--widht", "3"], "dishbot plan"),
    (["simulate", "eight-cups", "--runs", "x"], "dishbot simulate"),
    (["experiment", "robot", "--bogus"], "dishbot experiment robot"),
])
def test_an_option_error_points_to_the_subcommands_help(argv, command, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.rstrip().endswith(f"(see {command} --help)"), err
