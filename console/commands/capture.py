"""`dishbot capture SCENARIO [-o FILE]` / `dishbot capture --all`: the world model of a
scenario's first frame, as perception builds it, for `dishbot plan` and `dishbot simulate`."""

from __future__ import annotations

HELP = "capture a scenario's world model from its first camera frame (--all: refresh planning/worlds/sim-*.json)"

SIM_CONFIGURATIONS = [f"sim-{i}" for i in range(1, 11)]


def add_arguments(parser) -> None:
    parser.add_argument("scenario", nargs="?", help="built-in scenario name or scenario YAML file")
    parser.add_argument("-o", "--output", metavar="FILE", help="write the world model here (default: stdout)")
    parser.add_argument("--all", action="store_true",
                        help="capture the ten simulation configurations sim-1..sim-10 into planning/worlds/")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="world and perception seed (default: 0)")
    parser.add_argument("--noise", choices=("none", "kinect"), default="none",
                        help="camera model (default none: the planning worlds come from exact images)")


def capture(scenario, seed: int = 0, noise: str = "none"):
    """(WorldModel, Perception warnings) of the scenario's first frame, in the nominal scene
    (scene.variation.MINIMAL: 1 mm and 2 degrees of pose jitter, nothing else varied) seen
    through the camera model `noise`."""
    from scene.perception import PerceptionParams, Tracker
    from scene.variation import MINIMAL
    from scene.world import DrakeWorld

    world = DrakeWorld(scenario.with_noise(noise).with_variation(MINIMAL), seed)
    tracker = Tracker(PerceptionParams(seed=seed), name=scenario.name)
    report = tracker.observe(world.render())
    return tracker.world_model(), report.warnings


def run(args) -> int:
    import json
    import sys
    from pathlib import Path

    from planning.errors import UsageError
    from planning.world import WORLDS_DIR, save_world
    from scene.scenario import builtin_names, load_scenario

    if args.all == bool(args.scenario):
        raise UsageError("give a SCENARIO or --all (not both)")
    if args.all:
        if args.output:
            raise UsageError("--all writes planning/worlds/sim-N.json; -o cannot be used with it")
        missing = [n for n in SIM_CONFIGURATIONS if n not in builtin_names()]
        if missing:
            raise UsageError(f"built-in scenarios missing: {', '.join(missing)} (expected scene/scenarios/sim-1.yaml .. sim-10.yaml)")
        for name in SIM_CONFIGURATIONS:
            model, warnings = capture(load_scenario(name), args.seed, args.noise)
            path = WORLDS_DIR / f"{name}.json"
            save_world(model, path)
            n = sum(o.on_table for o in model.objects)
            print(f"{name}: {n} objects -> {path}")
            for w in warnings:
                print(f"  warning: {w}", file=sys.stderr)
        return 0
    scenario = load_scenario(args.scenario)
    if args.output and not Path(args.output).parent.exists():
        raise UsageError(f"-o: directory {Path(args.output).parent} does not exist")
    model, warnings = capture(scenario, args.seed, args.noise)
    for w in warnings:
        print(f"dishbot capture: warning: {w}", file=sys.stderr)
    if args.output:
        save_world(model, args.output)
        print(f"{scenario.name}: {len(model.objects)} objects -> {args.output}")
    else:
        print(json.dumps(model.to_json(), indent=2))
    return 0
