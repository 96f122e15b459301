"""`dishbot simulate WORLD --planner NAME`: the paper's simulated-dynamics environment (section 4.1)."""

from __future__ import annotations

import json
import time

HELP = "run a planner in the paper's simulated dynamics and report the mean total reward with a bootstrap 95% CI"


def add_arguments(parser) -> None:
    from planning.planner import planner_names

    parser.add_argument("world", metavar="WORLD", help="world-model JSON file or built-in name (e.g. eight-cups)")
    parser.add_argument("--planner", default="pomdp", choices=planner_names(), metavar="NAME",
                        help="pomdp (default), heuristic, heuristic-history or pomcp")
    parser.add_argument("--runs", type=int, default=100, metavar="N", help="episodes (default: 100)")
    parser.add_argument("--steps", type=int, default=10, metavar="N", help="episode length (default: 10, as in the paper)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="random seed (default: 0); run r uses the seeds derived from (S, r)")
    parser.add_argument("--horizon", type=int, default=None, metavar="T",
                        help="planning horizon T of pomdp/pomcp (default: the planner's, 3)")
    parser.add_argument("--width", type=int, default=None, metavar="W",
                        help="policy-graph width W of pomdp (default: the planner's, 3)")
    parser.add_argument("--particles", type=int, default=None, metavar="N",
                        help="particles of pomdp (default: the planner's, 200)")
    from console.options import add_params

    add_params(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from dataclasses import replace

    from console.options import params_record
    from planning.errors import UsageError
    from planning.world import params_from_json
    from planning.planner import make_planner
    from planning.simulation import Progress, run_episode, run_seeds
    from planning.stats import bootstrap_ci
    from sessions.naming import load_world_model as load_world

    if args.runs < 1 or args.steps < 1:
        raise UsageError("--runs and --steps must be at least 1")
    world = load_world(args.world)
    params_file = params_record(args)
    if params_file:
        world = replace(world, params=params_from_json(params_file["params"], source=args.params))
    planner = make_planner(args.planner, horizon=args.horizon, width=args.width, particles=args.particles)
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
        print(json.dumps(out))
    else:
        print(f"{args.planner} on {world.name}: mean total reward {mean:.2f} "
              f"(95% CI {lo:.2f} .. {hi:.2f}) over {args.runs} runs of {args.steps} steps, seed {args.seed}; "
              f"median planning time {out['plan_s_median'] * 1000:.1f} ms/step")
        if params_file:
            print(f"model parameters from {params_file['path']} (sha256 {params_file['sha256'][:16]})")
    return 0
