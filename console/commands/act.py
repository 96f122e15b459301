"""`dishbot act SCENARIO ACTION...`: run scripted actions in the Drake world."""

from __future__ import annotations

import json

HELP = "run scripted actions (e.g. WASH:cup3 LIFT:cup1) in a Drake scenario and report the outcomes"


def add_arguments(parser) -> None:
    parser.add_argument("scenario", help="a built-in scenario name (see `dishbot scenes`) or a YAML file")
    parser.add_argument("actions", nargs="+", metavar="ACTION", help="LIFT:<object>, WASH:<object> or FINISH")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise-mm", type=float, default=0.0,
                        help="random error added to the target point (mm, a uniformly random direction)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--force", action="store_true", help="let --html replace an existing FILE")
    from console.meshcat_cli import add_meshcat_arguments

    add_meshcat_arguments(parser)


def parse_actions(texts: list[str], objects: set[str]) -> list[tuple[str, str | None]]:
    """'WASH:cup3' -> ('WASH', 'cup3'); 'FINISH' -> ('FINISH', None). Raises UsageError."""
    from planning.errors import UsageError

    out = []
    for t in texts:
        kind, _, target = t.partition(":")
        kind = kind.upper()
        if kind == "FINISH" and not target:
            out.append(("FINISH", None))
            continue
        if kind not in ("LIFT", "WASH") or not target:
            raise UsageError(f"action {t!r}: expected LIFT:<object>, WASH:<object> or FINISH")
        if target not in objects:
            raise UsageError(f"action {t!r}: no object {target!r} in the scenario "
                             f"(objects: {', '.join(sorted(objects))})")
        out.append((kind, target))
    return out


def run(args) -> int:
    import numpy as np

    from planning.errors import UsageError
    from scene.scenario import load_scenario

    from console import meshcat_cli

    if args.noise_mm < 0:
        raise UsageError(f"--noise-mm must be >= 0, got {args.noise_mm}")
    meshcat_cli.validate_meshcat(args, inputs=(args.scenario,))
    sc = load_scenario(args.scenario)
    actions = parse_actions(args.actions, {o.name for o in sc.objects})

    from scene.world import DrakeWorld

    meshcat = meshcat_cli.start(args, "act")
    world = DrakeWorld(sc, seed=args.seed, meshcat=meshcat)
    rng = np.random.default_rng(np.random.SeedSequence(args.seed).spawn(1)[0])
    steps = []
    for kind, target in actions:
        point = None
        if target is not None:
            # Until perception is wired in here: the centroid of the object's visible points
            # from the label and depth images (what perception's centroid approximates).
            point = world.object_centroid(target)
            if point is not None and args.noise_mm > 0:
                d = rng.normal(size=3)
                point = point + d / np.linalg.norm(d) * args.noise_mm / 1000
        if target is not None and point is None:
            steps.append({"action": f"{kind}:{target}", "ok": False, "reason": f"{target} is not in view",
                          "held": False, "sim_s": 0.0, "wall_s": 0.0, "target_point": None})
            continue
        out = world.execute(kind, point)
        steps.append({"action": kind if target is None else f"{kind}:{target}", "ok": out.ok,
                      "reason": out.reason, "held": out.held, "sim_s": round(out.sim_s, 3),
                      "wall_s": round(out.wall_s, 3),
                      "target_point": None if point is None else [round(float(v), 4) for v in point]})
        if not args.json:
            s = steps[-1]
            print(f"{s['action']:<16} {'ok    ' if s['ok'] else 'FAILED'} {s['reason']}  "
                  f"({s['sim_s']:.1f} s simulated, {s['wall_s']:.2f} s wall)")
    objects = [t.to_json() for t in world.ground_truth()]
    meshcat_cli.finish(meshcat, world, args, "act")
    if args.json:
        print(json.dumps({"scenario": sc.name, "seed": args.seed, "steps": steps, "objects": objects}, indent=2))
    else:
        print("objects:")
        for o in objects:
            p = o["position"]
            state = "" if o["upright"] or o["lying"] else ", fallen over"
            print(f"  {o['name']:<10} {o['location']:<10} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}){state}")
    meshcat_cli.linger(meshcat, args, "act")
    return 0
