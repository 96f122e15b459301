"""`dishbot console [SCENARIO]`: the operator console on a scene (Drake) or a world model (simulated)."""

from __future__ import annotations

import contextlib
import importlib.util
import signal
import sys

HELP = "the operator console: watch, approve and override the planner step by step"

DEFAULT_SCENE = "dirty-behind-clean"


def drake_available() -> bool:
    """Whether the Drake environment (sessions/drake_env.py) is part of this installation."""
    return importlib.util.find_spec("sessions.drake_env") is not None


def add_arguments(parser) -> None:
    from console.options import HORIZON, SEED, SEED_HELP, STEPS, WIDTH

    parser.add_argument(
        "scenario", nargs="?", default=DEFAULT_SCENE,
        help="a built-in scene name or file: a Drake scenario (--env drake) or a world model "
             f"(--env simulated); default {DEFAULT_SCENE}",
    )
    parser.add_argument("--planner", default="pomdp",
                        help="pomdp (default), heuristic, heuristic-history or pomcp")
    parser.add_argument("--horizon", type=HORIZON, default=None,
                        help=f"planning horizon T, {HORIZON.range_text()} (planner default: 3)")
    parser.add_argument("--width", type=WIDTH, default=None,
                        help=f"policy-graph width W, {WIDTH.range_text()} (planner default: 3)")
    parser.add_argument("--seed", type=SEED, default=None, help=SEED_HELP)
    parser.add_argument("--steps", type=STEPS, default=10,
                        help=f"episode length, {STEPS.range_text()} (default 10, as in the paper)")
    parser.add_argument("--record", metavar="FILE", default=None,
                        help="record the session to this MCAP file (FILE.partial until the "
                             "session ends)")
    parser.add_argument("--force", action="store_true",
                        help="let --record replace an existing FILE (never an input file)")
    parser.add_argument("--meshcat", action="store_true", help="show the Drake world in Meshcat (localhost)")
    from console.options import add_params

    add_params(parser)
    parser.add_argument(
        "--env", choices=("drake", "simulated"), default=None,
        help="where the robot acts: the Drake world, or the paper's simulated dynamics on a world "
             "model (default: drake when this installation has it, else simulated)",
    )


def run(args) -> int:
    from console.app import EpisodeThread, OperatorApp, check_terminal
    from console.options import params_record
    from planning.errors import UsageError
    from sessions.setup import open_episode, planner_params

    env = args.env or ("drake" if drake_available() else "simulated")
    if env == "drake" and not drake_available():
        raise UsageError("--env drake: the Drake environment (sessions/drake_env.py) is not installed yet; "
                         "use --env simulated")
    if args.meshcat and env != "drake":
        raise UsageError("--meshcat needs the Drake environment (--env drake)")
    params = planner_params(args.planner, horizon=args.horizon, width=args.width)
    params_file = params_record(args)  # a bad file is one line before the terminal is taken over
    _check_source(env, args.scenario)
    if args.record is not None:
        from planning.safeio import check_output

        check_output(args.record, option="--record", force=args.force,
                     inputs=[args.scenario, getattr(args, "params", None)])
    check_terminal(args.command or "console")

    thread = EpisodeThread()  # builds, steps and closes the episode (see EpisodeThread)
    app = None
    stopped_by: list[int] = []
    try:
        meshcat = thread.call(_start_meshcat) if args.meshcat else None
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
            with _exit_on_signals(app, episode) as stopped_by:
                app.run()
        finally:
            thread.release(episode)  # closes the session file, frees the world on its thread
    finally:
        thread.shutdown()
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
    if args.record is not None:
        print(f"session recorded to {args.record} ({len(episode.records)} steps, "
              f"total reward {episode.total_reward:+.2f})")
    return 0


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


def _start_meshcat():
    """Meshcat on localhost at a free port (Drake picks one from 7000 up)."""
    from pydrake.geometry import Meshcat, MeshcatParams

    return Meshcat(MeshcatParams(host="localhost"))


def _check_source(env: str, source: str) -> None:
    """Load the scene once before the terminal is taken over, so a bad name is a clear error."""
    if env == "simulated":
        from planning.world import load_world

        load_world(source)
    else:
        from sessions.drake_env import load_scenario_source

        load_scenario_source(source)
