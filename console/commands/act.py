"""`dishbot act SCENARIO ACTION...`: run scripted actions in the Drake world."""

from __future__ import annotations

import sys

HELP = "run scripted actions (e.g. WASH:cup3 LIFT:cup1) in a Drake scenario and report the outcomes"


def add_arguments(parser) -> None:
    from console.options import SEED, float_in

    NOISE_MM = float_in(0.0, 100.0, unit="mm")
    parser.add_argument("scenario", help="a built-in scenario name (see `dishbot scenes`) or a YAML file")
    parser.add_argument("actions", nargs="+", metavar="ACTION", help="LIFT:<object>, WASH:<object> or FINISH")
    parser.add_argument("--seed", type=SEED, default=None,
                        help="world seed, 0..4294967295 (default: the scenario's `seed`)")
    parser.add_argument("--noise-mm", type=NOISE_MM, default=0.0,
                        help=f"random error added to the target point, {NOISE_MM.range_text()} "
                             "(a uniformly random direction)")
    parser.add_argument("--meshcat", action="store_true", help="show the run in Meshcat (localhost)")
    parser.add_argument("--port", type=int, default=0, help="Meshcat port (0 = any free port)")
    parser.add_argument("--html", metavar="PATH", help="save the Meshcat recording as a standalone HTML file")
    parser.add_argument("--force", action="store_true", help="let --html replace an existing file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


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

    from scene.scenario import load_scenario

    from planning.safeio import check_output, dumps_json, write_atomic

    if args.html is not None:
        check_output(args.html, option="--html", force=args.force, inputs=[args.scenario])
    sc = load_scenario(args.scenario)
    seed = sc.seed if args.seed is None else args.seed
    actions = parse_actions(args.actions, {o.name for o in sc.objects})
    if args.html is not None and not args.meshcat:
        args.meshcat = True

    from scene.world import DrakeWorld

    meshcat = None
    if args.meshcat:
        from pydrake.geometry import Meshcat, MeshcatParams
        meshcat = Meshcat(MeshcatParams(host="localhost", port=args.port))
        print(f"dishbot act: Meshcat at {meshcat.web_url()}", file=sys.stderr)
    world = DrakeWorld(sc, seed=seed, meshcat=meshcat)
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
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
    if meshcat is not None:
        world.publish_recording()
        if args.html is not None:
            write_atomic(args.html, meshcat.StaticHtml(), what="the HTML file")
            print(f"dishbot act: wrote {args.html}", file=sys.stderr)
    if args.json:
        print(dumps_json({"scenario": sc.name, "seed": seed, "steps": steps, "objects": objects}, indent=2))
    else:
        print("objects:")
        for o in objects:
            p = o["position"]
            state = "" if o["upright"] or o["lying"] else ", fallen over"
            print(f"  {o['name']:<10} {o['location']:<10} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}){state}")
    if meshcat is not None and sys.stdin.isatty() and not args.html:
        input("dishbot act: press Enter to close Meshcat ")
    return 0
