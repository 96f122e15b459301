"""`dishbot experiment robot|simulated`: the paper's experiments.

Each experiment is a subcommand whose arguments are declared here and whose work lives in a
module imported only when it runs (`run_experiment(args) -> dict`, `format_result(dict) -> str`):

- `robot`: section 4.2 in the Drake world (sessions/experiment_robot.py);
- `simulated`: section 4.1 with the simulated dynamics (to be added beside it: declare its
  arguments in `_add_simulated` and its module in SUBCOMMANDS).
"""

from __future__ import annotations

import importlib
import json

HELP = "run the paper's experiments: robot (section 4.2, in the Drake world)"


def _add_robot(p) -> None:
    p.add_argument("--scenes", default="1,2,3,4",
                   help="robot-experiment scenes robot-N to run, comma-separated (default: 1,2,3,4)")
    p.add_argument("--runs", type=int, default=5, help="runs per scene and method (default: 5)")
    p.add_argument("--out", default="robot-experiment",
                   help="output folder: results.json, table.md, boxplot.png, sessions/ (default: ./robot-experiment)")
    p.add_argument("--workers", type=int, default=1,
                   help="episodes run in parallel, one process each (default: 1)")
    p.add_argument("--seed", type=int, default=0, help="experiment seed (default: 0)")
    p.add_argument("--steps", type=int, default=10, help="steps per episode (default: 10)")
    p.add_argument("--horizon", type=int, default=3, help="POMDP planning horizon (default: 3)")
    p.add_argument("--simple", default="heuristic", choices=("heuristic", "heuristic-history"),
                   help='the "Simple" method (default: heuristic, without grasp history)')
    p.add_argument("--json", action="store_true", help="print one JSON object")


# name -> (help, add_arguments, module)
SUBCOMMANDS: dict[str, tuple[str, object, str]] = {
    "robot": ("section 4.2: Simple vs POMDP (T=3) on the robot scenes, in the Drake world",
              _add_robot, "sessions.experiment_robot"),
}


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    for name, (help_text, add, module) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(_experiment_module=module)


def run(args) -> int:
    module = importlib.import_module(args._experiment_module)
    result = module.run_experiment(args)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
    else:
        print(module.format_result(result))
    return 0
