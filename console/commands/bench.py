"""`dishbot bench planner|sim|perception`: speed (and accuracy) numbers.

Each benchmark lives next to the code it measures and exposes
`run_bench(args) -> dict` (the JSON object) and `format_bench(result) -> str`.
"""

from __future__ import annotations

import importlib
import json

HELP = "measure speed: planner step times, simulation realtime factor, perception frame time"

TARGETS = {
    "planner": "planning.bench",
    "sim": "scene.bench",
    "perception": "scene.perception.bench",
}


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=sorted(TARGETS), help="what to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default: 0)")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--objects", metavar="N,N,...",
                        help="planner: object counts of the sweep (default 8,16,32; --quick 8,16)")
    parser.add_argument("--horizons", metavar="T,T,...",
                        help="planner: horizons of the sweep (default 2,3,4,5; --quick 2)")
    parser.add_argument("--noise", choices=("kinect", "none"),
                        help="perception: the camera model for every scene (default: as each scenario says)")
    parser.add_argument("--seeds", type=int, metavar="N",
                        help="perception: worlds of seeds --seed .. --seed+N-1 for every scene (default 1)")
    parser.add_argument("--scenes", nargs="+", metavar="NAME|FILE",
                        help="perception: built-in scenario names or scenario YAML files (default: every built-in)")


def run(args) -> int:
    module = importlib.import_module(TARGETS[args.target])
    result = module.run_bench(args)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
    else:
        print(module.format_bench(result))
    return 0
