"""`dishbot perceive SCENARIO`: what perception sees in a scenario's first frame."""

from __future__ import annotations

HELP = "perceive a scenario's first camera frame: objects, occlusion ratios, occluders, dirt observations"


def add_arguments(parser) -> None:
    from console.options import SEED

    parser.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or scenario YAML file")
    parser.add_argument("--png", metavar="FILE", help="write the annotated camera image (PNG) here")
    parser.add_argument("--force", action="store_true", help="let --png replace an existing file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seed", type=SEED, default=None, metavar="S",
                        help="world and perception seed, 0..4294967295 (default: the scenario's `seed`)")
    parser.add_argument("--noise", choices=("kinect", "none"), default=None,
                        help="camera model (default: the scenario's camera.noise, kinect unless it says none)")
    from console.options import add_perception

    add_perception(parser)


def run(args) -> int:
    from console.options import perception_record
    from planning.safeio import check_output, dumps_json, write_atomic
    from scene.perception import Tracker, draw, to_png
    from scene.perception.params_file import perception_params
    from scene.scenario import load_scenario
    from scene.world import DrakeWorld

    if args.png is not None:
        check_output(args.png, option="--png", force=args.force, inputs=[args.scenario, args.perception])
    perception_file = perception_record(args)
    scenario = load_scenario(args.scenario)
    if args.noise:
        scenario = scenario.with_noise(args.noise)
    seed = scenario.seed if args.seed is None else args.seed
    world = DrakeWorld(scenario, seed)
    frame = world.render()
    tracker = Tracker(perception_params(perception_file, seed=seed), name=scenario.name)
    report = tracker.observe(frame)
    p = report.perception
    model = tracker.world_model()
    if args.png is not None:
        write_atomic(args.png, to_png(draw(frame, p, report.ids)), what="the image")
    from sessions.drake_env import track_truth
    from sessions.naming import label

    names = {k: v for k, v in track_truth(tracker, world.ground_truth()).items() if v}
    # a segment the tracker judged a piece of another object has no id of its own: it is named
    # by the object it is a piece of (`TrackReport.pieces`)
    shown = [oid if oid is not None else f"piece of {report.pieces.get(i, 'an object')}"
             for i, oid in enumerate(report.ids)]
    objects = []
    for o, oid, shown_id in zip(p.objects, report.ids, shown):
        objects.append({
            "id": oid,
            "shown": shown_id,
            "name": names.get(oid),  # the simulator's name of it (for people, not the robot)
            "centroid": [round(float(c), 4) for c in o.centroid],
            "pixels": o.pixels,
            "perimeter": o.perimeter,
            "occluders": {shown[a]: tou for a, tou in sorted(o.occluders.items())},
            "ratio": round(o.ratio, 4),
            "green_pixels": o.green_pixels,
            "observed": o.observed,
        })
    objects.sort(key=lambda d: (d["id"] is None, len(d["shown"]), d["shown"]))
    if args.json:
        print(dumps_json({"scenario": scenario.name, "seed": seed, "objects": objects,
                          "warnings": p.warnings, "timings_s": {k: round(v, 5) for k, v in p.timings.items()},
                          "world_model": model.to_json(),
                          **({"perception_file": perception_file} if perception_file else {})}, indent=2))
        return 0
    print(f"{scenario.name}: {len(objects)} objects (perceived in {p.timings.get('total', 0) * 1000:.0f} ms, "
          f"the first frame of a process: includes one-time set-up)")
    print(f"  {'id':<14} {'centroid (m)':<24} {'pixels':>6} {'TOT':>5} {'ratio':>6} {'green':>6} {'seen':<6} occluders (TOU)")
    for d in objects:
        cen = "(" + ", ".join(f"{c:.3f}" for c in d["centroid"]) + ")"
        occ = ", ".join(f"{a} {n}" for a, n in d["occluders"].items()) or "-"
        print(f"  {label(d['id'], names) if d['id'] else d['shown']:<14} {cen:<24} {d['pixels']:>6} {d['perimeter']:>5} {d['ratio']:>6.2f} "
              f"{d['green_pixels']:>6} {d['observed']:<6} {occ}")
    if perception_file:
        from console.commands.run import perception_line

        print(f"  {perception_line(perception_file)}")
    for w in p.warnings:
        print(f"  warning: {w}")
    if args.png is not None:
        print(f"  image: {args.png}")
    return 0
