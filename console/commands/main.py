"""`dishbot main`: the main job - the operator console on the built-in default scene.

The scene is `dirty-behind-clean` (a clean cup in plain view hiding a second cup). It runs
in the Drake world when this installation has the Drake environment, otherwise on the
world model of the same name with the paper's simulated dynamics; the log's first line
says which.
"""

from __future__ import annotations

from console.commands import console as _console

HELP = "the main job: the operator console on the built-in default scene (dirty-behind-clean)"


def add_arguments(parser) -> None:
    _console.add_arguments(parser)


def run(args) -> int:
    return _console.run(args)
