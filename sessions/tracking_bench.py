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
  although it is still there; an object washed, held or off the table is not lost).

Target (issue 24): 0 per 100 steps, at most 1 in clutter.
"""

from __future__ import annotations

import os
import time

DEFAULT_SCENES = ("clutter-10", "robot-4", "straws", "dirty-behind-clean", "boxed-in")
DEFAULT_SEEDS = 2
STEPS = 10


def score_step(prev: dict, tracked: dict, on_table: set, seen_phantoms: set) -> dict:
    """Compare one step's `tracked` (track id -> true name or None, for the tracks on the table)
    with `prev` (true name -> the id it had); `on_table`: the true objects on the table now.
    Returns {"switches", "phantoms", "losses", "now" (true name -> id), "detail": [...]},
    updating `seen_phantoms` (ids counted as phantoms already)."""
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
            losses += 1
            detail.append(f"lost {name} (was {old})")
        elif now[name] != old:
            switches += 1
            detail.append(f"id switch: {name} {old} -> {now[name]}")
    keep = {n: t for n, t in prev.items() if n in on_table and n not in now}   # lost ones keep their old id
    keep.update(now)
    return {"switches": switches, "phantoms": phantoms, "losses": losses, "now": keep, "detail": detail}


def episode_tracking(scene: str, seed: int, planner: str, steps: int = STEPS) -> dict:
    """One Drake episode, auto, scored step by step (module docstring)."""
    from sessions.setup import open_episode, planner_params

    t0 = time.process_time()
    episode = open_episode(env="drake", source=scene, planner=planner, params=planner_params(planner, None),
                           seed=seed, steps=steps)
    totals = {"switches": 0, "phantoms": 0, "losses": 0}
    detail: list[str] = []
    seen: set = set()
    with episode:
        env = episode.env

        def score(step):
            truth = env.sim.ground_truth()
            on_table = {o.name for o in truth if o.location == "table"}
            s = score_step(state["prev"], env.track_truth(truth), on_table, seen)
            for k in totals:
                totals[k] += s[k]
            detail.extend(f"step {step}: {d}" for d in s["detail"])
            state["prev"] = s["now"]

        state = {"prev": {}}
        score(0)
        episode.run_auto(on_step=lambda record: score(len(episode.records)))
    n = len(episode.records)
    return {"scene": scene, "seed": seed, "steps": n, **totals, "detail": detail,
            "actions": [str(r.action) for r in episode.records], "total_reward": float(episode.total_reward),
            "cpu_s": time.process_time() - t0}


def _per100(eps: list[dict]) -> dict:
    steps = sum(e["steps"] for e in eps)
    out = {"episodes": len(eps), "steps": steps}
    for k in ("switches", "phantoms", "losses"):
        n = sum(e[k] for e in eps)
        out[k] = n
        out[f"{k}_per_100"] = round(100.0 * n / steps, 2) if steps else None
    return out


def measure(*, scenes=DEFAULT_SCENES, seeds: int = DEFAULT_SEEDS, seed: int = 0, planner: str = "pomdp",
            progress=None) -> dict:
    t0 = time.perf_counter()
    load = list(os.getloadavg())
    episodes = []
    for scene in scenes:
        for k in range(seeds):
            episodes.append(episode_tracking(scene, seed + k, planner))
            if progress:
                e = episodes[-1]
                progress(f"{scene} seed {seed + k}: {e['steps']} steps, {e['switches']} switches, "
                         f"{e['phantoms']} phantoms, {e['losses']} losses")
    return {"planner": planner, "scenes": list(scenes), "seeds": seeds, "seed": seed, "steps": STEPS,
            "overall": _per100(episodes),
            "by_scene": {s: _per100([e for e in episodes if e["scene"] == s]) for s in scenes},
            "episodes": episodes, "load_average_start": load, "load_average_end": list(os.getloadavg()),
            "cpu_s": time.process_time(), "bench_s": time.perf_counter() - t0}


def run_bench(args) -> dict:
    import sys

    scenes = tuple(getattr(args, "scenes", None) or DEFAULT_SCENES)
    seeds = getattr(args, "seeds", None) or (1 if getattr(args, "quick", False) else DEFAULT_SEEDS)
    planners = getattr(args, "planners", None)
    planner = planners.split(",")[0].strip() if planners else "pomdp"
    return measure(scenes=scenes, seeds=seeds, seed=args.seed, planner=planner,
                   progress=lambda m: print(m, file=sys.stderr, flush=True))


def format_bench(r: dict) -> str:
    lines = [f"tracking in Drake episodes (`{r['planner']}`, {r['seeds']} seed{'s' if r['seeds'] != 1 else ''} a scene, "
             f"at most {r['steps']} steps; truth for the score only), per 100 steps:",
             f"{'scene':<14} {'steps':>5} {'switches':>9} {'phantoms':>9} {'losses':>7}"]
    for name, s in [*r["by_scene"].items(), ("all", r["overall"])]:
        lines.append(f"{name:<14} {s['steps']:>5} {s['switches_per_100']!s:>9} {s['phantoms_per_100']!s:>9} "
                     f"{s['losses_per_100']!s:>7}")
    for e in r["episodes"]:
        for d in e["detail"]:
            lines.append(f"  {e['scene']} seed {e['seed']} {d}")
    lines.append("target (issue 24): 0 per 100 steps, at most 1 in clutter")
    return "\n".join(lines)
