"""The section 4.1 T = 3 subset's 300 truths rerun with a `pomdp` planner variant, paired against stored rows.

    python -m scripts.subset_rerun '{"horizon": 3}' [VARIANT_OF_THE_STORED_ROWS] [LIMIT]
    python -m scripts.subset_rerun '{"horizon": 3, "method": "particles"}'
    python -m scripts.subset_rerun '{"horizon": 3, "direct": 1, "tie_break": false, "restart": false}'

The truths (configuration, reward scenario, environment and planner seeds) are the rows of
docs/search-ablation/runs.csv (default: the `final` variant, the issue-16 default planner) with
the reward scenarios of docs/experiments-simulated-t3-subset/runs.csv; each episode runs in the
simulated dynamics (`planning.simulation.run_episode`, 10 steps) with `make_planner("pomdp",
**VARIANT)` (`"direct": 1`: `ExactPolicyGraphPlanner(**VARIANT)`, for its switches). Prints the
mean, the stored rows' mean, the paired mean difference with its bootstrap 95 % interval, and
how many runs are identical. Numbers: docs/planner.md.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str]) -> int:
    from planning.experiments.simulated import _scenario_world, load_config
    from planning.planner import make_planner
    from planning.pomdp_planner import ExactPolicyGraphPlanner, warm
    from planning.simulation import run_episode

    if not argv:
        print(__doc__)
        return 2
    variant = json.loads(argv[0])
    ref = argv[1] if len(argv) > 1 else "final"
    limit = int(argv[2]) if len(argv) > 2 else None
    warm()
    rows = [r for r in csv.DictReader(open(ROOT / "docs/search-ablation/runs.csv")) if r["variant"] == ref][:limit]
    scenario = {(r["config"], r["run"]): r["scenario"]
                for r in csv.DictReader(open(ROOT / "docs/experiments-simulated-t3-subset/runs.csv"))}
    diffs, rewards = [], []
    for r in rows:
        world = _scenario_world(load_config(r["config"].split("-")[1]), scenario[(r["config"], r["run"])])
        if variant.get("direct"):
            planner = ExactPolicyGraphPlanner(**{k: v for k, v in variant.items() if k != "direct"})
        else:
            planner = make_planner("pomdp", **variant)
        res = run_episode(world, planner, int(r["env_seed"]), int(r["planner_seed"]), steps=10)
        rewards.append(res.total_reward)
        diffs.append(res.total_reward - float(r["total_reward"]))
    d = np.array(diffs)
    rng = np.random.default_rng(0)
    boot = [rng.choice(d, len(d)).mean() for _ in range(4000)]
    print(f"{variant}: {len(d)} runs, mean {np.mean(rewards):.2f} (stored {ref}: {np.mean(rewards) - d.mean():.2f}), "
          f"paired {d.mean():+.2f} [{np.percentile(boot, 2.5):.2f}, {np.percentile(boot, 97.5):.2f}], "
          f"{int((np.abs(d) < 1e-9).sum())} identical")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
