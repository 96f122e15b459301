"""`dishbot calibrate`: estimate theta_G, theta_D, theta_C from trials in the Drake world.

The paper's section 4.2 ("Estimating initial parameters") done in simulation: generated,
randomised scenes with a target cup whose occlusion ratio (as perception measures it)
sweeps from 0 to high values; grasp trials (LIFT: did the hand hold it) and observation
trials with dirty and clean targets (did perception observe them right); a maximum-
likelihood fit of p(r) = clip(exp(theta_1 r + theta_2), 0, 1) per family with bootstrap
intervals. Writes params.json (usable as --params FILE), report.md, one figure per family,
runs.csv and results.json in --out; rerunning with the same --out resumes.
"""

from __future__ import annotations

import json
import shlex
import sys

HELP = "estimate the model's grasp and observation parameters from trials in the Drake world (--params file)"


def add_arguments(parser) -> None:
    from console.options import SEED, add_executor, int_in

    parser.add_argument("--trials", type=int_in(1, 100_000), default=200, metavar="N", help="trials per family (default: 200)")
    parser.add_argument("--families", default="grasp,dirty,clean", metavar="FAMILY,...",
                        help="trial families, comma-separated: grasp (theta_grasp), dirty (theta_dirty), "
                             "clean (theta_clean) (default: all three)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S",
                        help="seed of the trial scenes and worlds, 0..4294967295 (default: 0)")
    parser.add_argument("--out", default="calibration", metavar="DIR",
                        help="output folder: params.json, report.md, <family>.png, runs.csv, timings.csv, "
                             "results.json; rerunning with the same folder resumes (default: ./calibration)")
    add_executor(parser, workers_default="2")
    parser.add_argument("--noise", default="kinect", choices=("kinect", "none"),
                        help="the camera's sensor noise in the trial scenes (default: kinect)")
    parser.add_argument("--bootstrap", type=int_in(10, 1_000_000), default=1000, metavar="N", help="bootstrap resamples of the fit (default: 1000)")
    parser.add_argument("--log-every", type=int_in(1, 1_000_000), default=10, metavar="N",
                        help="without a terminal, a progress line every N trials (default: 10)")
    from console.options import add_perception

    add_perception(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def spec_from_args(args):
    from pathlib import Path

    from planning.errors import UsageError
    from planning.experiments.calibration import FAMILIES
    from planning.harness.executors import executor_from_args
    from planning.harness.spec import require_min
    from sessions.calibrate import CalibrationSpec

    require_min(args, trials=1, seed=0, bootstrap=10, log_every=1)
    families = list(dict.fromkeys(f.strip() for f in str(args.families).split(",")))
    for f in families:
        if f not in FAMILIES:
            raise UsageError(f"--families: unknown family {f!r} (choose from {', '.join(FAMILIES)})")
    executor = executor_from_args(args.executor, args.workers, args.scheduler, default_workers=2)
    command = "dishbot " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    from console.options import perception_record

    return CalibrationSpec(out=Path(args.out), trials=args.trials, families=families, seed=args.seed,
                           noise=args.noise, bootstrap=args.bootstrap, executor=executor,
                           log_every=args.log_every, command=command, perception_file=perception_record(args))


def run(args) -> int:
    from sessions.calibrate import format_result, run_spec

    spec = spec_from_args(args)
    result = run_spec(spec, progress=True)
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True, default=str))
    else:
        print(format_result(result))
    if result["errors"]:
        print(f"dishbot calibrate: {len(result['errors'])} trials stopped with an error; exit status 1",
              file=sys.stderr)
        return 1
    return 0
