"""Exact solution and exact policy evaluation for tiny instances: the planner's test oracle.

Exhaustive expectimax over the belief tree with exact probabilities, using the same
transition as the particle planner (`CupsPOMDP.likelihood` with every observation
forced in turn), so the oracle and the planner share one model. A belief is the exact
distribution over the 2^N dirtiness vectors (memory and grasp counts are observed, so
they are common to the belief's states, except memory slots not yet observed).

The value of a look-ahead of T steps charges the terminal penalty (dirty_left per dirty
object on the table) at its end, as the planner does (model.md). Feasible for up to
about 3 objects and horizon 3-4.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Hashable

import numpy as np

from planning.pomdp import CupsPOMDP, States
from planning.world import WorldModel

MAX_OBJECTS = 3
MAX_HORIZON = 4


@dataclass
class Belief:
    states: States
    weights: np.ndarray  # sums to the probability of reaching this belief

    @property
    def mass(self) -> float:
        return float(self.weights.sum())


def initial_belief(model: CupsPOMDP, world: WorldModel) -> Belief:
    """The exact current belief: every dirtiness vector with its probability."""
    n = model.n_objects
    from planning.model import dirty_probability

    p = dirty_probability(world)
    combos = ((np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)
    w = np.prod(np.where(combos, p[None, :], 1.0 - p[None, :]), axis=1)
    keep = w > 0
    base = model.states_from_world(world, int(keep.sum()), np.random.default_rng(0))
    base.dirty[:] = combos[keep]
    return Belief(base, w[keep])


def expand(model: CupsPOMDP, belief: Belief, action: int):
    """Exact successors: (expected immediate reward * mass, {obs_code: Belief})."""
    P = len(belief.states)
    codes = np.tile(np.arange(model.n_obs), P) if action != 0 else np.zeros(P, dtype=np.int64)
    rep = np.repeat(np.arange(P), model.n_obs) if action != 0 else np.arange(P)
    nxt, lik, rew = model.likelihood(belief.states.take(rep), action, codes)
    w = belief.weights[rep] * lik
    reward = float(np.sum(w * rew))
    children = {}
    for code in np.unique(codes[w > 0]):
        sel = (codes == code) & (w > 0)
        children[int(code)] = Belief(nxt.take(np.nonzero(sel)[0]), w[sel])
    return reward, children


def _check_size(model: CupsPOMDP, horizon: int) -> None:
    if model.n_objects > MAX_OBJECTS or horizon > MAX_HORIZON:
        raise ValueError(f"exact solver is for at most {MAX_OBJECTS} objects and horizon {MAX_HORIZON}"
                         f" (got {model.n_objects} objects, horizon {horizon})")


def legal_actions(model: CupsPOMDP, belief: Belief) -> list[int]:
    # locations are fully observed, so every state of a belief has the same on-table flags
    return [int(a) for a in np.nonzero(model.legal_mask(belief.states.on_table[0]))[0]]


@dataclass
class Solution:
    value: float  # expected total reward of the optimal T-step policy (terminal penalty included)
    action: int  # best first action
    q: dict[int, float] = field(default_factory=dict)  # value of each first action


def solve(world: WorldModel, horizon: int) -> Solution:
    """Optimal first action and value of the T-step look-ahead from the world's belief."""
    model = CupsPOMDP(world)
    _check_size(model, horizon)
    b0 = initial_belief(model, world)

    def value(b: Belief, h: int) -> float:
        if h == 0 or b.states.done[0]:
            return float(np.sum(b.weights * model.terminal_value(b.states)))
        return max(q_value(b, h, a) for a in legal_actions(model, b))

    def q_value(b: Belief, h: int, a: int) -> float:
        r, children = expand(model, b, a)
        return r + sum(value(c, h - 1) for c in children.values())

    q = {a: q_value(b0, horizon, a) for a in legal_actions(model, b0)}
    best = max(q, key=lambda a: (q[a], -a))
    return Solution(q[best], best, q)


def evaluate_policy(world: WorldModel, horizon: int, root: Hashable,
                    action_of: Callable[[Hashable], int],
                    next_node: Callable[[Hashable, int], Hashable]) -> float:
    """Exact expected total reward of a conditional plan (e.g. a policy graph) over `horizon`
    steps: `action_of(node)` gives the node's action index, `next_node(node, obs)` the
    node reached on observation code `obs`."""
    model = CupsPOMDP(world)
    _check_size(model, horizon)

    def value(b: Belief, node, h: int) -> float:
        if h == 0 or b.states.done[0]:
            return float(np.sum(b.weights * model.terminal_value(b.states)))
        a = action_of(node)
        r, children = expand(model, b, a)
        if a == 0:
            return r
        return r + sum(value(c, next_node(node, o), h - 1) for o, c in children.items())

    return value(initial_belief(model, world), root, horizon)
