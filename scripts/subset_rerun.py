"""The section 4.1 T = 3 configurations rerun with `pomdp` planner variants, paired.

    python -m scripts.subset_rerun '{"horizon": 3}'                       # the 300 stored truths vs the issue-16 rows
    python -m scripts.subset_rerun '{"horizon": 3, "method": "particles"}'
    python -m scripts.subset_rerun '{"horizon": 3, "direct": 1, "tie_break": false, "restart": false}'
    python -m scripts.subset_rerun '{"horizon": 3}' --against '{"horizon": 3, "method": "particles"}' --runs 30-130

Without `--runs`, the truths (configuration, environment and planner seeds) are the rows of
docs/search-ablation/runs.csv (`--stored`, default `final`: the issue-16 default planner) with
the reward scenarios of docs/experiments-simulated-t3-subset/runs.csv (10 configurations x runs
0-29), and the variant is paired against the stored rows (or against `--against`, rerun on the
same truths). With `--runs LO-HI`, the truths are runs LO..HI-1 of the experiment's seed 0
(`planning.seeds.run_seeds(0, r)`) on the ten configurations, the paper's rewards, and both
variants are run. Each episode runs in the simulated dynamics (`planning.simulation.run_episode`,
10 steps) with `make_planner("pomdp", **VARIANT)` (`"direct": 1`: `ExactPolicyGraphPlanner(**VARIANT)`,
for its switches).

Prints the means, the paired mean difference with its 95 % bootstrap interval **clustered by run**
(run r of every configuration faces the same seeds, so the runs are the independent draws:
`planning.stats.cluster_bootstrap_ci`), the unclustered interval beside it, and how many
episodes are identical. Numbers: docs/planner.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "wash_clean=-10 lift=-0.5"   # the paper's rewards (the T = 3 subset's scenario)


def _planner(variant: dict):
    from planning.planner import make_planner
    from planning.pomdp_planner import ExactPolicyGraphPlanner

    if variant.get("direct"):
        return ExactPolicyGraphPlanner(**{k: v for k, v in variant.items() if k != "direct"})
    return make_planner("pomdp", **variant)


def _truths(args) -> list[dict]:
    """(config, run, scenario, env_seed, planner_seed[, stored]) of every episode."""
    from planning.seeds import run_seeds

    if args.runs:
        lo, hi = (int(x) for x in args.runs.split("-"))
        return [{"config": f"sim-{c}", "run": r, "scenario": SCENARIO,
                 "env_seed": run_seeds(0, r)[0], "planner_seed": run_seeds(0, r)[1]}
                for r in range(lo, hi) for c in range(1, 11)]
    rows = [r for r in csv.DictReader(open(ROOT / "docs/search-ablation/runs.csv")) if r["variant"] == args.stored]
    scenario = {(r["config"], r["run"]): r["scenario"]
                for r in csv.DictReader(open(ROOT / "docs/experiments-simulated-t3-subset/runs.csv"))}
    return [{"config": r["config"], "run": int(r["run"]), "scenario": scenario[(r["config"], r["run"])],
             "env_seed": int(r["env_seed"]), "planner_seed": int(r["planner_seed"]),
             "stored": float(r["total_reward"])} for r in rows][: args.limit]


def main(argv: list[str]) -> int:
    from planning.experiments.simulated import _scenario_world, load_config
    from planning.pomdp_planner import warm
    from planning.simulation import run_episode
    from planning.stats import bootstrap_ci, cluster_bootstrap_ci

    ap = argparse.ArgumentParser(prog="python -m scripts.subset_rerun", description=__doc__.split("\n")[0])
    ap.add_argument("variant", type=json.loads, help="the pomdp planner's options, JSON")
    ap.add_argument("--against", type=json.loads, default=None, help="a second variant, rerun on the same truths")
    ap.add_argument("--stored", default="final", help="the stored rows' variant (docs/search-ablation/runs.csv)")
    ap.add_argument("--runs", default=None, help="LO-HI: new truths, runs LO..HI-1 of seed 0 (needs --against)")
    ap.add_argument("--limit", type=int, default=None, help="only the first N stored truths")
    args = ap.parse_args(argv)
    if args.runs and args.against is None:
        ap.error("--runs needs --against (there are no stored rows for new truths)")
    warm()
    a, b, runs = [], [], []
    for t in _truths(args):
        world = _scenario_world(load_config(t["config"].split("-")[1]), t["scenario"])
        a.append(run_episode(world, _planner(args.variant), t["env_seed"], t["planner_seed"], steps=10).total_reward)
        b.append(t["stored"] if args.against is None else
                 run_episode(world, _planner(args.against), t["env_seed"], t["planner_seed"], steps=10).total_reward)
        runs.append(t["run"])
    d = np.array(a) - np.array(b)
    m, lo, hi = cluster_bootstrap_ci(d, runs, seed=0)
    _, ulo, uhi = bootstrap_ci(d, seed=0)
    other = f"stored {args.stored}" if args.against is None else json.dumps(args.against)
    print(f"{json.dumps(args.variant)}: {len(d)} episodes ({len(set(runs))} runs), mean {np.mean(a):.2f} "
          f"against {other} {np.mean(b):.2f}: paired {m:+.2f} [{lo:+.2f}, {hi:+.2f}] clustered by run "
          f"([{ulo:+.2f}, {uhi:+.2f}] unclustered), {int((np.abs(d) < 1e-9).sum())} identical")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
