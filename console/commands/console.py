"""`dishbot console [SCENARIO]`: the operator console on a scene (Drake) or a world model (simulated).

After the console quits, the episode's summary is printed (steps, reward, and when it ended
what the simulator says is where), whether or not it was recorded."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal

HELP = "the operator console: watch, approve and override the planner step by step"

DEFAULT_SCENE = "dirty-behind-clean"  # the Drake scenario (the default environment)
DEFAULT_WORLD = "worked-example"  # the world model with --env simulated


def drake_available() -> bool:
    """Whether the Drake environment (sessions/drake_env.py) is part of this installation."""
    return importlib.util.find_spec("sessions.drake_env") is not None


def add_arguments(parser) -> None:
    from console.options import SEED, SEED_HELP, STEPS, add_planner_options, int_in
    from console.pixels import MODES

    parser.add_argument(
        "scenario", nargs="?", default=None, metavar="SCENARIO",
        help="a Drake scenario (a built-in name, see `dishbot scenes`, or a YAML file; default "
             f"{DEFAULT_SCENE}), or with --env simulated a world model (a built-in name or a JSON "
             f"file; default {DEFAULT_WORLD})",
    )
    add_planner_options(parser, particles=True, workers=True)
    parser.add_argument("--seed", type=SEED, default=None, metavar="S",
                        help=SEED_HELP + "; the same seed gives the same episode")
    parser.add_argument("--steps", type=STEPS, default=10, metavar="N",
                        help="episode length (default: 10, as in the paper)")
    parser.add_argument("--record", metavar="FILE", default=None,
                        help="record the session to this MCAP file (FILE.partial until the "
                             "session ends)")
    parser.add_argument("--force", action="store_true",
                        help="let --record and --html replace an existing FILE (never an input file)")
    from console.options import add_params, add_perception

    add_params(parser)
    add_perception(parser)
    parser.add_argument(
        "--env", choices=("drake", "simulated"), default=None,
        help="where the robot acts: the Drake world, or the paper's simulated dynamics on a world "
             "model (default: drake when this installation has it, else simulated)",
    )
    parser.add_argument("--image", choices=MODES, default="auto", metavar="MODE",
                        help="how the camera image is drawn: " + ", ".join(MODES)
                             + " (default auto: real pixels where the terminal speaks Sixel or the "
                               "Kitty graphics protocol, else half-block characters)")
    parser.add_argument("--frames", metavar="DIR", default=None,
                        help="folder for camera frames saved with the s key (default: the current folder)")
    parser.add_argument("--web", action="store_true",
                        help="serve the console to a web browser on localhost (textual-serve; each "
                             "browser tab is its own episode) instead of this terminal")
    parser.add_argument("--web-port", type=int_in(1, 65535), default=None, metavar="N",
                        help="the port of --web, 1..65535 (default: 8000)")
    from console.meshcat_cli import add_meshcat_arguments

    add_meshcat_arguments(parser, serve=False)  # the console itself keeps Meshcat up while it runs


def run(args) -> int:
    from console.app import EpisodeThread, OperatorApp, check_terminal, drawing_on_a_terminal
    from console.pixels import choose_mode
    from console.options import params_record, perception_record
    from planning.errors import UsageError
    from sessions.setup import open_episode, planner_params

    env = args.env or ("drake" if drake_available() else "simulated")
    if env == "drake" and not drake_available():
        raise UsageError("--env drake: the Drake environment (sessions/drake_env.py) is not installed yet; "
                         "use --env simulated")
    if args.scenario is None:
        args.scenario = DEFAULT_SCENE if env == "drake" else DEFAULT_WORLD
    from console import meshcat_cli

    meshcat_cli.validate_meshcat(args, inputs=(args.scenario, args.record, getattr(args, "params", None),
                                               getattr(args, "perception", None)))
    if args.meshcat and env != "drake":
        raise UsageError(f"--{'html' if args.html else 'meshcat'} needs the Drake environment (--env drake)")
    if getattr(args, "perception", None) is not None and env != "drake":
        raise UsageError("--perception needs the Drake environment (--env drake): the simulated dynamics "
                         "perceive no camera frames")
    if args.frames is not None and not os.path.isdir(args.frames):
        raise UsageError(f"--frames {args.frames}: not a folder")
    params = planner_params(args.planner, horizon=args.horizon, width=args.width, particles=args.particles,
                            workers=args.workers)
    params_file = params_record(args)  # a bad file is one line before the terminal is taken over
    perception_file = perception_record(args)  # (the same)
    _check_source(env, args.scenario)
    if args.record is not None:
        from planning.safeio import check_output

        check_output(args.record, option="--record", force=args.force,
                     inputs=[args.scenario, getattr(args, "params", None), getattr(args, "perception", None)])
    from console import web

    if args.web_port is not None and not args.web:
        raise UsageError("--web-port is an option of --web: add --web")
    if args.web:
        import sys

        argv = list(getattr(args, "argv", None) or sys.argv[1:])
        from scene.meshcat_server import DEFAULT_HOST, DRAKE_PORTS, is_local

        local_meshcat = args.meshcat and is_local(args.host or DEFAULT_HOST)
        meshcat_port = (DRAKE_PORTS[0] if args.port is None else args.port) if local_meshcat else None
        return web.serve(argv, args.web_port or web.DEFAULT_PORT, meshcat_port=meshcat_port)
    served = web.under_web_driver()  # started by textual-serve for a browser: no terminal here
    if not served:
        check_terminal(args.command or "console")
    pixels = "halfblock" if served else choose_mode(args.image)  # may ask the terminal: before Textual

    thread = EpisodeThread()  # builds, steps and closes the episode (see EpisodeThread)
    app = None
    stopped_by: list[int] = []
    try:
        # Meshcat lives on the episode's thread (Drake's Meshcat is used from its creator's).
        meshcat = thread.call(meshcat_cli.start, args, args.command or "console")
        episode = thread.call(
            open_episode, env=env, source=args.scenario, planner=args.planner, params=params,
            seed=args.seed, steps=args.steps, record=args.record, meshcat=meshcat,
            command=f"dishbot {args.command} {args.scenario}", force=args.force,
            params_file=params_file, perception_file=perception_file,
        )
        try:
            # The status panel shows the planner's effective settings (defaults included).
            shown = {k: getattr(episode.planner, k) for k in ("horizon", "width", "particles")
                     if isinstance(getattr(episode.planner, k, None), int)}
            app = OperatorApp(
                episode, planner=args.planner, params={**shown, **params},
                meshcat_url=thread.call(meshcat.web_url) if meshcat is not None else None,
                record_path=args.record, thread=thread, pixels=pixels, frame_dir=args.frames,
            )
            with _exit_on_signals(app, episode) as stopped_by:
                if served:
                    app.run()
                else:
                    with drawing_on_a_terminal():
                        app.run()
        finally:
            try:  # the episode's animation and --html, whatever ended the console
                thread.call(meshcat_cli.finish, meshcat, getattr(episode.env, "sim", None), args,
                            args.command or "console")
            finally:
                thread.release(episode)  # closes the session file, frees the world on its thread
    finally:
        thread.shutdown()
    import sys

    out = sys.stderr if served else sys.stdout  # under the web driver stdout was the page's channel
    if stopped_by:
        from planning.errors import Terminated, describe_interrupt

        n = len(episode.records)
        kept = f"; the session file {args.record} keeps the {n} finished steps" if args.record else ""
        print(f"dishbot {args.command}: {describe_interrupt(Terminated(stopped_by[0]))}{kept}",
              file=sys.stderr)
        return 128 + stopped_by[0]
    if getattr(app, "return_code", 0) not in (0, None):  # the app stopped on an error
        print(f"dishbot {args.command}: error: the console stopped on an internal error "
              f"(shown above){'; the session file keeps the finished steps' if args.record else ''}",
              file=sys.stderr)
        return 1
    print(episode_summary(episode, app), file=out)
    if episode.record_error is not None:  # a full disk, an I/O error: the file stopped there
        print(f"dishbot {args.command}: error: {episode.record_error}", file=sys.stderr)
        return episode.record_error.exit_code
    if args.record:
        print(f"session recorded to {args.record} ({len(episode.records)} steps)", file=out)
    return 0


def episode_summary(episode, app) -> str:
    """What is printed after the console quits, recorded or not: steps, reward, and the
    environment's final summary when the episode ended (the text the console showed then)."""
    from console.summary import summary_lines

    return "\n".join(summary_lines(episode.world.name, episode.records, episode.done, app.final_summary))


@contextlib.contextmanager
def _exit_on_signals(app, episode):
    """While the app runs: SIGTERM and SIGHUP ask it to exit (the terminal is restored, the
    session file closed by the caller) instead of raising inside Textual's event loop."""
    stopped: list[int] = []

    def handler(signum, frame):
        stopped.append(signum)
        episode.interrupted = True  # the session's summary says so
        app.exit(return_code=128 + signum)

    previous = {}
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            previous[getattr(signal, name)] = signal.signal(getattr(signal, name), handler)
    try:
        yield stopped
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _check_source(env: str, source: str) -> None:
    """Load the scene once before the terminal is taken over, so a bad name is a clear error."""
    if env == "simulated":
        from sessions.naming import load_world_model as load_world

        load_world(source)
    else:
        from sessions.drake_env import load_scenario_source

        load_scenario_source(source)
