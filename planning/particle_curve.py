"""The particle-count curve: the `pomdp` planner's reward and step time against its particles.

    python -m planning.particle_curve --out docs/

For each world and particle count, `--runs` episodes in the simulated dynamics (section 4.1,
`planning.simulation.run_episode`, 10 steps, T = 3, W = 3). Run r of every particle count
uses the same truth and hidden grasp counts (`run_seeds(seed, r)`: common random numbers),
so besides the mean total reward with its bootstrap 95% interval the curve reports the
paired difference to the largest count, whose interval is much narrower. The online step
time at each count is measured afterwards in this process alone, as `dishbot bench
planner` does (`planning.bench.time_planner`: update + choose with a full look-ahead,
median), so the episodes' parallel workers do not inflate it.

Outputs in `--out`: `particles.csv` (one row per world and count), `particles.runs.csv`
(one row per run), `particles.png` and `particles.md` (the table, the command and the
recommendation). The episodes run on the experiment harness's executor
(`planning.harness.executors.execute`: this process or spawned workers); the runs file is the
curve's own store (the columns of docs/particles.runs.csv; `--resume` keeps its matching
rows). The rewards are deterministic for the seed whatever `--workers`; the times depend on
the machine.

Recommendation rule (stated in particles.md): the smallest count that no larger count beats,
on any world, by a paired difference that is both significant (95% interval above 0) and
relevant (mean gain above `MARGIN`, 0.5 reward), if its online step on eight-cups meets the
0.25 s target. Comparing with every larger count keeps a dip at one count (the curve is noisy
at 100 runs) from deciding; the margin keeps a tiny but significant gain on a small world
from forcing a much slower planner.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from planning.errors import DishbotError, UsageError
from planning.harness.executors import execute, executor_from_args
from planning.harness.provenance import source_sha
from planning.harness.report import save_figure
from planning.safeio import write_atomic
from planning.stats import bootstrap_ci
from planning.world import WorldModel, load_world, world_sha

DEFAULT_WORLDS = ("eight-cups", "worked-example")
DEFAULT_COUNTS = (10, 25, 50, 100, 200, 400)
TARGET_STEP_S = 0.25
MARGIN = 0.5  # largest mean loss in total reward against the largest count still accepted
CHUNK = 10  # runs per task


def _run_chunk(task: dict) -> list[dict]:
    """Runs `task['runs']` of one (world, particle count): total reward and steps per run."""
    from planning.planner import make_planner
    from planning.seeds import run_seeds
    from planning.simulation import run_episode

    world = WorldModel.from_json(task["world"], source=task["label"])
    out = []
    for r in task["runs"]:
        env_seed, plan_seed = run_seeds(task["seed"], r)
        planner = make_planner("pomdp", horizon=task["horizon"], width=task["width"], particles=task["particles"],
                               workers=1)
        res = run_episode(world, planner, env_seed, plan_seed, steps=task["steps"])
        out.append({"world": task["label"], "world_sha": task["world_sha"], "code_sha": task["code_sha"],
                    "particles": task["particles"],
                    "seed": task["seed"], "horizon": task["horizon"], "width": task["width"],
                    "episode_steps": task["steps"], "run": r,
                    "total_reward": float(res.total_reward), "steps": len(res.steps)})
    return out


def _ints(option: str, text: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"{option}: expected comma-separated whole numbers, got {text!r}") from None
    if not vals or any(v < 1 for v in vals):
        raise UsageError(f"{option}: expected whole numbers >= 1, got {text!r}")
    return tuple(sorted(set(vals)))


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m planning.particle_curve", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs", help="output directory (default docs/)")
    ap.add_argument("--worlds", default=",".join(DEFAULT_WORLDS), help="comma-separated world files or built-in names")
    ap.add_argument("--particles", default=",".join(map(str, DEFAULT_COUNTS)), help="particle counts")
    ap.add_argument("--runs", type=int, default=100, help="episodes per point (default 100)")
    ap.add_argument("--steps", type=int, default=10, help="episode steps (default 10)")
    ap.add_argument("--horizon", type=int, default=3)
    ap.add_argument("--width", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2, help="processes for the episodes (default 2)")
    ap.add_argument("--timing-steps", type=int, default=20, help="online steps timed per point (default 20)")
    ap.add_argument("--resume", action="store_true",
                    help="keep the runs already in OUT/particles.runs.csv that match these settings")
    ap.add_argument("--render", action="store_true",
                    help="only redraw particles.png and particles.md from OUT/particles.json")
    args = ap.parse_args(argv)
    args.counts = _ints("--particles", args.particles)
    for name in ("runs", "steps", "horizon", "width", "workers", "timing_steps"):
        if getattr(args, name) < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    args.world_list = [w.strip() for w in args.worlds.split(",") if w.strip()]
    if not args.world_list:
        raise UsageError("--worlds: expected at least one world")
    return args


RUN_FIELDS = ("world", "world_sha", "code_sha", "particles", "seed", "horizon", "width", "episode_steps", "run",
              "total_reward", "steps")


def _csv_text(fields, rows) -> str:
    """The CSV text (header and rows, csv's CRLF line ends) of dict rows."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _run_key(r: dict) -> tuple:
    return (str(r["world"]), str(r["world_sha"]), str(r["code_sha"]), int(r["particles"]), int(r["seed"]),
            int(r["horizon"]),
            int(r["width"]), int(r["episode_steps"]), int(r["run"]))


def _read_runs(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and set(RUN_FIELDS) - set(rows[0]):
        raise UsageError(f"{path}: not a particle-curve runs file (columns {sorted(rows[0])});"
                         " remove it or drop --resume")
    return [{**r, "particles": int(r["particles"]), "seed": int(r["seed"]), "horizon": int(r["horizon"]),
             "width": int(r["width"]), "episode_steps": int(r["episode_steps"]), "run": int(r["run"]),
             "total_reward": float(r["total_reward"]), "steps": int(r["steps"])} for r in rows]


def run_curve(args, log=lambda s: None) -> dict:
    from planning.bench import PLANNER_SOURCES, code_version, time_planner
    from planning.harness import Progress

    worlds = {}
    for item in args.world_list:
        w = load_world(item)
        worlds[w.name if not item.endswith(".json") else Path(item).stem] = w
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs_path = out / "particles.runs.csv"
    shas = {label: world_sha(w) for label, w in worlds.items()}
    import planning.pgi  # noqa: F401  loaded before the code hash is taken (checked again at the end)

    code_at_start = code_version(PLANNER_SOURCES)
    code_sha = source_sha([f"planning/{name}" for name in PLANNER_SOURCES])
    have = {_run_key(r): r for r in _read_runs(runs_path)} if args.resume else {}
    tasks = []
    for label, w in worlds.items():
        for p in args.counts:
            todo = [r for r in range(args.runs)
                    if (label, shas[label], code_sha, p, args.seed, args.horizon, args.width, args.steps, r)
                    not in have]
            for i in range(0, len(todo), CHUNK):
                tasks.append({"label": label, "world": w.to_json(), "world_sha": shas[label], "code_sha": code_sha,
                              "particles": p,
                              "seed": args.seed, "runs": todo[i:i + CHUNK], "horizon": args.horizon,
                              "width": args.width, "steps": args.steps, "cost": p * len(w.objects)})
    tasks.sort(key=lambda t: -t["cost"])  # the longest first: the workers finish together
    log(f"{sum(len(t['runs']) for t in tasks)} runs to do, {len(have)} kept from {runs_path}")
    # the runs file is appended to as chunks finish, so an interrupted curve resumes (--resume)
    write_atomic(runs_path, _csv_text(RUN_FIELDS, have.values()), what="the runs")
    bar = Progress(len(tasks), "episodes")
    t0 = time.perf_counter()

    def keep(res):
        with runs_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=RUN_FIELDS).writerows(res)
        for r in res:
            have[_run_key(r)] = r
        bar.advance()
        log(f"  {len(have)} runs done, {time.perf_counter() - t0:.0f} s")

    # the experiment harness's executor: this process (1 worker) or spawned processes, each
    # chunk's rows a pure function of the chunk (the runs file is rewritten sorted at the end)
    for res in execute(_run_chunk, tasks, executor_from_args("local", args.workers, None)):
        keep(res)
    bar.close()
    episodes_s = time.perf_counter() - t0
    log(f"episodes: {len(have)} in {episodes_s:.0f} s")

    timing = {}
    load_before = os.getloadavg()
    t1 = time.perf_counter()
    for label, w in worlds.items():
        for p in args.counts:
            tm = time_planner("pomdp", w, dict(horizon=args.horizon, width=args.width, particles=p),
                              args.timing_steps, args.seed, full_horizon=args.horizon)
            timing[label, p] = tm
    load_after = os.getloadavg()
    log(f"timing done in {time.perf_counter() - t1:.0f} s")

    rows = sorted((r for r in have.values() if r["seed"] == args.seed and r["horizon"] == args.horizon
                   and r["width"] == args.width and r["episode_steps"] == args.steps
                   and r["world"] in worlds and r["world_sha"] == shas[r["world"]] and r["code_sha"] == code_sha
                   and r["particles"] in args.counts and r["run"] < args.runs),
                  key=lambda r: (r["world"], r["particles"], r["run"]))
    points = []
    for label in worlds:
        ref = max(args.counts)
        ref_r = {r["run"]: r["total_reward"] for r in rows if r["world"] == label and r["particles"] == ref}
        for p in args.counts:
            mine = {r["run"]: r["total_reward"] for r in rows if r["world"] == label and r["particles"] == p}
            vals = np.array([mine[k] for k in sorted(mine)])
            mean, lo, hi = bootstrap_ci(vals, seed=args.seed)
            diff = np.array([mine[k] - ref_r[k] for k in sorted(mine)])
            dm, dlo, dhi = bootstrap_ci(diff, seed=args.seed)
            tm = timing[label, p]
            points.append({"world": label, "particles": p, "runs": len(vals), "mean": mean, "ci_low": lo, "ci_high": hi,
                           "diff_vs_max": dm, "diff_ci_low": dlo, "diff_ci_high": dhi,
                           "mean_steps": float(np.mean([r["steps"] for r in rows
                                                        if r["world"] == label and r["particles"] == p])),
                           "online_step_s_median": tm["online_step_s_median"], "offline_init_s": tm["offline_init_s"],
                           "timed_steps": len(tm["online_step_s"])})
    pairs = pairwise(rows, list(worlds), args.counts, args.seed)
    rec = recommend(pairs, points, list(worlds), args.counts)
    code_at_end = code_version(PLANNER_SOURCES)
    if code_at_end != code_at_start:
        log(f"warning: planner sources changed during the run (start {code_at_start}, end {code_at_end});"
            " the results are those of the version at the start")
    return {"code": code_at_start, "code_changed_during_run": code_at_end != code_at_start, "pairs": pairs,
            "points": points, "rows": rows, "recommended": rec, "episodes_s": episodes_s,
            "load_average_during_timing": [round(x, 2) for x in (*load_before, *load_after)],
            "worlds": list(worlds), "args": {k: getattr(args, k) for k in
                                             ("runs", "steps", "horizon", "width", "seed", "workers", "timing_steps")},
            "counts": list(args.counts)}


def pairwise(rows: list[dict], worlds: list[str], counts, seed: int) -> list[dict]:
    """Paired differences (bootstrap 95% interval) of every larger count Q over every count P, per world."""
    out = []
    for label in worlds:
        by = {}
        for r in rows:
            if r["world"] == label:
                by.setdefault(int(r["particles"]), {})[int(r["run"])] = float(r["total_reward"])
        cs = sorted(c for c in counts if c in by)
        for i, p in enumerate(cs):
            for q in cs[i + 1:]:
                runs = sorted(set(by[p]) & set(by[q]))
                m, lo, hi = bootstrap_ci([by[q][k] - by[p][k] for k in runs], seed=seed)
                out.append({"world": label, "particles": p, "larger": q, "gain": m,
                            "gain_ci_low": lo, "gain_ci_high": hi})
    return out


def recommend(pairs: list[dict], points: list[dict], worlds: list[str], counts) -> int | None:
    """The smallest count that no larger count beats, on any world, by a difference that is both
    significant (paired 95% interval above 0) and relevant (mean gain above MARGIN); None if its
    online step on eight-cups (or the first world) misses the target."""
    counts = sorted(counts)
    rec = next(p for p in counts
               if not any(e["particles"] == p and e["gain_ci_low"] > 0 and e["gain"] > MARGIN for e in pairs))
    timed = "eight-cups" if "eight-cups" in worlds else worlds[0]
    step = next(e["online_step_s_median"] for e in points if e["world"] == timed and e["particles"] == rec)
    return rec if step is not None and step <= TARGET_STEP_S else None


def write_outputs(result: dict, out: Path, command: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    pts = result["points"]
    csv_path = out / "particles.csv"
    write_atomic(csv_path, _csv_text(list(pts[0]), pts), what="the curve")
    runs_path = out / "particles.runs.csv"
    # canonical order (the run appended as chunks finished)
    write_atomic(runs_path, _csv_text(RUN_FIELDS, result["rows"]), what="the runs")
    js = out / "particles.json"
    write_atomic(js, json.dumps({**{k: v for k, v in result.items() if k != "rows"}, "command": command},
                                indent=2, sort_keys=True) + "\n", what="the results")
    png = out / "particles.png"
    plot(result, png)
    md = out / "particles.md"
    write_atomic(md, markdown(result, command), what="the page")
    return [csv_path, runs_path, js, png, md]


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    worlds = result["worlds"]
    fig, axes = plt.subplots(1, len(worlds) + 1, figsize=(4.6 * (len(worlds) + 1), 3.8))
    for ax, label in zip(axes, worlds):
        e = [p for p in result["points"] if p["world"] == label]
        x = [p["particles"] for p in e]
        m = np.array([p["mean"] for p in e])
        err = np.array([[p["mean"] - p["ci_low"] for p in e], [p["ci_high"] - p["mean"] for p in e]])
        ax.errorbar(x, m, yerr=err, marker="o", capsize=3)
        ax.set_xscale("log")
        ax.set_xticks(x, [str(v) for v in x])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("particles")
        ax.set_ylabel("mean total reward (95% CI)")
        ax.set_title(f"{label} ({e[0]['runs']} runs / point)")
        ax.grid(alpha=0.3)
    ax = axes[-1]
    for label in worlds:
        e = [p for p in result["points"] if p["world"] == label and p["online_step_s_median"]]
        ax.plot([p["particles"] for p in e], [p["online_step_s_median"] for p in e], marker="o", label=label)
    ax.axhline(TARGET_STEP_S, color="grey", ls="--", lw=1, label=f"target {TARGET_STEP_S} s")
    ax.set_xscale("log")
    ax.set_ylim(0, None)
    ax.set_xticks(result["counts"], [str(v) for v in result["counts"]])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("particles")
    ax.set_ylabel("online step (s, median)")
    ax.set_title("online step time (T=3, W=3, 4 rounds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def markdown(result: dict, command: str) -> str:
    a = result["args"]
    lines = [
        "# Particle count of the `pomdp` planner",
        "",
        f"Mean total reward in the simulated dynamics (section 4.1) against the number of particles,"
        f" T = {a['horizon']}, W = {a['width']}, {a['steps']} steps, {a['runs']} seeded runs per point;"
        " run r of every count faces the same truth and hidden grasp counts (common random numbers),"
        " so the paired difference to the largest count is the sharper comparison. Intervals: bootstrap 95%"
        " (`planning.stats.bootstrap_ci`). Online step: `update` + `choose` with a full look-ahead,"
        f" median of {a['timing_steps']} steps measured alone in one process (as `dishbot bench planner`).",
        "",
        "Produced by:",
        "",
        "```",
        command,
        "```",
        "",
        f"(the episodes took {result['episodes_s']:.0f} s with {a['workers']} worker processes; the load average"
        f" (1, 5, 15 min) was {result['load_average_during_timing'][:3]} before and"
        f" {result['load_average_during_timing'][3:]} after the timing on this 2-core machine, shared with"
        " other work, so the step times are upper bounds; planner"
        " source sha256 prefixes: " + ", ".join(f"`{k}` {v}" for k, v in result["code"].items()) + ").",
        "",
        *(["**Warning: the planner's source files changed during this run; the results are those of the"
            " version loaded at its start (the hashes above).**", ""] if result.get("code_changed_during_run") else []),
        "![reward and step time against particles](particles.png)",
        "",
        "| world | particles | mean reward | 95% CI | difference to the largest count | 95% CI | mean steps | online step (s) | offline init (s) |",
        "| --- | ---: | ---: | --- | ---: | --- | ---: | ---: | ---: |",
    ]
    for p in result["points"]:
        st = "n/a" if p["online_step_s_median"] is None else f"{p['online_step_s_median']:.3f}"
        off = "n/a" if p["offline_init_s"] is None else f"{p['offline_init_s']:.3f}"
        lines.append(f"| {p['world']} | {p['particles']} | {p['mean']:.2f} | [{p['ci_low']:.2f}, {p['ci_high']:.2f}] |"
                     f" {p['diff_vs_max']:+.2f} | [{p['diff_ci_low']:+.2f}, {p['diff_ci_high']:+.2f}] | {p['mean_steps']:.1f} | {st} | {off} |")
    rec = result["recommended"]
    lines += [
        "",
        "## Recommendation",
        "",
        "Rule: the smallest count that no larger count beats, on any world, by a paired difference that is"
        f" both significant (95% interval above 0) and relevant (mean gain above {MARGIN} reward, a tenth of"
        " one dirty cup's penalty), provided its online step on eight-cups meets the"
        f" {TARGET_STEP_S} s target. Comparing with every larger count, not only the largest, keeps a dip at one"
        " count from deciding; the margin keeps tiny but significant gains on the small world from forcing"
        " a much slower planner.",
        "",
        "Significant gains of a larger count (paired, 95% interval above 0):",
        "",
        *([f"- {e['world']}: {e['larger']} over {e['particles']}: {e['gain']:+.2f}"
           f" [{e['gain_ci_low']:+.2f}, {e['gain_ci_high']:+.2f}]" for e in result.get("pairs", [])
           if e["gain_ci_low"] > 0] or ["- none"]),
        "",
        "Significant losses of a larger count (paired, 95% interval below 0; a dip the rule looks past when"
        " a smaller count is not beaten):",
        "",
        *([f"- {e['world']}: {e['larger']} under {e['particles']}: {e['gain']:+.2f}"
           f" [{e['gain_ci_low']:+.2f}, {e['gain_ci_high']:+.2f}]" for e in result.get("pairs", [])
           if e["gain_ci_high"] < 0] or ["- none"]),
        "",
        f"These are {len(result.get('pairs', []))} paired comparisons, each at 95%: about"
        f" {0.05 * len(result.get('pairs', [])):.1f} of them are expected to look significant by chance alone, so a"
        " single dip (or a single small gain) is weak evidence. Neighbouring counts differ by about 1 reward"
        " at most once the curve flattens, at the edge of what 100 paired runs resolve, so the choice between"
        " counts on the plateau rests on the step time as much as on the reward.",
        "",
        (f"Result of the rule: **{rec} particles**." if rec is not None else
         "Result of the rule: no count satisfies it."),
        "",
    ]
    return "\n".join(lines)


def render(out: Path) -> int:
    """Redraw the figure and the page from particles.json (after a change of their layout)."""
    path = out / "particles.json"
    if not path.exists():
        raise UsageError(f"{path}: no such file (run the curve first)")
    result = json.loads(path.read_text())
    rows = _read_runs(out / "particles.runs.csv")
    result["pairs"] = pairwise(rows, result["worlds"], result["counts"], result["args"]["seed"])
    result["recommended"] = recommend(result["pairs"], result["points"], result["worlds"], result["counts"])
    write_atomic(path, json.dumps(result, indent=2, sort_keys=True) + "\n", what="the results")
    plot(result, out / "particles.png")
    write_atomic(out / "particles.md", markdown(result, result["command"]), what="the page")
    print(f"wrote {out / 'particles.png'}, {out / 'particles.md'}")
    return 0


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        if args.render:
            return render(Path(args.out))
        result = run_curve(args, log=lambda s: print(s, file=sys.stderr, flush=True))
        cmd = "python -m planning.particle_curve " + " ".join(sys.argv[1:] if argv is None else argv)
        paths = write_outputs(result, Path(args.out), cmd.strip())
    except DishbotError as exc:
        print(f"particle_curve: error: {exc}", file=sys.stderr)
        return 2
    for p in result["points"]:
        st = p["online_step_s_median"]
        print(f"{p['world']:>20} P={p['particles']:4d}  reward {p['mean']:6.2f} [{p['ci_low']:6.2f}, {p['ci_high']:6.2f}]"
              f"  diff {p['diff_vs_max']:+5.2f} [{p['diff_ci_low']:+5.2f}, {p['diff_ci_high']:+5.2f}]"
              f"  step {'n/a' if st is None else f'{st:.3f} s'}")
    print(f"recommended DEFAULT_PARTICLES: {result['recommended']}")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
