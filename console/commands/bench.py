"""`dishbot bench planner|optimality|beliefs|loop|sim|perception|inheritance|grasps|tracking`: speed (and accuracy) numbers.

Each benchmark lives next to the code it measures and exposes
`run_bench(args) -> dict` (the JSON object) and `format_bench(result) -> str`.
"""

from __future__ import annotations

import importlib

HELP = ("measure speed and quality: planner step times, the planner's gap to the optimum on tiny "
        "worlds and on the beliefs the robot met, decision time in Drake episodes, simulation realtime factor, perception frame time, "
        "grasp success, tracking (id switches, phantoms, losses)")

TARGETS = {
    "planner": "planning.bench",
    "optimality": "planning.optimality",
    "beliefs": "planning.belief_bench",
    "loop": "sessions.loop_bench",
    "sim": "scene.bench",
    "perception": "scene.perception.bench",
    "inheritance": "scene.perception.inheritance_bench",
    "grasps": "scene.grasp_bench",
    "tracking": "sessions.tracking_bench",
}


PERCEPTION_TARGETS = ("perception", "tracking")   # the targets that take --perception FILE


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=sorted(TARGETS), help="what to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    from console.options import HORIZON, SEED, WIDTH, WORKERS, float_in, int_in

    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="random seed, 0..4294967295 (default: 0)")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--objects", metavar="COUNTS",
                        help="planner: object counts of the sweep, N,... (default 8,16,32; --quick 8,16)")
    parser.add_argument("--horizons", metavar="T,...",
                        help="planner: horizons of the sweep (default 2,3,4,5; --quick 2); "
                             "optimality: horizons (default 1,2,3,4)")
    parser.add_argument("--sweep", action="store_true",
                        help="planner: also the sweep over object counts and horizons (minutes)")
    parser.add_argument("--trials", type=int_in(1, 10_000), metavar="N",
                        help="grasps: seeded trials per case, 1..10000 (default 20; --quick 4)")
    parser.add_argument("--cases", metavar="CASE,...", type=_cases,
                        help="grasps: only these cases (default all: " + ", ".join(_grasp_cases()) + ")")
    parser.add_argument("--generated", type=int_in(1, 10_000), metavar="N",
                        help="perception, inheritance, tracking: the first N generated scenes (`dishbot scenes generate "
                             "--count N --seed S`; --seed is the generator's) under the Kinect model, each in the world of "
                             "its own seed, instead of the built-ins, 1..10000; tracking: one episode a scene, by object "
                             "count (--quick: 3 steps); beliefs --record: record the corpus from their Drake episodes "
                             "(default --corpus planning/corpora/generated-beliefs.json)")
    from console.options import add_perception

    add_perception(parser, only=", ".join(PERCEPTION_TARGETS))
    parser.add_argument("--noise", choices=("kinect", "none"),
                        help="perception, inheritance: the camera model for every scene (default: as each scenario says)")
    parser.add_argument("--seeds", type=int_in(1, 1000), metavar="N",
                        help="perception, inheritance: worlds of seeds --seed .. --seed+N-1 for every scene, 1..1000 "
                             "(default 1); optimality: planner seeds per world and horizon (default 4); loop: episodes "
                             "of seeds --seed .. --seed+N-1 a scene (default 3; --quick 1); tracking: the same (default 2; --quick 1)")
    parser.add_argument("--scenes", nargs="+", metavar="SCENE",
                        help="perception, inheritance: built-in scenario names or scenario YAML files (default: every built-in); "
                             "loop: the scenes of its episodes (default robot-1 robot-2 robot-3 robot-4); tracking: "
                             "the same (default clutter-10 robot-4 straws dirty-behind-clean boxed-in)")
    parser.add_argument("--worlds", type=int_in(1, 10_000), default=None, metavar="N",
                        help="optimality: tiny worlds from the generator, 1..10000 (default 30)")
    parser.add_argument("--workers", type=WORKERS, default=None, metavar="N",
                        help="optimality, beliefs: worker processes, 1..256 (default: optimality the machine's "
                             "cores, beliefs 1)")
    beliefs = parser.add_argument_group("beliefs (the planners on the beliefs the robot met, against the exact optimum)")
    beliefs.add_argument("--corpus", metavar="FILE", default=None,
                         help="the belief corpus (default: planning/corpora/drake-beliefs.json)")
    beliefs.add_argument("--planners", metavar="NAME,...", default=None,
                         help="planners to measure (default pomdp,pomdp-paper,heuristic); loop, tracking: the planner of "
                              "their episodes (default pomdp)")
    beliefs.add_argument("--limit", type=int_in(1, 100_000), metavar="N", default=None,
                         help="an evenly spread slice of N beliefs (default all; --quick 24)")
    beliefs.add_argument("--budget", type=float_in(0.1, 86_400), metavar="SECONDS", default=None,
                         help="the exact oracle's CPU time per belief (default 300); beliefs over it are counted")
    beliefs.add_argument("--horizon", type=HORIZON, metavar="T", default=None,
                         help="the look-ahead the planners and the oracle use (default 3); loop: the planner's "
                              "(default the planner's own)")
    beliefs.add_argument("--width", type=WIDTH, metavar="W", default=None,
                         help="beliefs: the pomdp planner's policy-graph width (default: its own, 8)")
    beliefs.add_argument("--brief", action="store_true",
                         help="with --json: the summary and every non-optimal plan, without the per-belief results")
    beliefs.add_argument("--record", action="store_true",
                         help="record the corpus anew from Drake episodes of the built-in scenes (hours; resumable "
                              "with the same --out; --generated N: of N generated scenes) and write it to --corpus")
    beliefs.add_argument("--runs", type=int_in(1, 100), metavar="N", default=None,
                         help="with --record: episodes per scene, theta set and planner (default 3); inheritance: "
                              "paired simulated episodes per world for the reward effect (default 0: none)")
    beliefs.add_argument("--out", metavar="DIR", default=None,
                         help="with --record: the run store's folder (default: corpus-run; with --generated: "
                              "corpus-run-generated)")


def _grasp_cases() -> tuple:
    from scene.grasp_bench import CASES
    return CASES


def _cases(text: str) -> list[str]:
    import argparse
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in _grasp_cases()]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown case {bad[0] if bad else text!r} (cases: {', '.join(_grasp_cases())})")
    return names


def run(args) -> int:
    from planning.errors import UsageError
    from planning.safeio import dumps_json

    if getattr(args, "perception", None) is not None:
        if args.target not in PERCEPTION_TARGETS:
            raise UsageError(f"--perception is for bench {' and '.join(PERCEPTION_TARGETS)}")
        from console.options import perception_record

        args.perception_file = perception_record(args)  # a bad file: one line, before any work
    if getattr(args, "record", False):
        if args.target != "beliefs":
            raise UsageError("--record is for bench beliefs")
        from sessions.belief_corpus import record_from_args

        result = record_from_args(args)
        print(dumps_json(result, indent=2, sort_keys=True) if args.json else
              f"{result['beliefs']} beliefs from {result['episodes']} episodes written to {result['corpus']}"
              + (f"; {len(result['errors'])} episodes failed (rerun with the same --out to retry)"
                 if result["errors"] else ""))
        return 0
    module = importlib.import_module(TARGETS[args.target])
    result = module.run_bench(args)
    if args.json:
        print(dumps_json(result, indent=2, sort_keys=True))
    else:
        print(module.format_bench(result))
    return 0
