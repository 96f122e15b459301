"""The paper's robot experiments (section 4.2), in the Drake world: "Simple" vs POMDP (T = 3).

For each scene `robot-<i>` and each run r, both methods run one 10-step episode in a fresh
Drake world built with the same seed (common random numbers: the seed jitters the objects'
poses by about a millimetre and two degrees, like re-placing the objects by hand between
runs; the paper "reconstructed a scene after each run"). Every episode is recorded as a
session file. The result is a per-scene table of mean reward, a box plot of the reward per
method over all runs (the paper's figure), the two-sided Mann-Whitney U p-value over all
runs of each method, and the planning time per step of each method.

"Simple" is the heuristic without grasp history (the paper's "simple greedy approach");
`--simple heuristic-history` is accepted too. Seeds: run r of scene i gets the session seed
`SeedSequence([seed, i, r]).generate_state(1)[0] % 2**31`.

Jobs are independent processes (`--workers`, spawn start method, so each has its own Drake);
the result does not depend on the number of workers.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# The paper's per-scene means (model.md): Simple vs POMDP; Mann-Whitney U p = 0.00059.
PAPER_MEANS = {1: (-9.1, 11.6), 2: (-15.0, -4.0), 3: (0.0, 2.6), 4: (-10.0, -1.7)}
PAPER_P_VALUE = 0.00059
PAPER_PLAN_S = {"simple": 0.002, "pomdp": 2.6}


@dataclass(frozen=True)
class Job:
    scene: int
    run: int
    method: str          # "simple" | "pomdp"
    planner: str
    params: dict
    seed: int
    steps: int
    session: str
    env: str = "drake"
    source: str = ""     # scenario (drake) or world model (simulated); default robot-<scene>


def run_seed(seed: int, scene: int, run: int) -> int:
    import numpy as np

    return int(np.random.SeedSequence([seed, scene, run]).generate_state(1)[0] % 2**31)


def make_jobs(scenes: list[int], runs: int, out: Path, *, seed: int = 0, steps: int = 10,
              simple: str = "heuristic", horizon: int = 3, width: int | None = None,
              env: str = "drake", source: str = "robot-{scene}") -> list[Job]:
    from sessions.setup import planner_params

    methods = [("simple", simple, planner_params(simple)),
               ("pomdp", "pomdp", planner_params("pomdp", horizon, width))]
    jobs = []
    for scene in scenes:
        for run in range(runs):
            s = run_seed(seed, scene, run)
            for method, planner, params in methods:
                session = out / "sessions" / f"robot-{scene}_{method}_run{run + 1}.mcap"
                jobs.append(Job(scene, run, method, planner, params, s, steps, str(session), env,
                                source.format(scene=scene)))
    return jobs


def run_job(job: Job) -> dict:
    """One recorded episode; returns its reward, steps, faults and timings.

    An episode that stops with an error (a bug or a broken world model, not a fault the
    episode recovers from) is returned with `error` set and its reward None; the analysis
    leaves it out and the table says how many runs failed - an experiment of an hour is not
    thrown away for one run, and no failed run is counted as a result.
    """
    try:
        return _run_job(job)
    except Exception as exc:  # noqa: BLE001 - reported in the results, never hidden
        import traceback

        return {"scene": job.scene, "run": job.run + 1, "method": job.method,
                "planner": job.planner, "params": job.params, "seed": job.seed,
                "session": job.session, "total_reward": None, "steps": 0,
                "plan_s_per_step": [], "wall_s": 0.0,
                "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=8)}


def _run_job(job: Job) -> dict:
    from sessions.setup import open_episode

    t0 = time.perf_counter()
    episode = open_episode(env=job.env, source=job.source, planner=job.planner, params=job.params,
                           seed=job.seed, steps=job.steps, record=job.session, force=True,
                           command=f"dishbot experiment robot (scene {job.scene}, run {job.run + 1})")
    # force: the experiment owns its --out folder and rewrites its sessions on a rerun
    with episode:
        episode.run_auto()
    timing = episode.timing_totals()
    plan_per_step = [r.timing.get("plan_s", 0.0) + r.timing.get("update_s", 0.0)
                     for r in episode.records]
    return {
        "scene": job.scene, "run": job.run + 1, "method": job.method, "planner": job.planner,
        "params": job.params, "seed": job.seed, "session": job.session,
        "total_reward": episode.total_reward,
        "steps": len(episode.records),
        "actions": [str(r.action) for r in episode.records],
        "faults": [r.fault for r in episode.records if r.fault],
        "final": episode.final_summary(),
        "plan_s_per_step": plan_per_step,
        "timing_s": timing,
        "timing_init_s": dict(getattr(episode.env, "init_timing", {}) or {}),
        "wall_s": time.perf_counter() - t0,
    }


def _run_jobs(jobs: list[Job], workers: int, progress) -> list[dict]:
    if workers <= 1:
        out = []
        for job in jobs:
            out.append(run_job(job))
            progress(out[-1])
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    results: dict[int, dict] = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
        from concurrent.futures import as_completed

        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
            progress(results[futures[fut]])
    return [results[i] for i in range(len(jobs))]


def analyse(results: list[dict], scenes: list[int]) -> dict:
    """Per-scene means, the Mann-Whitney U test, planning times per step."""
    import numpy as np
    from scipy.stats import mannwhitneyu

    failed = [r for r in results if r.get("error")]
    results = [r for r in results if not r.get("error")]

    def rewards(method, scene=None):
        return [r["total_reward"] for r in results
                if r["method"] == method and (scene is None or r["scene"] == scene)]

    table = []
    for scene in scenes:
        s, p = rewards("simple", scene), rewards("pomdp", scene)
        paper = PAPER_MEANS.get(scene)
        table.append({
            "scene": scene,
            "simple_mean": float(np.mean(s)) if s else float("nan"),
            "pomdp_mean": float(np.mean(p)) if p else float("nan"),
            "simple_runs": len(s), "pomdp_runs": len(p),
            "simple_rewards": s, "pomdp_rewards": p,
            "paper_simple": paper[0] if paper else None, "paper_pomdp": paper[1] if paper else None,
        })
    s_all, p_all = rewards("simple"), rewards("pomdp")
    if len(s_all) and len(p_all) and len(set(s_all) | set(p_all)) > 1:
        test = mannwhitneyu(p_all, s_all, alternative="two-sided")
        u, pvalue = float(test.statistic), float(test.pvalue)
    else:
        u, pvalue = float("nan"), 1.0
    plan = {}
    for method in ("simple", "pomdp"):
        per_step = [t for r in results if r["method"] == method for t in r["plan_s_per_step"]]
        plan[method] = {"mean_s": float(np.mean(per_step)) if per_step else float("nan"),
                        "median_s": float(np.median(per_step)) if per_step else float("nan"),
                        "max_s": float(np.max(per_step)) if per_step else float("nan"),
                        "paper_s": PAPER_PLAN_S[method]}
    return {
        "table": table,
        "overall": {"simple_mean": float(np.mean(s_all)) if s_all else float("nan"),
                    "pomdp_mean": float(np.mean(p_all)) if p_all else float("nan"),
                    "simple_runs": len(s_all), "pomdp_runs": len(p_all)},
        "mann_whitney": {"u": u, "p_value": pvalue, "alternative": "two-sided",
                         "paper_p_value": PAPER_P_VALUE},
        "plan_time_per_step": plan,
        "failed_runs": [{k: r[k] for k in ("scene", "run", "method", "session", "error")}
                        for r in failed],
    }


def box_plot(results: list[dict], scenes: list[int], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = [r for r in results if not r.get("error")]
    fig, (ax_all, ax_scene) = plt.subplots(1, 2, figsize=(10, 4.2),
                                           gridspec_kw={"width_ratios": [1, 2.2]})
    data = [[r["total_reward"] for r in results if r["method"] == m] for m in ("simple", "pomdp")]
    ax_all.boxplot(data, tick_labels=["Simple", "POMDP planning"])
    ax_all.set_ylabel("reward over the episode")
    ax_all.set_title("all scenes")
    positions, values, labels = [], [], []
    for k, scene in enumerate(scenes):
        for j, m in enumerate(("simple", "pomdp")):
            positions.append(3 * k + j + 1)
            values.append([r["total_reward"] for r in results if r["method"] == m and r["scene"] == scene])
            labels.append(f"#{scene}\n{'S' if m == 'simple' else 'P'}")
    ax_scene.boxplot(values, positions=positions, tick_labels=labels)
    ax_scene.set_title("per scene (S = Simple, P = POMDP)")
    for ax in (ax_all, ax_scene):
        ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.grid(axis="y", color="0.9")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _num(x, digits: int = 1) -> str:
    """A number for the table; "-" for none (no runs) or NaN."""
    if x is None or (isinstance(x, float) and x != x):
        return "-"
    return f"{x:.{digits}f}"


def table_markdown(analysis: dict) -> str:
    lines = ["| scene | Simple (here) | POMDP (here) | Simple (paper) | POMDP (paper) |",
             "| --- | ---: | ---: | ---: | ---: |"]
    for row in analysis["table"]:
        lines.append(f"| #{row['scene']} | {_num(row['simple_mean'])} | {_num(row['pomdp_mean'])} | "
                     f"{_num(row['paper_simple'])} | {_num(row['paper_pomdp'])} |")
    o = analysis["overall"]
    lines.append(f"| all | {_num(o['simple_mean'], 2)} | {_num(o['pomdp_mean'], 2)} | | |")
    if analysis.get("failed_runs"):
        lines.append("")
        lines.append(f"{len(analysis['failed_runs'])} runs stopped with an error and are left out:")
        for f in analysis["failed_runs"]:
            lines.append(f"- scene {f['scene']} run {f['run']} {f['method']}: {f['error']} ({f['session']})")
    mw = analysis["mann_whitney"]
    lines.append("")
    lines.append(f"Mann-Whitney U (two-sided, {o['simple_runs']} Simple and {o['pomdp_runs']} POMDP runs): "
                 f"U = {_num(mw['u'])}, p = {_num(mw['p_value'], 3) if mw['p_value'] is None else format(mw['p_value'], '.3g')} "
                 f"(paper: p = {mw['paper_p_value']})")
    pt = analysis["plan_time_per_step"]
    lines.append("")
    lines.append("Planning time per step (planner.choose + update): "
                 + "; ".join(f"{m}: mean {_num(None if v['mean_s'] is None else v['mean_s'] * 1000)} ms, "
                             f"median {_num(None if v['median_s'] is None else v['median_s'] * 1000)} ms, "
                             f"max {_num(None if v['max_s'] is None else v['max_s'] * 1000)} ms "
                             f"(paper {v['paper_s'] * 1000:g} ms)"
                             for m, v in pt.items()))
    return "\n".join(lines)


def run_experiment(args) -> dict:
    """`dishbot experiment robot`: run, analyse, write results.json, table.md, boxplot.png."""
    import sys

    from planning.errors import UsageError

    scenes = parse_scenes(args.scenes)
    if args.runs < 1:
        raise UsageError(f"--runs must be 1 or more (got {args.runs})")
    if args.workers < 1:
        raise UsageError(f"--workers must be 1 or more (got {args.workers})")
    out = Path(args.out)
    (out / "sessions").mkdir(parents=True, exist_ok=True)
    jobs = make_jobs(scenes, args.runs, out, seed=args.seed, steps=args.steps,
                     simple=args.simple, horizon=args.horizon)
    from scene.scenario import load_scenario

    for scene in scenes:
        load_scenario(f"robot-{scene}")  # a missing scene fails now, not after an hour
    t0 = time.perf_counter()
    done = [0]
    tty = sys.stderr.isatty()

    log = open(out / "progress.log", "w", encoding="utf-8")

    def progress(result: dict) -> None:
        done[0] += 1
        outcome = (f"ERROR {result['error']}" if result.get("error")
                   else f"reward {result['total_reward']:+.1f}")
        line = (f"[{done[0]}/{len(jobs)}] scene {result['scene']} run {result['run']} "
                f"{result['method']}: {outcome} "
                f"({result['steps']} steps, {result['wall_s']:.0f} s; "
                f"{time.perf_counter() - t0:.0f} s elapsed)")
        log.write(line + "\n")
        log.flush()
        if tty:
            print(line, file=sys.stderr, flush=True)

    try:
        results = _run_jobs(jobs, args.workers, progress)
    finally:
        log.close()
    analysis = analyse(results, scenes)
    summary = {
        "experiment": "robot",
        "settings": {"scenes": scenes, "runs": args.runs, "seed": args.seed, "steps": args.steps,
                     "simple": args.simple, "horizon": args.horizon, "workers": args.workers,
                     "env": "drake"},
        **analysis,
        "runs": results,
        "wall_s": time.perf_counter() - t0,
        "files": {"results": str(out / "results.json"), "table": str(out / "table.md"),
                  "boxplot": str(out / "boxplot.png"), "sessions": str(out / "sessions"),
                  "progress": str(out / "progress.log")},
    }
    from sessions.records import to_jsonable

    summary = to_jsonable(summary, "results")  # NaN (no runs) becomes null: strict JSON
    (out / "results.json").write_text(json.dumps(summary, indent=2, sort_keys=True))
    (out / "table.md").write_text(table_markdown(analysis) + "\n")
    box_plot(results, scenes, out / "boxplot.png",
             f"Robot experiment in simulation: {args.runs} runs per scene and method, "
             f"p = {analysis['mann_whitney']['p_value']:.3g}")
    return summary


def format_result(summary: dict) -> str:
    return (table_markdown(summary) + "\n\n"
            + "\n".join(f"{k}: {v}" for k, v in summary["files"].items())
            + f"\nwall time {summary['wall_s']:.0f} s")


def parse_scenes(text: str) -> list[int]:
    from planning.errors import UsageError

    try:
        scenes = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"--scenes: expected comma-separated scene numbers like 1,2,3,4, got {text!r}") from None
    if not scenes or any(s < 1 for s in scenes) or len(set(scenes)) != len(scenes):
        raise UsageError(f"--scenes: expected distinct scene numbers 1 or more, got {text!r}")
    return scenes


def default_workers() -> int:
    return max(1, min(2, (os.cpu_count() or 1)))
