"""Where two `pomdp` variants part on the section 4.1 T = 3 subset, and whether the exact
values could tell their choices apart.

    python -m scripts.subset_divergence                      # the default against the particle method
    python -m scripts.subset_divergence '{"horizon": 3}' '{"horizon": 3, "method": "particles"}' [LIMIT]

On each of the 300 stored truths (scripts/subset_rerun.py) both variants play the episode with
the same seeds; at the first decision where their actions differ (before it the two episodes
are the same, seeds and all), the belief is solved exactly (`planning.exact.solve_factored`,
T = min(3, steps left)) and the two chosen actions' values compared. Prints how many episodes
part, how many of those first differences are exact ties (values within 1e-9: the model cannot
tell the two actions apart, e.g. two interchangeable cups), and the mean episode-reward
difference B - A on tied and on untied partings. A reward difference that comes from tied
partings is luck of the truth draw, not planning: over many truths it averages out.
Numbers: docs/planner.md.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def _play(world, variant: dict, env_seed: int, planner_seed: int):
    from planning.simulation import SimulatedEnvironment, play
    from scripts.subset_rerun import _planner

    env = SimulatedEnvironment(world, env_seed)
    steps = [(str(t.decision.action), t.now or world) for t in play(env, _planner(variant), world, planner_seed)]
    return env.total_reward, steps


def main(argv: list[str]) -> int:
    from planning.exact import solve_factored
    from planning.experiments.simulated import _scenario_world, load_config
    from planning.pomdp import CupsPOMDP
    from planning.pomdp_planner import warm
    from planning.stats import cluster_bootstrap_ci
    from scripts.subset_rerun import _truths

    a = json.loads(argv[0]) if argv else {"horizon": 3}
    b = json.loads(argv[1]) if len(argv) > 1 else {"horizon": 3, "method": "particles"}
    limit = int(argv[2]) if len(argv) > 2 else None
    warm()

    class Args:
        runs, stored = None, "final"
    Args.limit = limit
    tied, untied, diffs, runs = [], [], [], []
    for t in _truths(Args):
        world = _scenario_world(load_config(t["config"].split("-")[1]), t["scenario"])
        world = world.with_objects(world.objects, episode_steps=10, step=0)
        ra, sa = _play(world, a, t["env_seed"], t["planner_seed"])
        rb, sb = _play(world, b, t["env_seed"], t["planner_seed"])
        diffs.append(rb - ra)
        runs.append(t["run"])
        k = next((i for i, (x, y) in enumerate(zip(sa, sb)) if x[0] != y[0]), None)
        if k is None:
            continue
        now = sa[k][1]
        model = CupsPOMDP(now)
        q = {str(model.action(i)): v for i, v in solve_factored(now, min(3, now.steps_left)).q.items()}
        (tied if abs(q[sa[k][0]] - q[sb[k][0]]) < 1e-9 else untied).append(rb - ra)
    d = np.array(diffs)
    m, lo, hi = cluster_bootstrap_ci(d, runs, seed=0)
    print(f"B {json.dumps(b)} - A {json.dumps(a)} over {len(d)} episodes: {m:+.2f} [{lo:+.2f}, {hi:+.2f}] "
          f"(clustered by run); {len(tied) + len(untied)} episodes part")
    print(f"  first difference an exact tie: {len(tied)} episodes, mean B - A {np.mean(tied) if tied else 0:+.2f}")
    print(f"  first difference not a tie:    {len(untied)} episodes, mean B - A {np.mean(untied) if untied else 0:+.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
