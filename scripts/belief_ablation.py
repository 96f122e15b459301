"""What each change of the exact search contributes, on the corpus of beliefs the robot met.

    python -m scripts.belief_ablation [--limit N] [--seeds S] [--json]

Runs the exact policy-graph improvement (planning/pgi_exact.py, T = 3, W = 5, 10 rounds with
patience 2, as the `pomdp` planner's first plan) with parts of it switched off, on every belief of
planning/corpora/drake-beliefs.json, and counts the first actions that are optimal against the
exact oracle (the bench's cache, planning/corpora/drake-beliefs.exact.json):

- `paper`: the paper's round on the exact belief: a random first graph, node improvement, random
  re-seeding of unused nodes - no split edges, no joint moves;
- `no-reseed`: the same without re-seeding;
- `heuristic`: the first graph is the heuristic's plan (no re-seeding, no splits, no joint moves);
- `heuristic+reseed`: and re-seeding;
- `+split`: and free nodes given to the edges that gain most from a node of their own;
- `default`: and joint moves of a node with free nodes below it (the planner's search).

Root-action values pinned per action (what the console shows) are not part of the first action
and not run here. Numbers go to docs/planner.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

VARIANTS = {
    "paper": dict(start="random", reseed=True, split=False, joint=False),
    "no-reseed": dict(start="random", reseed=False, split=False, joint=False),
    "heuristic": dict(start="heuristic", reseed=False, split=False, joint=False),
    "heuristic+reseed": dict(start="heuristic", reseed=True, split=False, joint=False),
    "+split": dict(start="heuristic", reseed=True, split=True, joint=False),
    "default": dict(start="heuristic", reseed=True, split=True, joint=True),
}
HORIZON, WIDTH, ROUNDS, PATIENCE = 3, 5, 10, 2


def first_action(world, variant: dict, seed: int) -> str:
    from planning import pgi_exact as X
    from planning.belief_tree import root_belief
    from planning.policy_graph import PolicyGraph
    from planning.pomdp import CupsPOMDP

    model = CupsPOMDP(world)
    root = root_belief(model, world)
    rng = np.random.default_rng(seed)
    legal = np.nonzero(model.legal_mask(root.on[0]))[0]
    if variant["start"] == "random":
        graph = PolicyGraph.random(model, HORIZON, WIDTH, rng, action_pool=legal)
    else:
        graph = X.policy_graph_of(model, root, HORIZON, WIDTH, X.heuristic_policy(model))
    X.refine(model, graph, root, ROUNDS, rng if variant["reseed"] else None, patience=PATIENCE,
             split=variant["split"], joint=variant["joint"])
    return str(model.action(graph.root_action))


def main(argv=None) -> int:
    from planning import belief_bench as bb
    from planning.pomdp_planner import warm
    from planning.world import WorldModel

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=int, default=None, help="an evenly spread slice of N beliefs")
    ap.add_argument("--seeds", type=int, default=3, help="search seeds per belief (default 3)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    warm()
    beliefs = bb.select(bb.load_corpus()["beliefs"], args.limit)
    cache = bb.load_oracle()
    out = {name: {"plans": 0, "optimal": 0, "regret": 0.0, "cpu_s": 0.0} for name in VARIANTS}
    skipped = 0
    for b in beliefs:
        sol = cache.get(bb.belief_key(b["world"], HORIZON))
        if not sol or not sol.get("solved"):
            skipped += 1
            continue
        world = WorldModel.from_json(b["world"])
        q, vstar = sol["q"], sol["value"]
        for name, variant in VARIANTS.items():
            for seed in range(args.seeds):
                t0 = time.process_time()
                a = first_action(world, variant, seed)
                d = out[name]
                d["cpu_s"] += time.process_time() - t0
                rg = max(0.0, vstar - q[a])
                d["plans"] += 1
                d["optimal"] += rg <= bb.TOL
                d["regret"] += rg
    for d in out.values():
        d["optimal_share"] = d["optimal"] / d["plans"] if d["plans"] else None
        d["mean_regret"] = d["regret"] / d["plans"] if d["plans"] else None
        d["cpu_ms_per_plan"] = 1000 * d["cpu_s"] / d["plans"] if d["plans"] else None
    result = {"beliefs": len(beliefs) - skipped, "not_in_oracle_cache": skipped, "seeds": args.seeds,
              "horizon": HORIZON, "width": WIDTH, "variants": out}
    if args.json:
        print(json.dumps(result, indent=2, sort_keys=True))
    else:
        print(f"{result['beliefs']} beliefs x {args.seeds} seeds, T = {HORIZON}, W = {WIDTH} "
              f"({skipped} not in the oracle cache, skipped)")
        print("variant            | optimal first actions | mean regret | CPU per plan")
        if not result["beliefs"]:
            print("no belief has a cached exact solution: run `dishbot bench beliefs` first (it fills the cache)")
            return 1
        for name, d in out.items():
            print(f"{name:<18} | {d['optimal_share']:>21.1%} | {d['mean_regret']:>11.4f} | {d['cpu_ms_per_plan']:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
