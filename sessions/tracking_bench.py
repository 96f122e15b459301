"""`dishbot bench tracking`: does every object keep one id? Id switches, phantoms and losses
per 100 steps over Drake episodes (issue 24, item 4).

Runs `dishbot run SCENE --auto` episodes (default scenes clutter-10, robot-4, straws,
dirty-behind-clean, boxed-in; seeds --seed .. --seed+N-1; the planner `pomdp`, the default of `run`; --planners to change
it: the heuristic rarely LIFTs, and LIFTs are where ids were lost) and after the start and every step
matches the tracker's objects on the table to the simulator's (`sessions.drake_env.track_truth`:
the nearest true object within 6 cm in the table plane). The truth is used for this score only;
the robot never sees it. Counted:

- **id switch**: a true object on the table tracked under another id than the one it had (the
  robot re-identified it as a new object, or swapped two);
- **phantom**: a tracked object on the table that is no true object (none within 6 cm), or a
  second id on a true object that already has one (a duplicate); counted once per id;
- **loss**: a true object on the table that had an id and has none now (the tracker dropped it
  although it is still there; an object washed, held or off the table is not lost); counted
  once, not again at every step it stays without one (again only after it had an id again).
- **false move** (beside them): a "moved" report of the tracker (a step's fault) for an
  object that the simulator has moving less than `FALSE_MOVE_M` over that step; each report
  counted (gen-1-124 step 5: a cup hidden by the held one, its straws' tops taken for it
  moved 12 cm, and back: two).

Target (issue 24): 0 per 100 steps, at most 1 in clutter.

Beside them, the kinds the world model gives the planners (a toy is never dirty for them,
`planning.world.ObjectModel.can_be_dirty`): the tracked ids of true cups reported as toys (a
dirty cup the planners would leave) and of true toys reported as cups, each id counted once.

`--generated N --seed S`: the first N generated scenes instead (scene/generate.py, the
generator's seed S; `dishbot scenes generate --count N --seed S --out generated-scenes` writes
them), each one episode with the seed the scene carries (its `seed:`, what `dishbot run FILE
--auto` uses without --seed), at most STEPS steps (`--quick`: QUICK_STEPS); the rates overall
and by the scene's object count (SIZES: 11-16 objects is "clutter"), and every event with the
`dishbot run` command that replays its episode. Events at the first frame (step 0) are the
first frame's segmentation (a split object is a second id: a phantom), counted apart too.
"""

from __future__ import annotations

import os
import shlex
import time

import numpy as np

from planning.errors import WorldModelError
from scene.generate import SIZES, size_class
from scene.perception.tracker import TOY_KINDS

DEFAULT_SCENES = ("clutter-10", "robot-4", "straws", "dirty-behind-clean", "boxed-in")
DEFAULT_SEEDS = 2
STEPS = 10
QUICK_STEPS = 3          # --generated --quick: the episodes' length
KINDS = {"id": "switches", "phantom": "phantoms", "lost": "losses", "false": "false_moves"}   # an event's first word -> its count
COUNTS = ("switches", "phantoms", "losses", "false_moves")
FALSE_MOVE_M = 0.02      # a "moved" report for an object truly moving less than this over the step is false


def score_step(prev: dict, tracked: dict, on_table: set, seen_phantoms: set, lost: set) -> dict:
    """Compare one step's `tracked` (track id -> true name or None, for the tracks on the table)
    with `prev` (true name -> the id it had); `on_table`: the true objects on the table now.
    Returns {"switches", "phantoms", "losses", "now" (true name -> id), "detail": [...]},
    updating `seen_phantoms` (ids counted as phantoms already) and `lost` (true objects counted
    lost and without an id since: a loss is counted once, again only after it had an id again)."""
    def num(tid):
        return int(tid[3:]) if tid.startswith("obj") and tid[3:].isdigit() else 10 ** 9

    now: dict[str, str] = {}
    detail = []
    phantoms = 0
    for tid in sorted(tracked, key=lambda t: (num(t), t)):
        name = tracked[tid]
        if name is None or name in now:
            if tid not in seen_phantoms:
                seen_phantoms.add(tid)
                phantoms += 1
                detail.append(f"phantom {tid}" + (f" (a second id on {name}, which is {now[name]})" if name else
                                                  " (no object there)"))
            continue
        now[name] = tid
    switches = losses = 0
    for name, old in sorted(prev.items()):
        if name not in on_table:
            continue
        if name not in now:
            if name not in lost:
                lost.add(name)
                losses += 1
                detail.append(f"lost {name} (was {old})")
            continue
        lost.discard(name)
        if now[name] != old:
            switches += 1
            detail.append(f"id switch: {name} {old} -> {now[name]}")
    keep = {n: t for n, t in prev.items() if n in on_table and n not in now}   # lost ones keep their old id
    keep.update(now)
    return {"switches": switches, "phantoms": phantoms, "losses": losses, "now": keep, "detail": detail}


