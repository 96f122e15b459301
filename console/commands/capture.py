"""`dishbot capture SCENARIO [-o FILE]` / `dishbot capture --all`: the world model of a
scenario's first frame, as perception builds it, for `dishbot plan` and `dishbot simulate`."""

from __future__ import annotations

HELP = "capture a scenario's world model from its first camera frame (--all: refresh planning/worlds/sim-*.json)"

SIM_CONFIGURATIONS = [f"sim-{i}" for i in range(1, 11)]


def add_arguments(parser) -> None:
    from console.options import SEED

    parser.add_argument("scenario", nargs="?", metavar="SCENARIO", help="built-in scenario name or scenario YAML file")
    parser.add_argument("-o", "--output", metavar="FILE", help="write the world model here (default: stdout)")
    parser.add_argument("--force", action="store_true", help="let -o replace an existing file")
    parser.add_argument("--all", action="store_true",
                        help="capture the ten simulation configurations sim-1..sim-10 into planning/worlds/")
    parser.add_argument("--seed", type=SEED, default=None, metavar="S",
                        help="world and perception seed, 0..4294967295 (default: the scenario's `seed`)")
    parser.add_argument("--noise", choices=("kinect", "none"), default="none",
                        help="camera model (default none: the planning worlds come from exact images)")
    from console.options import add_perception

    add_perception(parser)


def capture(scenario, seed: int | None = None, noise: str = "none", perception_file: dict | None = None):
    """(WorldModel, Perception warnings) of the scenario's first frame, in the nominal scene
    (scene.variation.MINIMAL: 1 mm and 2 degrees of pose jitter, nothing else varied) seen
    through the camera model `noise` (seed None: the scenario's own), perceived with the
    parameters of `perception_file` (a --perception record; None: the defaults)."""
    from scene.variation import MINIMAL
    from scene.world import DrakeWorld

    seed = scenario.seed if seed is None else seed
    world = DrakeWorld(scenario.with_noise(noise).with_variation(MINIMAL), seed)
    return perceived_world(world.render(), seed, scenario.name, perception_file)


def perceived_world(frame, seed: int, name: str, perception_file: dict | None = None):
    """(WorldModel, Perception warnings) that perception, seeded with `seed`, builds of one
    frame of the scenario `name` (with the parameters of `perception_file`, a --perception
    record; None: the defaults)."""
    from scene.perception import Tracker
    from scene.perception.params_file import perception_params

    tracker = Tracker(perception_params(perception_file, seed=seed), name=name)
    report = tracker.observe(frame)
    return tracker.world_model(), report.warnings


def run(args) -> int:
    import sys

    from console.options import perception_record
    from planning.errors import UsageError
    from planning.safeio import check_output, dumps_json
    from planning.world import WORLDS_DIR, save_world
    from scene.scenario import builtin_names, load_scenario

    if args.all == bool(args.scenario):
        raise UsageError("give a SCENARIO or --all (not both)")
    if args.all:
        if args.output is not None:
            raise UsageError("--all writes planning/worlds/sim-N.json; -o cannot be used with it")
        if args.perception is not None:
            raise UsageError("--all refreshes the built-in worlds, which are captured with the default "
                             "perception parameters: --perception is for one SCENARIO")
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
    if args.output is not None:
        check_output(args.output, option="-o", force=args.force, inputs=[args.scenario, args.perception])
    perception_file = perception_record(args)
    scenario = load_scenario(args.scenario)
    model, warnings = capture(scenario, args.seed, args.noise, perception_file)
    for w in warnings:
        print(f"dishbot capture: warning: {w}", file=sys.stderr)
    if perception_file:
        from console.commands.run import perception_line

        print(f"dishbot capture: {perception_line(perception_file)}", file=sys.stderr)
    if args.output is not None:
        save_world(model, args.output)
        print(f"{scenario.name}: {len(model.objects)} objects -> {args.output}")
    else:
        print(dumps_json(model.to_json(), indent=2))
    return 0
