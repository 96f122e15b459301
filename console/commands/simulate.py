"""`dishbot simulate WORLD --planner NAME`: the paper's simulated-dynamics environment (section 4.1)."""

from __future__ import annotations

import time

HELP = "run a planner in the paper's simulated dynamics and report the mean total reward with a bootstrap 95% CI"


def add_arguments(parser) -> None:
    from console.options import RUNS, SEED, STEPS, add_planner_options
    from planning.planner import planner_names

    parser.add_argument("world", metavar="WORLD", help="world-model JSON file or built-in name (e.g. eight-cups)")
    parser.add_argument("--runs", type=RUNS, default=100, metavar="N",
                        help=f"episodes, {RUNS.range_text()} (default: 100)")
    parser.add_argument("--steps", type=STEPS, default=10, metavar="N",
                        help=f"episode length, {STEPS.range_text()} (default: 10, as in the paper)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S",
                        help="random seed, 0..4294967295 (default: 0); run r uses the seeds derived from (S, r)")
    add_planner_options(parser, planner_choices=planner_names(), particles=True, workers=True)
    from console.options import add_params

    add_params(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    import sys
    from dataclasses import replace

    from console.options import params_record
    from planning import budget
    from planning.world import params_from_json
    from planning.planner import make_planner
    from planning.safeio import dumps_json
    from planning.harness import Progress
    from planning.seeds import run_seeds
    from planning.simulation import run_episode
    from planning.stats import bootstrap_ci
    from sessions.naming import load_world_model as load_world

    world = load_world(args.world)
    params_file = params_record(args)
    if params_file:
        world = replace(world, params=params_from_json(params_file["params"], source=args.params))
    planner = make_planner(args.planner, horizon=args.horizon, width=args.width, particles=args.particles,
                           workers=args.workers)
    if getattr(planner, "method", None) == "particles":  # the exact method's cost is small at T <= 4
        warning = budget.check(len(world.objects), min(planner.horizon, args.steps), planner.width,
                               planner.particles, what=f"{args.runs} runs", runs=args.runs,
                               steps=args.steps)
        if warning:
            print(f"dishbot simulate: warning: {warning}", file=sys.stderr)
    rewards, plan_s = [], []
    progress = Progress(args.runs, f"{args.planner} on {world.name}")
    t0 = time.perf_counter()
    for r in range(args.runs):
        env_seed, planner_seed = run_seeds(args.seed, r)
        res = run_episode(world, planner, env_seed, planner_seed, steps=args.steps)
        rewards.append(res.total_reward)
        plan_s.extend(res.plan_s)
        progress.advance()
    progress.close()
    mean, lo, hi = bootstrap_ci(rewards, seed=args.seed)
    out = {
        "world": world.name, "planner": args.planner, "runs": args.runs, "steps": args.steps, "seed": args.seed,
        "mean": mean, "ci_low": lo, "ci_high": hi, "rewards": rewards,
        "params_file": params_file,
        "plan_s_median": float(sorted(plan_s)[len(plan_s) // 2]) if plan_s else 0.0,
        "wall_s": time.perf_counter() - t0,
    }
    if args.json:
        print(dumps_json(out))
    else:
        print(f"{args.planner} on {world.name}: mean total reward {mean:.2f} "
              f"(95% CI {lo:.2f} .. {hi:.2f}) over {args.runs} runs of {args.steps} steps, seed {args.seed}; "
              f"median planning time {out['plan_s_median'] * 1000:.1f} ms/step")
        if params_file:
            print(f"model parameters from {params_file['path']} (sha256 {params_file['sha256'][:16]})")
    return 0