def false_moves(events: list[dict], prev: dict, before: dict, now: dict) -> list[str]:
    """The tracker's "moved" `events` of one step that are false (module docstring), one line
    each: `prev` is true name -> the id it had before the step (`score_step`'s "now"), `before`
    and `now` true name -> the middle of its body (x, y) before and after the step."""
    had = {tid: name for name, tid in prev.items()}
    out = []
    for e in events:
        name = had.get(e.get("id")) if e.get("event") == "moved" else None
        if name in now and name in before:
            d = float(np.linalg.norm(np.asarray(now[name]) - np.asarray(before[name])))
            if d < FALSE_MOVE_M:
                out.append(f"false move: {e['id']} ({name}) reported moved {e['distance_m'] * 100:.0f} cm, "
                           f"truly {d * 100:.1f} cm")
    return out


def episode_tracking(scene: str, seed: int | None, planner: str, steps: int = STEPS,
                     source: str | dict | None = None, perception_file: dict | None = None) -> dict:
    """One Drake episode, auto, scored step by step (module docstring). `source`: the scenario
    (a name, a file, or {"name", "yaml"}; default `scene`); `seed` None: the scenario's own;
    `perception_file`: a --perception record (None: the default perception parameters)."""
    from sessions.setup import open_episode, planner_params

    t0 = time.process_time()
    episode = open_episode(env="drake", source=scene if source is None else source, planner=planner,
                           params=planner_params(planner, None), seed=seed, steps=steps,
                           perception_file=perception_file)
    totals = dict.fromkeys(COUNTS, 0)
    detail: list[str] = []
    events: list[dict] = []
    seen: set = set()
    lost: set = set()
    kind_errors: dict[str, set] = {"cups_as_toys": set(), "toys_as_cups": set()}
    with episode:
        env = episode.env

        def score(step):
            truth = env.sim.ground_truth()
            on_table = {o.name for o in truth if o.location == "table"}
            tracked = env.track_truth(truth)
            s = score_step(state["prev"], tracked, on_table, seen, lost)
            true_kind = {o.name: o.kind for o in truth}
            for tid, name in tracked.items():
                t = env.tracker.tracks.get(tid)
                if name is None or t is None:
                    continue
                toy_now = t.kind in TOY_KINDS
                if true_kind[name] == "cup" and toy_now:
                    kind_errors["cups_as_toys"].add(tid)
                elif true_kind[name] != "cup" and not toy_now:
                    kind_errors["toys_as_cups"].add(tid)
            centres = {o.name: o.centre()[:2] for o in truth}
            false = false_moves(env.tracker.events[state["events"]:], state["prev"], state["centres"], centres)
            s["false_moves"] = len(false)
            s["detail"].extend(false)
            state["events"], state["centres"] = len(env.tracker.events), centres
            for k in totals:
                totals[k] += s[k]
            detail.extend(f"step {step}: {d}" for d in s["detail"])
            events.extend({"step": step, "kind": KINDS[d.split()[0]], "what": d} for d in s["detail"])
            if step == 0:
                state["untracked"] = sorted(on_table - set(s["now"]))
            state["prev"] = s["now"]

        state = {"prev": {}, "events": 0, "centres": {}}
        score(0)
        error = None
        try:
            episode.run_auto(on_step=lambda record: score(len(episode.records)))
        except WorldModelError as exc:      # the tracker's world model refused (a failure to report, not to hide)
            error = f"step {len(episode.records) + 1}: {exc}"
    n = len(episode.records)
    return {"scene": scene, "seed": int(episode.meta["seed"]), "steps": n, **totals, "detail": detail,
            "events": events, "untracked_at_start": state["untracked"], "error": error,
            **{k: len(v) for k, v in kind_errors.items()},
            "actions": [str(r.action) for r in episode.records], "total_reward": float(episode.total_reward),
            "cpu_s": time.process_time() - t0}


