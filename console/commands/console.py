"""`dishbot console [SCENARIO]`: the operator console on a scene (Drake) or a world model (simulated)."""

from __future__ import annotations

import importlib.util

HELP = "the operator console: watch, approve and override the planner step by step"

DEFAULT_SCENE = "dirty-behind-clean"


def drake_available() -> bool:
    """Whether the Drake environment (sessions/drake_env.py) is part of this installation."""
    return importlib.util.find_spec("sessions.drake_env") is not None


def add_arguments(parser) -> None:
    parser.add_argument(
        "scenario", nargs="?", default=DEFAULT_SCENE,
        help="a built-in scene name or file: a Drake scenario (--env drake) or a world model "
             f"(--env simulated); default {DEFAULT_SCENE}",
    )
    parser.add_argument("--planner", default="pomdp",
                        help="pomdp (default), heuristic, heuristic-history or pomcp")
    parser.add_argument("--horizon", type=int, default=None, help="planning horizon T (planner default: 3)")
    parser.add_argument("--width", type=int, default=None, help="policy-graph width W (planner default: 3)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=10, help="episode length (default 10, as in the paper)")
    parser.add_argument("--record", metavar="FILE", default=None,
                        help="record the session to this MCAP file (FILE.partial until the "
                             "session ends)")
    parser.add_argument("--force", action="store_true",
                        help="let --record and --html replace an existing FILE (never an input file)")
    from console.options import add_params

    add_params(parser)
    parser.add_argument(
        "--env", choices=("drake", "simulated"), default=None,
        help="where the robot acts: the Drake world, or the paper's simulated dynamics on a world "
             "model (default: drake when this installation has it, else simulated)",
    )
    from console.meshcat_cli import add_meshcat_arguments

    add_meshcat_arguments(parser, serve=False)  # the console itself keeps Meshcat up while it runs


def run(args) -> int:
    from console.app import EpisodeThread, OperatorApp, check_terminal
    from console.options import params_record
    from planning.errors import UsageError
    from sessions.setup import open_episode, planner_params

    env = args.env or ("drake" if drake_available() else "simulated")
    if env == "drake" and not drake_available():
        raise UsageError("--env drake: the Drake environment (sessions/drake_env.py) is not installed yet; "
                         "use --env simulated")
    from console import meshcat_cli

    meshcat_cli.validate_meshcat(args, inputs=(args.scenario, args.record, getattr(args, "params", None)))
    if args.meshcat and env != "drake":
        raise UsageError(f"--{'html' if args.html else 'meshcat'} needs the Drake environment (--env drake)")
    for name in ("horizon", "width"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise UsageError(f"--{name} must be 1 or more (got {value})")
    params = planner_params(args.planner, horizon=args.horizon, width=args.width)
    params_file = params_record(args)  # a bad file is one line before the terminal is taken over
    _check_source(env, args.scenario)
    if args.record:
        from planning.safeio import check_output

        check_output(args.record, option="--record", force=args.force, inputs=[args.scenario])
    check_terminal(args.command or "console")

    thread = EpisodeThread()  # builds, steps and closes the episode (see EpisodeThread)
    try:
        # Meshcat lives on the episode's thread (Drake's Meshcat is used from its creator's).
        meshcat = thread.call(meshcat_cli.start, args, args.command or "console")
        episode = thread.call(
            open_episode, env=env, source=args.scenario, planner=args.planner, params=params,
            seed=args.seed, steps=args.steps, record=args.record, meshcat=meshcat,
            command=f"dishbot {args.command} {args.scenario}", force=args.force,
            params_file=params_file,
        )
        try:
            # The status panel shows the planner's effective settings (defaults included).
            shown = {k: getattr(episode.planner, k) for k in ("horizon", "width", "particles")
                     if isinstance(getattr(episode.planner, k, None), int)}
            app = OperatorApp(
                episode, planner=args.planner, params={**shown, **params},
                meshcat_url=thread.call(meshcat.web_url) if meshcat is not None else None,
                record_path=args.record, thread=thread,
            )
            app.run()
        finally:
            try:  # the episode's animation and --html, whatever ended the console
                thread.call(meshcat_cli.finish, meshcat, getattr(episode.env, "sim", None), args,
                            args.command or "console")
            finally:
                thread.release(episode)  # closes the session file, frees the world on its thread
    finally:
        thread.shutdown()
    if args.record:
        print(f"session recorded to {args.record} ({len(episode.records)} steps, "
              f"total reward {episode.total_reward:+.2f})")
    return 0


def _check_source(env: str, source: str) -> None:
    """Load the scene once before the terminal is taken over, so a bad name is a clear error."""
    if env == "simulated":
        from planning.world import load_world

        load_world(source)
    else:
        from sessions.drake_env import load_scenario_source

        load_scenario_source(source)
