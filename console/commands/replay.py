"""`dishbot replay FILE`: show a recorded session (console, or --headless text), or --verify it."""

from __future__ import annotations

import sys

HELP = "replay a recorded session (the console, or --headless text); --verify re-runs it"


def add_arguments(parser) -> None:
    from console.options import float_in
    from console.pixels import MODES

    rate = float_in(0.0, 100.0, unit="steps per second", open_lo=True)
    parser.add_argument("file", metavar="FILE",
                        help="a session file written by `dishbot run --record` or `dishbot console --record`")
    parser.add_argument("--headless", action="store_true",
                        help="print the session step by step instead of opening the console")
    parser.add_argument("--verify", action="store_true",
                        help="re-run the session's scenario, seed and choices; exit 1 naming the "
                             "first step that differs")
    parser.add_argument("--rate", type=rate, default=1.0, metavar="STEPS_PER_S",
                        help=f"console playback rate, {rate.range_text()} (default: 1; + and - change it)")
    parser.add_argument("--play", action="store_true",
                        help="console: start playing at once (default: start paused)")
    parser.add_argument("--info", action="store_true",
                        help="describe the file like `ros2 bag info`: duration, messages, topics with "
                             "their types, counts and rates")
    parser.add_argument("--loop", action="store_true",
                        help="console: start again from the beginning after the last step (l toggles)")
    parser.add_argument("--image", choices=MODES, default="auto", metavar="MODE",
                        help="console: how the camera image is drawn: " + ", ".join(MODES) + " (default: auto)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: the session (implies --headless), or with --verify the check, "
                             "or with --info the description")


def _step_json(r) -> dict:
    out = r.to_json()
    out.pop("world_before", None)
    return out


def _print_session(session) -> None:
    meta = session.meta
    planner = meta["planner"]
    params = ", ".join(f"{k}={v}" for k, v in planner["params"].items())
    where = meta.get("scenario") or meta.get("world")
    print(f"session {session.path}")
    print(f"  {meta['env']} world {where}, seed {meta['seed']}, episode length {meta['steps']}, "
          f"planner {planner['name']}" + (f" ({params})" if params else ""))
    params_file = meta.get("params_file")
    if isinstance(params_file, dict):
        print(f"  model parameters from {params_file.get('path')} (sha256 {str(params_file.get('sha256', ''))[:16]})")
    perception_file = meta.get("perception_file")
    if isinstance(perception_file, dict):
        from console.commands.run import perception_line

        print(f"  {perception_line(perception_file)}")
    if meta.get("created"):
        print(f"  recorded {meta['created']} with dishbot {meta.get('versions', {}).get('dishbot', '?')}")
    lost = set(session.lost_steps)
    shown = 0
    for r in session.steps:
        for i in range(shown, r.index):
            if i in lost:
                print(f"step {i + 1:2d}: (lost: the file is damaged here)")
        shown = r.index + 1
        print(r.summary_line())
        if r.decision is not None and r.decision.get("action") != str(r.action):
            print(f"          (the planner proposed {r.decision.get('action')})")
    for i in sorted(i for i in lost if i >= shown):
        print(f"step {i + 1:2d}: (lost: the file is damaged here)")
    if session.summary is not None:
        s = session.summary
        print(f"total reward {s['total_reward'] + 0.0:+.2f} over {s['steps']} steps ({s['ended']})")
        from console.commands.run import final_lines

        for line in final_lines(s.get("final") or {}):
            print(line)
    else:
        print(f"total reward {session.total_reward + 0.0:+.2f} over {len(session.steps)} "
              "complete steps (no summary: the run did not end cleanly)")


def run(args) -> int:
    from planning.safeio import dumps_json
    from sessions.reader import read_session

    if args.info:
        from planning.errors import UsageError
        from sessions.info import format_info, session_info

        if args.headless or args.verify:
            raise UsageError("--info describes the file: use it without --headless and --verify")
        info = session_info(args.file)
        print(dumps_json(info, indent=2, sort_keys=True) if args.json else format_info(info))
        return 0
    if args.json and not args.verify:
        args.headless = True  # JSON is for programs: never the interactive console
    if not (args.headless or args.verify):
        try:
            from console.app import run_replay
        except ImportError as exc:
            print(f"dishbot replay: error: the console is not available ({exc}); "
                  "pass --headless to print the session", file=sys.stderr)
            return 2
        return int(run_replay(args.file, rate=args.rate, start_paused=not args.play, loop=args.loop,
                              pixels=args.image) or 0)

    session = read_session(args.file)
    for w in session.warnings[1 if session.damage else 0:]:
        print(f"dishbot replay: warning: {args.file}: {w}", file=sys.stderr)

    result = None
    if args.verify:
        from sessions.recorder import package_versions
        from sessions.verify import verify_session

        recorded = session.meta.get("versions") or {}
        changed = sorted(k for k, v in package_versions().items() if k in recorded and recorded[k] != v)
        for k in changed:
            print(f"dishbot replay: warning: {k} {recorded[k]} recorded, {package_versions()[k]} "
                  "installed (a difference may come from that)", file=sys.stderr)
        result = verify_session(session)  # a meta that cannot be re-run: SessionError naming it
        for w in result.warnings:
            print(f"dishbot replay: warning: {w}", file=sys.stderr)

    if args.json:
        out = {"file": args.file, "meta": session.meta, "warnings": session.warnings,
               "complete": session.complete, "summary": session.summary}
        if args.headless:
            out["steps"] = [_step_json(r) for r in session.steps]
        if result is not None:
            out["verify"] = result.to_json()
        print(dumps_json(out, indent=2, sort_keys=True))
    else:
        if args.headless:
            _print_session(session)
        if result is not None:
            if result.ok:
                print(f"verify: OK, {result.steps_checked} steps re-run identically")
            elif result.difference is not None:
                print(f"verify: FAILED: {result.difference}")
            else:
                print(f"verify: NOT VERIFIED: {result.problem}")
    if session.damage:
        print(f"dishbot replay: error: {args.file}: {session.damage}", file=sys.stderr)
        return 1  # what was recovered is shown (and verified), but the file lost data
    return 1 if result is not None and not result.ok else 0