def _per100(eps: list[dict]) -> dict:
    steps = sum(e["steps"] for e in eps)
    out = {"episodes": len(eps), "steps": steps, "failed_episodes": sum(1 for e in eps if e.get("error"))}
    for k in ("cups_as_toys", "toys_as_cups"):
        out[k] = sum(e.get(k, 0) for e in eps)
    for k in COUNTS:
        n = sum(e.get(k, 0) for e in eps)
        out[k] = n
        out[f"{k}_per_100"] = round(100.0 * n / steps, 2) if steps else None
        # the first frame's (step 0: its segmentation), and the rest: what the tracking did
        out[f"{k}_first_frame"] = sum(1 for e in eps for ev in e.get("events", ()) if ev["kind"] == k and ev["step"] == 0)
    return out


def measure(*, scenes=DEFAULT_SCENES, seeds: int = DEFAULT_SEEDS, seed: int = 0, planner: str = "pomdp",
            progress=None, perception_file: dict | None = None) -> dict:
    t0 = time.perf_counter()
    load = list(os.getloadavg())
    episodes = []
    for scene in scenes:
        for k in range(seeds):
            episodes.append(episode_tracking(scene, seed + k, planner, perception_file=perception_file))
            if progress:
                e = episodes[-1]
                progress(f"{scene} seed {seed + k}: {e['steps']} steps, {e['switches']} switches, "
                         f"{e['phantoms']} phantoms, {e['losses']} losses")
    return {"planner": planner, "scenes": list(scenes), "seeds": seeds, "seed": seed, "steps": STEPS,
            **({"perception_file": perception_file} if perception_file else {}),
            "overall": _per100(episodes),
            "by_scene": {s: _per100([e for e in episodes if e["scene"] == s]) for s in scenes},
            "episodes": episodes, "load_average_start": load, "load_average_end": list(os.getloadavg()),
            "cpu_s": time.process_time(), "bench_s": time.perf_counter() - t0}


def measure_generated(count: int, seed: int = 0, *, planner: str = "pomdp", steps: int = STEPS,
                      progress=None, perception_file: dict | None = None) -> dict:
    """One episode of each of the first `count` generated scenes of generator seed `seed`, in
    the world of the seed the scene carries (module docstring)."""
    from scene.generate import generate_one
    from scene.perception.bench import generated_command, generated_file

    t0 = time.perf_counter()
    load = list(os.getloadavg())
    episodes = []
    for k in range(count):
        g = generate_one(seed, k)
        path = generated_file(g.name)
        e = episode_tracking(g.name, None, planner, steps, source={"name": path, "yaml": g.text},
                             perception_file=perception_file)
        e.update(objects=len(g.scenario.objects), size=size_class(len(g.scenario.objects)), layout=g.layout,
                 low_camera=g.low_camera, rerun=f"dishbot run {path} --auto --seed {e['seed']} --steps {steps}"
                 + (f" --planner {planner}" if planner != "pomdp" else "")
                 + (f" --perception {shlex.quote(perception_file['path'])}" if perception_file else ""))
        episodes.append(e)
        if progress:
            progress(f"{g.name} ({e['objects']} objects) seed {e['seed']}: {e['steps']} steps, {e['switches']} "
                     f"switches, {e['phantoms']} phantoms, {e['losses']} losses"
                     + (f"; error at {e['error']}" if e["error"] else ""))
    sizes = [name for name, _, _ in SIZES]
    return {"planner": planner, "steps": steps, "seed": seed,
            **({"perception_file": perception_file} if perception_file else {}),
            "generated": {"count": count, "seed": seed, "command": generated_command(count, seed)},
            "overall": _per100(episodes),
            "by_size": {s: _per100([e for e in episodes if e["size"] == s]) for s in sizes},
            "by_scene": {e["scene"]: _per100([e]) for e in episodes},
            "episodes": episodes, "load_average_start": load, "load_average_end": list(os.getloadavg()),
            "cpu_s": time.process_time(), "bench_s": time.perf_counter() - t0}


def run_bench(args) -> dict:
    import sys

    from scene.perception.bench import generated_option

    planners = getattr(args, "planners", None)
    planner = planners.split(",")[0].strip() if planners else "pomdp"
    progress = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    perception_file = getattr(args, "perception_file", None)   # --perception (console/commands/bench.py)
    generated = generated_option(args)
    if generated is not None:
        return measure_generated(generated["count"], generated["seed"], planner=planner,
                                 steps=QUICK_STEPS if getattr(args, "quick", False) else STEPS, progress=progress,
                                 perception_file=perception_file)
    scenes = tuple(getattr(args, "scenes", None) or DEFAULT_SCENES)
    seeds = getattr(args, "seeds", None) or (1 if getattr(args, "quick", False) else DEFAULT_SEEDS)
    return measure(scenes=scenes, seeds=seeds, seed=args.seed, planner=planner, progress=progress,
                   perception_file=perception_file)


