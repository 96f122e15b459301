"""`dishbot plan WORLD`: the POMDP planner's next action and its policy graph for a world model.

WORLD is a world-model file or a built-in name (`planning.world.builtin_names()`). The
default output is the next action, its value and the policy graph as text; `--json` prints
one JSON object (`world`, `action`, `value`, `value_se`, `plan_s`, `horizon`, `width`,
`method` (exact or particles), `particles` (null for the exact method), `seed`, `graph` =
`PolicyGraph.to_json()`); `--dot FILE` also writes the graph as Graphviz dot.
"""

from __future__ import annotations

import sys

HELP = "the POMDP planner's next action and policy graph for a world model (a file or a built-in name)"


def add_arguments(parser) -> None:
    from console.options import SEED, add_planner_options

    parser.add_argument("world", metavar="WORLD", help="world-model JSON file or built-in name")
    add_planner_options(parser, planner=False, particles=True, workers=True)
    parser.add_argument("--seed", type=SEED, default=0, metavar="S", help="random seed, 0..4294967295 (default: 0)")
    parser.add_argument("--dot", metavar="FILE", default=None, help="write the policy graph as Graphviz dot to FILE")
    parser.add_argument("--force", action="store_true", help="let --dot replace an existing FILE")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from planning import budget
    from planning.planner import make_planner
    from planning.pomdp_planner import DEFAULT_HORIZON, DEFAULT_PARTICLES
    from planning.safeio import check_output, dumps_json, write_atomic
    from sessions.naming import load_world_model as load_world

    horizon = DEFAULT_HORIZON if args.horizon is None else args.horizon
    particles = DEFAULT_PARTICLES if args.particles is None else args.particles
    if args.dot is not None:
        check_output(args.dot, option="--dot", force=args.force, inputs=[args.world])
    world = load_world(args.world)
    planner = make_planner("pomdp", horizon=horizon, width=args.width, particles=particles, seed=args.seed,
                           workers=args.workers)
    width = planner.width
    method = getattr(planner, "method", "particles")
    if method == "particles":
        warning = budget.check(len(world.objects), min(horizon, world.steps_left or 1), width, particles,
                               what="planning")
        if warning:
            print(f"dishbot plan: warning: {warning}", file=sys.stderr)
    planner.reset(world, args.seed)
    decision = planner.choose()
    graph = decision.graph
    if args.dot is not None:
        write_atomic(args.dot, graph.to_dot(name=world.name), what="the dot file")
    if args.json:
        print(dumps_json({
            "world": world.name, "action": str(decision.action), "value": decision.value,
            "value_se": graph.value_se, "plan_s": decision.plan_s,
            "horizon": graph.horizon, "width": graph.width, "method": method,
            "particles": particles if method == "particles" else None, "seed": args.seed,
            "rounds": decision.info.get("rounds"),
            "graph": graph.to_json(),
        }))
        return 0
    out = sys.stdout
    out.write(f"world {world.name}: {len(world.objects)} objects, step {world.step} of {world.episode_steps}\n")
    exactly = " (exact)" if method == "exact" else f" (± {graph.value_se:.3f})"
    out.write(f"next action  {decision.action}   value {decision.value:+.3f}{exactly}"
              f"   planned in {decision.plan_s:.3f} s ({decision.info.get('rounds')} rounds, {method})\n\n")
    out.write(graph.render_text())
    if args.dot is not None:
        out.write(f"\npolicy graph written to {args.dot}\n")
    return 0
