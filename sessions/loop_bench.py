"""`dishbot bench loop`: the planner's decision time where the user meets it - in Drake episodes.

Runs `dishbot run SCENE --auto` episodes (the default scenes robot-1 .. robot-4, seeds --seed ..
--seed+N-1, the Drake world with its camera and perception) and times every decision as
`run --json` does (`sessions.episode.decision_times`: the planner's `choose()` plus the `update`
after the step before it, wall seconds). Reported per scene and over all: the median, the 95th
percentile and the maximum; the first decision of an episode (a fresh plan on the initial
belief) apart from the later ones (the graph of the step before, shifted and improved), and how
many later decisions rebuilt their graph (only when the object set changed). The machine's load
is recorded beside the numbers: time it on an idle machine.
"""

from __future__ import annotations

import os
import time

import numpy as np

DEFAULT_SCENES = ("robot-1", "robot-2", "robot-3", "robot-4")
DEFAULT_SEEDS = 3
STEPS = 10
TARGETS = {"median_s": 0.100, "p95_s": 0.300}


def _stats(xs: list[float]) -> dict:
    if not xs:
        return {"n": 0, "median_s": None, "p95_s": None, "max_s": None}
    return {"n": len(xs), "median_s": float(np.median(xs)), "p95_s": float(np.percentile(xs, 95)),
            "max_s": float(max(xs))}


def episode_decisions(scene: str, seed: int, planner: str, horizon: int | None) -> dict:
    """One Drake episode, auto: its decision times and whether each later decision rebuilt the graph."""
    from sessions.episode import decision_times
    from sessions.setup import open_episode, planner_params

    episode = open_episode(env="drake", source=scene, planner=planner, params=planner_params(planner, horizon),
                           seed=seed, steps=STEPS)
    with episode:
        episode.run_auto()
    times = decision_times(episode.records)["s"]
    rebuilt = [bool(((r.decision or {}).get("info") or {}).get("rebuilt")) for r in episode.records]
    return {"scene": scene, "seed": seed, "s": times, "rebuilt": rebuilt,
            "actions": [str(r.action) for r in episode.records], "total_reward": float(episode.total_reward)}


def measure(*, scenes=DEFAULT_SCENES, seeds: int = DEFAULT_SEEDS, seed: int = 0, planner: str = "pomdp",
            horizon: int | None = None, progress=None) -> dict:
    t0 = time.perf_counter()
    load = list(os.getloadavg())
    episodes = []
    for scene in scenes:
        for k in range(seeds):
            episodes.append(episode_decisions(scene, seed + k, planner, horizon))
            if progress:
                progress(f"{scene} seed {seed + k}: {len(episodes[-1]['s'])} decisions")

    def summary(eps):
        first = [e["s"][0] for e in eps if e["s"]]
        later = [t for e in eps for t in e["s"][1:]]
        rebuilt = sum(sum(e["rebuilt"][1:]) for e in eps)
        return {**_stats([t for e in eps for t in e["s"]]), "episodes": len(eps), "first": _stats(first),
                "later": _stats(later), "later_rebuilt": int(rebuilt)}

    overall = summary(episodes)
    return {"planner": planner, "horizon": horizon, "scenes": list(scenes), "seeds": seeds, "seed": seed,
            "steps": STEPS, "overall": overall, "by_scene": {s: summary([e for e in episodes if e["scene"] == s])
                                                             for s in scenes},
            "targets": TARGETS, "meets_targets": bool(overall["n"]) and all(
                overall[k] <= v for k, v in TARGETS.items()),
            "episodes": episodes, "load_average_start": load, "load_average_end": list(os.getloadavg()),
            "machine": {"cpus": os.cpu_count()}, "bench_s": time.perf_counter() - t0}


def run_bench(args) -> dict:
    from planning.pomdp_planner import warm

    warm()  # the kernels compiled (or loaded from their cache) before the first timed decision
    scenes = tuple(getattr(args, "scenes", None) or DEFAULT_SCENES)
    seeds = getattr(args, "seeds", None) or (1 if getattr(args, "quick", False) else DEFAULT_SEEDS)
    planners = getattr(args, "planners", None)
    planner = planners.split(",")[0].strip() if planners else "pomdp"
    return measure(scenes=scenes, seeds=seeds, seed=args.seed, planner=planner, horizon=getattr(args, "horizon", None))


def format_bench(r: dict) -> str:
    def ms(x):
        return "-" if x is None else f"{1000 * x:.0f}"

    lines = [f"decision time of `{r['planner']}` in Drake episodes ({r['seeds']} seed{'s' if r['seeds'] != 1 else ''} a scene, at most "
             f"{r['steps']} steps; load {r['load_average_start'][0]:.1f} at the start), milliseconds:",
             f"{'scene':<12} {'decisions':>9} {'median':>7} {'p95':>6} {'max':>6}   {'first':>6} {'later':>6} "
             f"{'rebuilt':>8}"]
    for name, s in [*r["by_scene"].items(), ("all", r["overall"])]:
        lines.append(f"{name:<12} {s['n']:>9} {ms(s['median_s']):>7} {ms(s['p95_s']):>6} {ms(s['max_s']):>6}   "
                     f"{ms(s['first']['median_s']):>6} {ms(s['later']['median_s']):>6} "
                     f"{s['later_rebuilt']:>4}/{s['later']['n']:<3}")
    t = r["targets"]
    lines.append(f"targets: median <= {1000 * t['median_s']:.0f} ms, p95 <= {1000 * t['p95_s']:.0f} ms on an idle "
                 f"machine: {'met' if r['meets_targets'] else 'NOT met'}; first = the fresh plan of an episode, "
                 f"later = the graph shifted and improved (rebuilt only when the object set changed)")
    return "\n".join(lines)
