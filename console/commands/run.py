"""`dishbot run SCENARIO [--auto]`: one headless episode, a line per step and a summary.
(`--auto` is accepted and changes nothing: the planner deciding is the only mode here.)"""

from __future__ import annotations

import shlex
import sys
import time

HELP = "run one headless episode (the planner decides every step) in the Drake world or, with --env simulated, the simulated dynamics"

DESCRIPTION_EPILOG = """\
SCENARIO is a Drake scenario (a built-in name, see `dishbot scenes`, or a YAML file).
With --env simulated, SCENARIO is a world model instead (a built-in name or a JSON file)
and the episode runs in the paper's simulated dynamics (section 4.1), without Drake: the
quick way to exercise the loop, the planners and the session files.
Ctrl-C stops the run; the session file is closed and replays the steps done so far."""


def add_arguments(parser) -> None:
    import argparse

    from console.options import SEED, SEED_HELP, STEPS, add_planner_options

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = DESCRIPTION_EPILOG
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="Drake scenario name or YAML file (world model with --env simulated)")
    parser.add_argument("--auto", action="store_true",
                        help="the planner's choice is executed at every step (the only mode of `run`; "
                             "optional: `dishbot console` is where a person decides)")
    parser.add_argument("--env", choices=("drake", "simulated"), default="drake",
                        help="the world to act in (default: drake)")
    add_planner_options(parser, particles=True, workers=True)
    parser.add_argument("--steps", type=STEPS, default=10, metavar="N",
                        help=f"episode length, {STEPS.range_text()} (default: 10)")
    parser.add_argument("--seed", type=SEED, default=None, metavar="S",
                        help=SEED_HELP + "; the same seed gives the same episode")
    parser.add_argument("--record", metavar="FILE", default=None,
                        help="write the session to FILE (MCAP; replay with `dishbot replay FILE`); "
                             "it is written as FILE.partial and renamed when the run ends (a "
                             "killed run leaves FILE.partial, replayable)")
    parser.add_argument("--force", action="store_true",
                        help="let --record and --html replace an existing FILE (never an input file)")
    from console.options import add_params, add_perception

    add_params(parser)
    add_perception(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    from console.meshcat_cli import add_meshcat_arguments

    add_meshcat_arguments(parser)


def _validate(args) -> None:
    from planning.errors import UsageError

    if args.planner == "operator":
        raise UsageError("--planner operator means a person decides: use `dishbot console`")
    from console.meshcat_cli import validate_meshcat

    validate_meshcat(args, inputs=(args.scenario, args.record, getattr(args, "params", None),
                                   getattr(args, "perception", None)))
    if args.meshcat and args.env != "drake":
        raise UsageError(f"--{'html' if args.html else 'meshcat'} needs the Drake world (--env drake)")
    if getattr(args, "perception", None) is not None and args.env != "drake":
        raise UsageError("--perception needs the Drake world (--env drake): the simulated dynamics "
                         "perceive no camera frames")


def episode_json(episode, meta: dict) -> dict:
    """The `--json` object: total_reward, steps (action, target, grasp, observation, reward),
    final (in_dishwasher, dirty_on_table, ...), and the run's settings and timings."""
    from sessions.episode import decision_times

    steps = []
    for r in episode.records:
        steps.append({
            "index": r.index,
            "action": r.action.kind,
            "target": r.action.target,
            "chooser": r.chooser,
            "grasp": r.grasp,
            "observation": None if r.observation is None else str(r.observation),
            "reward": r.reward,
            "fault": r.fault,
            "timing": r.timing,
        })
    timing = episode.timing_totals()
    return {
        "decisions": decision_times(episode.records),
        "scenario": meta.get("scenario") or meta.get("world"),
        "env": meta["env"],
        "planner": meta["planner"],
        "seed": meta["seed"],
        "params_file": meta.get("params_file"),
        **({"perception_file": meta["perception_file"]} if meta.get("perception_file") else {}),
        "total_reward": episode.total_reward,
        "steps": steps,
        "done": episode.done,
        "interrupted": episode.interrupted,
        "final": episode.final_summary(),
        "timing_total_s": timing,
        "timing_init_s": dict(getattr(episode.env, "init_timing", {}) or {}),
    }


def perception_line(record: dict) -> str:
    """How `run`, `replay`, `perceive` and `capture` name a --perception record: its file,
    sha256 and fields (scene.perception.params.describe_perception)."""
    from scene.perception.params_file import describe_perception

    return describe_perception(record)


def final_lines(final: dict) -> list[str]:
    """The environment's final summary for people: each object list under the robot's ids
    with the simulator's names beside them (`obj2 (back)`), then which id is which object.
    Mappings other than the names stay in --json. Sessions recorded before the summaries
    listed robot ids (their lists hold the simulator's names) read the same."""
    from sessions.naming import labels, names_line

    names = final.get("names") or {}
    lines = []
    for key, value in final.items():
        if key == "never_tracked":
            if value:
                lines.append(f"  never tracked (the simulator's names): {', '.join(value)}")
        elif isinstance(value, list):
            lines.append(f"  {key.replace('_', ' ')}: {labels(value, names)}")
        elif isinstance(value, (int, float)) and key != "total_reward":  # printed first
            lines.append(f"  {key.replace('_', ' ')}: {value}")
    if names:
        lines.append(f"  names (robot id = simulator's object): {names_line(names)}")
    return lines


def summary_text(episode) -> str:
    lines = [f"total reward {episode.total_reward + 0.0:+.2f} over {len(episode.records)} steps"
             + ("" if episode.done else " (interrupted)")]
    return "\n".join(lines + final_lines(dict(episode.final_summary())))


def run(args) -> int:
    from console.options import params_record, perception_record
    from planning.errors import describe_interrupt, exit_code_of_interrupt
    from planning.safeio import dumps_json
    from sessions.setup import open_episode, planner_params

    _validate(args)
    params = planner_params(args.planner, args.horizon, args.width, args.particles, args.workers)
    params_file = params_record(args)
    perception_file = perception_record(args)
    from console import meshcat_cli

    meshcat = meshcat_cli.start(args, "run")
    command = "dishbot " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    t0 = time.perf_counter()
    episode = open_episode(env=args.env, source=args.scenario, planner=args.planner,
                           params=params, seed=args.seed, steps=args.steps,
                           record=args.record, meshcat=meshcat, command=command,
                           force=args.force, params_file=params_file, perception_file=perception_file)
    for warning in getattr(episode.env, "init_warnings", []) or []:
        print(f"dishbot run: warning: first frame: {warning}", file=sys.stderr)
    if getattr(episode.planner, "method", None) == "particles":  # the exact method's cost is small at T <= 4
        from planning import budget

        p = episode.planner
        try:
            warning = budget.check(len(episode.world.objects), min(p.horizon, args.steps), p.width,
                                   p.particles, what="the episode's planning", steps=args.steps)
        except BaseException:
            episode.close()
            raise
        if warning:
            print(f"dishbot run: warning: {warning}", file=sys.stderr)
    on_step = None if args.json else (lambda rec: print(rec.summary_line(), flush=True))
    stopped = None  # the exit status of an interrupted run (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP)
    with episode:  # closes the session file, also on Ctrl-C, SIGTERM, SIGHUP
        try:
            episode.run_auto(on_step)
        except KeyboardInterrupt as exc:
            episode.interrupted = True
            stopped = exit_code_of_interrupt(exc)
            where = f"; the session file {args.record} keeps them" if args.record else ""
            n = len(episode.records)
            print(f"dishbot run: {describe_interrupt(exc)} after {n} step{'' if n == 1 else 's'}"
                  f"{where}", file=sys.stderr)
    # The episode's animation to the live page, and --html (also after Ctrl-C: the run so far).
    meshcat_cli.finish(meshcat, getattr(episode.env, "sim", None), args, "run")
    wall_s = time.perf_counter() - t0
    if args.json:
        out = episode_json(episode, episode.meta)
        out["wall_s"] = wall_s
        print(dumps_json(out, indent=2, sort_keys=True))
    else:
        print(summary_text(episode))
        if params_file:
            print(f"model parameters from {params_file['path']} (sha256 {params_file['sha256'][:16]})")
        if perception_file:
            print(perception_line(perception_file))
        print(f"wall time {wall_s:.1f} s")
        if args.record:
            print(f"session recorded in {args.record}")
    if stopped is not None:
        return stopped
    return meshcat_cli.linger(meshcat, args, "run")
