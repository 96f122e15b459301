"""`dishbot experiment robot|simulated`: the paper's experiments.

Each experiment is a subcommand whose arguments are declared here and whose work lives in a
module imported only when it runs (`run_experiment(args) -> dict`, `format_result(dict) -> str`):

- `robot`: section 4.2 in the Drake world (sessions/experiment_robot.py);
- `simulated`: section 4.1 with the simulated dynamics (planning/experiments/simulated.py).

Both run on the experiment harness (planning/harness): a local process pool or a Dask
cluster, resumable from their CSV; `dishbot calibrate` is the third user.
"""

from __future__ import annotations

import importlib
import sys

from console.options import HORIZON, PARTICLES, RUNS, SEED, STEPS, WIDTH, int_in

SIMULATIONS = int_in(1, 10_000_000)

HELP = ("run the paper's experiments: robot (section 4.2, in the Drake world), "
        "simulated (section 4.1, the simulated dynamics)")


def _add_robot(p) -> None:
    from console.options import PARAMS_HELP, add_executor

    p.add_argument("--scenes", nargs="+", default=["1,2,3,4"], metavar="SCENE",
                   help="the robot-experiment scenes robot-N to run, by their numbers N "
                        "(`--scenes 1 3` or `--scenes 1,3`; default: 1 2 3 4)")
    p.add_argument("--runs", type=RUNS, default=20, metavar="N", help="runs per scene, method and theta set (default: 20)")
    p.add_argument("--out", default="robot-experiment", metavar="DIR",
                   help="output folder: runs.csv, timings.csv, results.json, table.md, boxplot.png, sessions/; "
                        "rerunning with the same folder resumes (default: ./robot-experiment)")
    add_executor(p, workers_default="2")
    p.add_argument("--seed", type=SEED, default=0, metavar="S", help="experiment seed, 0..4294967295 (default: 0)")
    p.add_argument("--steps", type=STEPS, default=10, metavar="N", help="steps per episode (default: 10)")
    p.add_argument("--horizon", type=HORIZON, default=3, metavar="T", help="POMDP planning horizon (default: 3)")
    p.add_argument("--simple", default="heuristic", choices=("heuristic", "heuristic-history"),
                   help='the "Simple" method (default: heuristic, without grasp history)')
    p.add_argument("--params", metavar="FILE", action="append", default=None,
                   help=PARAMS_HELP.replace("; recorded with its sha256 (default: the paper's values)", "")
                   + "; repeat it to compare theta sets on the same runs; `paper` is the paper's values "
                     "(default: paper)")
    from console.options import add_perception

    add_perception(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_simulated(p) -> None:
    from console.options import add_executor, add_params

    p.add_argument("--configs", default="all", metavar="CONFIG,...",
                   help="configurations: 'all' (sim-1..sim-10 in planning/worlds/) or a comma-separated list of "
                        "numbers N (sim-N), world-model files or built-in names (default: all)")
    p.add_argument("--runs", type=RUNS, default=100, metavar="N", help="runs per configuration and method (default: 100)")
    p.add_argument("--horizons", default="2,3,4,5", metavar="T,...", help="planning horizons of pomdp and pomcp (default: 2,3,4,5)")
    p.add_argument("--width", type=WIDTH, default=3, metavar="W", help="policy-graph width (default: 3)")
    p.add_argument("--particles", type=PARTICLES, default=None, metavar="N", help="pomdp particles (default: the planner's)")
    p.add_argument("--methods", default=",".join(_simulated_methods()), metavar="METHOD,...",
                   help=f"methods, comma-separated (default: {','.join(_simulated_methods())})")
    p.add_argument("--reward-scenarios", action="store_true",
                   help="also the reward scenarios: clean WASH -5/-10 x LIFT/failed grasp -0.25/-0.5/-1.0, "
                        "heuristic vs POMDP T=3")
    p.add_argument("--history-study", action="store_true",
                   help="also the 2000-run comparison of the two heuristics on the configuration with dirty cups "
                        "in front")
    p.add_argument("--history-config", default="3", metavar="CONFIG", help="configuration of the history study (default: 3, sim-3)")
    p.add_argument("--history-runs", type=RUNS, default=2000, metavar="N", help="runs of the history study (default: 2000)")
    p.add_argument("--pomcp-simulations", type=SIMULATIONS, default=None, metavar="N",
                   help="POMCP simulations per step (default: calibrated to the POMDP's median planning time)")
    p.add_argument("--steps", type=STEPS, default=10, metavar="N", help="steps per run (default: 10)")
    p.add_argument("--seed", type=SEED, default=0, metavar="S", help="experiment seed, 0..4294967295 (default: 0)")
    add_executor(p, workers_default="the number of cores")
    add_params(p)
    p.add_argument("--out", default="simulated-experiment", metavar="DIR",
                   help="output folder: runs.csv, timings.csv, results.md, results.json, *.png; rerunning with "
                        "the same folder resumes (default: ./simulated-experiment)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _simulated_methods() -> list[str]:
    from planning.experiments.simulated_spec import METHODS

    return list(METHODS)


# name -> (help, add_arguments, module)
SUBCOMMANDS: dict[str, tuple[str, object, str]] = {
    "robot": ("section 4.2: Simple vs POMDP (T=3) on the robot scenes, in the Drake world",
              _add_robot, "sessions.experiment_robot"),
    "simulated": ("section 4.1: heuristics vs POMDP (and POMCP) in the simulated dynamics, "
                  "locally or on a Dask cluster", _add_simulated, "planning.experiments.simulated"),
}


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)
    for name, (help_text, add, module) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(_experiment_module=module)


def run(args) -> int:
    from planning.safeio import dumps_json

    if isinstance(getattr(args, "scenes", None), list):  # `--scenes 1 3` and `--scenes 1,3` alike
        args.scenes = ",".join(args.scenes)
    module = importlib.import_module(args._experiment_module)
    result = module.run_experiment(args)
    if args.json:
        print(dumps_json(result, indent=2, sort_keys=True))
    else:
        print(module.format_result(result))
    failed = result.get("failed_runs") or []
    if failed:
        print(f"dishbot experiment: {len(failed)} runs stopped with an error (see the table); "
              "exit status 1", file=sys.stderr)
        return 1
    return 0
