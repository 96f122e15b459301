"""Ablation of the planner's search options on the section 4.1 simulated experiment (issue 16).

Runs `pomdp` T=3 (W=3, the default particles) on the captured configurations sim-1..sim-10 in
their default reward scenario, runs `--first`..`--first + --runs - 1`, with the experiment's
seeds (`run_seeds(0, r)`, the same random truths as `dishbot experiment simulated`), once per
variant, and appends one CSV row per episode to `--out`. Variants already in the file are
skipped (resume). Then prints each variant's paired difference against the reference variant
(default `old`) over the runs both have, with a bootstrap 95 % interval.

    .venv/bin/python scripts/search_ablation.py --variants old,new,new-iid --runs 10 --workers 2 \
        --out docs/search-ablation/runs.csv

A variant is a name from VARIANTS: keyword arguments of `PolicyGraphPlanner` for the whole
episode, or (for the `*-first` / `*-online` variants) one set for the first (offline) plan and
another for the online steps after it.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

OLD = dict(sampling="iid", eval_particles=0, alternatives=0, chains=1, final_particles=0)
NEW = dict(sampling="stratified", eval_particles=1000, alternatives=3, chains=2, final_particles=0)

# name -> (options of the first plan, options of the online steps)
VARIANTS: dict[str, tuple[dict, dict]] = {
    "old": (OLD, OLD),
    "new": (NEW, NEW),
    "new-iid": ({**NEW, "sampling": "iid"},) * 2,
    "new-noeval": ({**NEW, "eval_particles": 0},) * 2,  # (no evaluation: no alternatives, one chain)
    "new-noalt": ({**NEW, "alternatives": 0},) * 2,
    "new-1chain": ({**NEW, "chains": 1},) * 2,
    "new-first": (NEW, OLD),  # the new search in the first plan only
    "new-online": (OLD, NEW),  # ... in the online steps only
    "old+strat": ({**OLD, "sampling": "stratified"},) * 2,
    "old+eval": ({**OLD, "eval_particles": 1000},) * 2,
    "old+eval+alt": ({**OLD, "eval_particles": 1000, "alternatives": 3},) * 2,
    "old+eval+chains": ({**OLD, "eval_particles": 1000, "chains": 2},) * 2,
    "new-first-iid": ({**NEW, "sampling": "iid"}, OLD),
    "new-iid-online": (NEW, {**NEW, "sampling": "iid"}),  # stratified in the first plan only
    # new-iid + the offline plan's final root choice on 100 x particles (the default after issue 16's follow-up)
    "final": ({**NEW, "sampling": "iid", "final_particles": 20000, "refine_roots": 0, "race_batches": 1},) * 2,
    # final + the final choice's pinned refinement of the best 3 roots and racing (the default after issue 16's
    # second follow-up, planning/search.py)
    "race": ({**NEW, "sampling": "iid", "final_particles": 20000, "refine_roots": 3, "refine_rounds": 5,
              "race_batches": 8, "race_z": 2.0},) * 2,
}
COLUMNS = ["variant", "config", "run", "env_seed", "planner_seed", "total_reward", "n_steps",
           "actions", "first_plan_s", "online_plan_s_median"]


def run_one(task: tuple[str, str, int]) -> dict:
    from planning.experiments.simulated_spec import load_config
    from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
    from planning.seeds import run_seeds
    from planning.loop import play
    from planning.simulation import SimulatedEnvironment

    variant, config, run = task
    first, online = VARIANTS[variant]
    world = load_config(config.removeprefix("sim-")).world
    world = world.with_objects(world.objects, episode_steps=10, step=0)
    env_seed, planner_seed = run_seeds(0, run)
    env = SimulatedEnvironment(world, env_seed)
    planner = PolicyGraphPlanner(horizon=3, width=3, workers=1, **first)
    actions, plan_s = [], []
    for turn in play(env, planner, world, planner_seed):
        plan_s.append(turn.choose_s)
        if len(plan_s) == 1 and online is not first:  # the online steps' options from now on
            sampling = online["sampling"]
            planner.sampling, planner.stratified = sampling, sampling == "stratified"
            planner.eval_particles = online["eval_particles"]
            planner.alternatives = online["alternatives"]
            planner.chains = online["chains"]
        actions.append(str(turn.decision.action))
    return dict(variant=variant, config=config, run=run, env_seed=env_seed, planner_seed=planner_seed,
                total_reward=repr(float(env.total_reward)), n_steps=len(actions), actions=" ".join(actions),
                first_plan_s=f"{plan_s[0]:.4f}",
                online_plan_s_median=f"{float(np.median(plan_s[1:])) if len(plan_s) > 1 else 0.0:.4f}")


def load_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def paired(rows: list[dict], variant: str, reference: str, seed: int = 0) -> tuple[int, float, float, float]:
    by = {}
    for r in rows:
        by.setdefault(r["variant"], {})[(r["config"], int(r["run"]))] = float(r["total_reward"])
    a, b = by.get(variant, {}), by.get(reference, {})
    keys = sorted(set(a) & set(b))
    if not keys:
        return 0, float("nan"), float("nan"), float("nan")
    d = np.array([a[k] - b[k] for k in keys])
    rng = np.random.default_rng(seed)
    boot = d[rng.integers(0, len(d), size=(10000, len(d)))].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return len(d), float(d.mean()), float(lo), float(hi)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", required=True)
    p.add_argument("--configs", default="1,2,3,4,5,6,7,8,9,10")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--first", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--reference", default="old")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        print(f"--variants: unknown variant {bad[0]!r} (choose from {', '.join(VARIANTS)})", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = load_rows(args.out)
    done = {(r["variant"], r["config"], int(r["run"])) for r in rows}
    configs = [f"sim-{c.strip()}" for c in args.configs.split(",")]
    tasks = [(v, c, r) for v in variants for r in range(args.first, args.first + args.runs) for c in configs
             if (v, c, r) not in done]
    new_file = not args.out.exists()
    t0 = time.perf_counter()
    with args.out.open("a", newline="") as f, ProcessPoolExecutor(args.workers) as pool:
        w = csv.DictWriter(f, COLUMNS)
        if new_file:
            w.writeheader()
        for i, row in enumerate(pool.map(run_one, tasks, chunksize=1)):
            w.writerow(row)
            f.flush()
            rows.append({k: str(v) for k, v in row.items()})
            if (i + 1) % 20 == 0:
                print(f"{i + 1}/{len(tasks)} episodes, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(f"{len(tasks)} episodes in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    present = list(dict.fromkeys(r["variant"] for r in rows))
    print(f"| variant | runs | mean reward | paired difference vs {args.reference} [95 % bootstrap] |")
    print("| --- | ---: | ---: | --- |")
    for v in present:
        vals = [float(r["total_reward"]) for r in rows if r["variant"] == v]
        n, m, lo, hi = paired(rows, v, args.reference)
        print(f"| {v} | {len(vals)} | {np.mean(vals):.2f} | {m:+.2f} [{lo:+.2f}, {hi:+.2f}] (n={n}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