def format_bench(r: dict) -> str:
    pf = r.get("perception_file")
    if pf:  # --perception: said first
        from scene.perception.params_file import describe_perception

        return describe_perception(pf) + "\n" + format_bench({k: v for k, v in r.items() if k != "perception_file"})
    if r.get("generated"):
        return _format_generated(r)
    lines = [f"tracking in Drake episodes (`{r['planner']}`, {r['seeds']} seed{'s' if r['seeds'] != 1 else ''} a scene, "
             f"at most {r['steps']} steps; truth for the score only), per 100 steps:",
             f"{'scene':<14} {'steps':>5} {'switches':>9} {'phantoms':>9} {'losses':>7}"]
    for name, s in [*r["by_scene"].items(), ("all", r["overall"])]:
        lines.append(f"{name:<14} {s['steps']:>5} {s['switches_per_100']!s:>9} {s['phantoms_per_100']!s:>9} "
                     f"{s['losses_per_100']!s:>7}")
    for e in r["episodes"]:
        for d in e["detail"]:
            lines.append(f"  {e['scene']} seed {e['seed']} {d}")
        if e.get("error"):
            lines.append(f"  {e['scene']} seed {e['seed']} ended by an error at {e['error']}")
    lines.append(_false_moves_line(r["overall"]))
    lines.append(_kinds_line(r["overall"]))
    lines.append("target (issue 24): 0 per 100 steps, at most 1 in clutter")
    return "\n".join(lines)


def _false_moves_line(o: dict) -> str:
    return (f"false \"moved\" reports (the object truly moved under {FALSE_MOVE_M * 100:.0f} cm in the step): "
            f"{o['false_moves']} ({o['false_moves_per_100']} per 100 steps)")


def _kinds_line(o: dict) -> str:
    return (f"kinds in the world model (a toy is never dirty for the planners): {o['cups_as_toys']} cup ids "
            f"reported as toys, {o['toys_as_cups']} toy ids reported as cups")


def _format_generated(r: dict) -> str:
    g = r["generated"]
    lines = [f"tracking in Drake episodes of {g['count']} generated scenes (`{g['command']}`; `{r['planner']}`, "
             f"one episode a scene in the world of its own seed, at most {r['steps']} steps; truth for the score only), "
             "per 100 steps (in brackets: how many of them at the first frame, the start's segmentation):",
             f"{'objects':<16} {'scenes':>6} {'steps':>5} {'switches':>12} {'phantoms':>12} {'losses':>12}"]

    def cell(s, k):
        rate = s[k + "_per_100"]
        return f"{'-' if rate is None else rate} ({s[k + '_first_frame']})"

    for name, s in [*((n, r["by_size"][n]) for n, _, _ in SIZES), ("all", r["overall"])]:   # (--json sorts keys)
        label = name + (" (clutter)" if name == SIZES[-1][0] else "")
        lines.append(f"{label:<16} {s['episodes']:>6} {s['steps']:>5} {cell(s, 'switches'):>12} "
                     f"{cell(s, 'phantoms'):>12} {cell(s, 'losses'):>12}")
    o = r["overall"]
    lines.append(f"events: {o['switches']} switches, {o['phantoms']} phantoms, {o['losses']} losses; "
                 f"true objects without an id at the start (merged or hidden; not scored): "
                 f"{sum(len(e['untracked_at_start']) for e in r['episodes'])}")
    lines.append(_false_moves_line(o))
    lines.append(_kinds_line(o))
    if o["failed_episodes"]:
        lines.append(f"episodes ended by an error (their steps until it counted): {o['failed_episodes']}")
    for e in r["episodes"]:
        if not e["events"] and not e.get("error"):
            continue
        lines.append(f"  {e['scene']} ({e['objects']} objects, {e['layout']}{', low camera' if e['low_camera'] else ''}, "
                     f"seed {e['seed']}): `{e['rerun']}`")
        lines += [f"    step {ev['step']}: {ev['what']}" for ev in e["events"]]
        if e.get("error"):
            lines.append(f"    error at {e['error']}")
    lines.append("target (issue 24): 0 per 100 steps, at most 1 in clutter")
    return "\n".join(lines)
