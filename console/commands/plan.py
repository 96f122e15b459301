"""`dishbot plan WORLD`: the POMDP planner's next action and its policy graph for a world model.

WORLD is a world-model file or a built-in name (`planning.world.builtin_names()`). The
default output is the next action, its value and the policy graph as text; `--json` prints
one JSON object (`world`, `action`, `value`, `value_se`, `plan_s`, `horizon`, `width`,
`particles`, `seed`, `graph` = `PolicyGraph.to_json()`); `--dot FILE` also writes the
graph as Graphviz dot.
"""

from __future__ import annotations

import json
import sys

HELP = "the POMDP planner's next action and policy graph for a world model (a file or a built-in name)"


def add_arguments(parser) -> None:
    parser.add_argument("world", metavar="WORLD", help="world-model JSON file or built-in name")
    # (the defaults are planning.pgi's; not imported here, so that building the parser stays
    # light - tests/test_cli_help.py checks that these say the same)
    parser.add_argument("--horizon", type=int, default=None, metavar="T",
                        help="planning horizon T (default: 3)")
    parser.add_argument("--width", type=int, default=None, metavar="W",
                        help="policy-graph width W (default: 3)")
    parser.add_argument("--particles", type=int, default=None, metavar="N",
                        help="particles (default: 200)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default: 0)")
    parser.add_argument("--dot", metavar="FILE", default=None, help="write the policy graph as Graphviz dot to FILE")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    from planning.errors import InputError, UsageError
    from planning.pgi import DEFAULT_HORIZON, DEFAULT_PARTICLES, DEFAULT_WIDTH, PolicyGraphPlanner
    from sessions.naming import load_world_model as load_world

    horizon = DEFAULT_HORIZON if args.horizon is None else args.horizon
    width = DEFAULT_WIDTH if args.width is None else args.width
    particles = DEFAULT_PARTICLES if args.particles is None else args.particles
    for name, value, top in (("--horizon", horizon, 10), ("--width", width, 64), ("--particles", particles, 1_000_000)):
        if not 1 <= value <= top:
            raise UsageError(f"{name} must be between 1 and {top}, got {value}")
    world = load_world(args.world)
    planner = PolicyGraphPlanner(horizon=horizon, width=width, particles=particles, seed=args.seed)
    planner.reset(world, args.seed)
    decision = planner.choose()
    graph = decision.graph
    if args.dot:
        try:
            with open(args.dot, "w") as fh:
                fh.write(graph.to_dot(name=world.name))
        except OSError as exc:
            raise InputError(args.dot, None, f"cannot write the dot file: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps({
            "world": world.name, "action": str(decision.action), "value": decision.value,
            "value_se": graph.value_se, "plan_s": decision.plan_s,
            "horizon": graph.horizon, "width": graph.width, "particles": particles, "seed": args.seed,
            "rounds": decision.info.get("rounds"),
            "graph": graph.to_json(),
        }))
        return 0
    out = sys.stdout
    out.write(f"world {world.name}: {len(world.objects)} objects, step {world.step} of {world.episode_steps}\n")
    out.write(f"next action  {decision.action}   value {decision.value:+.3f} (± {graph.value_se:.3f})"
              f"   planned in {decision.plan_s:.3f} s ({decision.info.get('rounds')} rounds)\n\n")
    out.write(graph.render_text())
    if args.dot:
        out.write(f"\npolicy graph written to {args.dot}\n")
    return 0
