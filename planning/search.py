"""The offline plan's final root choice (issue 16): the last step of `PolicyGraphPlanner`'s
planning after a reset or a rebuild, around the paper's improvement rounds (which it does not
change). The online step never runs it.

1. Candidates: the kept graph and, for every legal root action, the graph with that root and its
   best edges to the next layer (`root_candidates` on the evaluation set, as the backward pass
   chooses them), all valued on one fresh set of `final_particles` samples with common random
   numbers (a paired comparison).
2. Refinement (`refine_roots`, `refine_rounds`): the layers below the root were built for the
   root chosen, so the graph with another root and those layers can look much worse than that
   root is ("the lower layers do not support the optimal root"). For each of the best
   `refine_roots` root actions on the fresh set (the kept graph's root included: its lower
   layers can be poor too), `refine_rounds` improvement rounds of the paper with the root pinned
   to that action (its own random stream, the planner's particles), from the best candidate with
   that root, build lower layers for it; the best graph of each such chain on the evaluation set
   joins the candidates.
3. Racing (`race_batches`, `race_z`): candidates whose paired difference to the best is
   significant (mean difference > race_z standard errors) drop out; while more than one is left,
   all that are left are valued on a further fresh batch of `final_particles` samples, up to
   `race_batches` batches in all. The best mean over the samples the survivors share is kept,
   the kept graph on ties. A near-tie (exact values 0.04 apart) is a coin flip on 20000 samples;
   paired batches resolve most of them, and clear choices stop after the first batch.

Every sample comes from a jump of the planner's random stream (`bit_generator.jumped()`), so the
planner's own stream is left as it is: where the choice keeps the graph, every later plan is
bitwise what it is without it.
"""

from __future__ import annotations

import numpy as np

from planning.pgi import TOL, root_candidates
from planning.policy_graph import PolicyGraph


def pinned_chain(planner, start: PolicyGraph, action: int, rounds: int, rng: np.random.Generator, ev
                 ) -> PolicyGraph:
    """`rounds` improvement rounds from `start` with the root pinned to `action`, on the
    planner's particles and the random stream `rng`; the best graph on the evaluation set `ev`
    (the start included)."""
    graph = start.copy()
    best, best_v = start, planner._evaluate(start, ev)
    for _ in range(rounds):
        planner._round(graph, rng, action)
        v = planner._evaluate(graph, ev)
        if v > best_v + TOL:
            best, best_v = graph.copy(), v
    return best


def race(returns: list[np.ndarray], more, batches: int, z: float) -> tuple[int, dict]:
    """Index of the best candidate by paired racing. `returns[i]`: candidate i's per-sample
    returns on the first batch (the same samples for all); `more(indices)` returns their
    returns on one further common batch. Index 0 wins ties (within TOL). Returns (index, info)."""
    runs = [[r] for r in returns]
    alive = list(range(len(returns)))
    used = 1
    while True:
        cat = {i: np.concatenate(runs[i]) for i in alive}
        means = {i: float(cat[i].mean()) for i in alive}
        top = max(means.values())
        best = next(i for i in alive if means[i] >= top - TOL)  # the lowest index on ties
        n = len(cat[best])
        keep = [best]
        for i in alive:
            if i == best:
                continue
            d = cat[best] - cat[i]
            se = float(d.std(ddof=1)) / np.sqrt(n) if n > 1 else np.inf
            if not d.mean() > z * se:  # not significantly worse: stays in the race
                keep.append(i)
        alive = sorted(keep)
        if len(alive) == 1 or used >= batches:
            return best, {"batches": used, "left": len(alive)}
        for i, r in zip(alive, more(alive)):
            runs[i].append(r)
        used += 1


def final_choice(planner, graph: PolicyGraph, ev) -> PolicyGraph:
    """The offline plan's final root choice (the module docstring): returns the graph kept."""
    model = planner.model
    states, U = ev
    P = len(states)
    T = graph.horizon
    q, edges = root_candidates(model, graph, states, np.full(P, 1.0 / P), U[:T], planner.kernel, planner.crossfit)
    cands, keys = [graph], {graph.key()}
    for a in np.flatnonzero(np.isfinite(q)):
        g = graph.with_root(int(a), None if edges is None else edges[a])
        if g.key() not in keys:
            keys.add(g.key())
            cands.append(g)
    if len(cands) == 1:
        return graph
    rng = np.random.Generator(planner.rng.bit_generator.jumped())
    first = planner._evaluation_set(planner.final_particles, rng)
    returns = [planner._sample_returns(g, first) for g in cands]
    if planner.refine_roots > 0 and planner.refine_rounds > 0 and T > 1:
        means = np.array([r.mean() for r in returns])
        starts, roots = [], set()  # the best candidate of each of the best `refine_roots` root actions
        for i in np.argsort(-means, kind="stable"):
            if cands[i].root_action not in roots and len(roots) < planner.refine_roots:
                roots.add(cands[i].root_action)
                starts.append(int(i))
        for i in starts:
            chain_rng = np.random.default_rng(rng.integers(2**63))
            g = pinned_chain(planner, cands[i], cands[i].root_action, planner.refine_rounds, chain_rng, ev)
            if g.key() not in keys:
                keys.add(g.key())
                cands.append(g)
                returns.append(planner._sample_returns(g, first))

    def more(idx):
        batch = planner._evaluation_set(planner.final_particles, rng)
        return [planner._sample_returns(cands[i], batch) for i in idx]

    best, info = race(returns, more, planner.race_batches, planner.race_z)
    planner.last_final = {"candidates": len(cands), **info}
    return cands[best]
