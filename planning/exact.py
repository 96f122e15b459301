"""Exact solution and exact policy evaluation for tiny instances: the planner's test oracle.

Exhaustive expectimax over the belief tree with exact probabilities, using the same
transition as the particle planner (`CupsPOMDP.likelihood` with every observation
forced in turn), so the oracle and the planner share one model. A belief is the exact
distribution over the 2^N dirtiness vectors (memory and grasp counts are observed, so
they are common to the belief's states, except memory slots not yet observed).

The value of a look-ahead of T steps charges the terminal penalty (dirty_left per dirty
object on the table) at its end, as the planner does (model.md).

Speed: every action of a belief is expanded in ONE `likelihood` call, and values are
memoised per (steps to go, belief): different action orders often reach the same belief
(LIFT a then LIFT b, or b then a, leave the same memory and counts), and a value is linear
in the belief's mass, so the memo stores the value per unit mass of the normalised
belief. The belief has up to 2^N states, so the cost grows about as 2^N (N objects) x (2N + 1)^T:
at horizon 3, 4 objects take a tenth of a second, 8 objects about 5 s, 10 objects about a
minute on this machine. `budget_s` bounds the time of one solve (`OutOfBudget` when it runs
out): the belief corpus bench (`dishbot bench beliefs`) counts the beliefs it cannot solve.
The planner itself never calls this module: it is the planner's independent oracle (the
planner's exact passes, planning/pgi_exact.py, use the factored belief of
planning/belief_tree.py, which tests/test_belief_tree.py checks against this module).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Hashable

import numpy as np

from planning.pomdp import CupsPOMDP, States
from planning.world import WorldModel

MAX_OBJECTS = 12  # 2^12 dirtiness vectors: the memory bound of the enumeration
MAX_HORIZON = 4


class OutOfBudget(Exception):
    """The exact solution was not found within its time budget."""


@dataclass
class Belief:
    states: States
    weights: np.ndarray  # sums to the probability of reaching this belief

    @property
    def mass(self) -> float:
        return float(self.weights.sum())

    def key(self) -> bytes:
        """The normalised belief as bytes (states in a fixed order, weights / mass rounded to
        1e-12): equal keys mean the same belief."""
        s = self.states
        w = np.round(self.weights / self.weights.sum(), 12)
        return b"|".join(a.tobytes() for a in (s.dirty, s.on_table, s.n_succ, s.n_fail, s.memory, s.done, w))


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


def expand_all(model: CupsPOMDP, belief: Belief, actions, last: bool = False
               ) -> dict[int, tuple[float, dict[int, Belief]]]:
    """Exact successors of every action in `actions` (one `likelihood` call for all):
    action -> (expected immediate reward * mass, {obs_code: Belief}). `last=True` (the last
    step of the look-ahead) adds the expected terminal penalty to the reward instead and
    returns no successors."""
    P, nO = len(belief.states), model.n_obs
    actions = [int(a) for a in actions]
    out: dict[int, tuple[float, dict[int, Belief]]] = {}
    if 0 in actions:  # FINISH: observation 0, no successor worth expanding
        nxt, lik, rew = model.likelihood(belief.states.copy(), 0, 0)
        w = belief.weights * lik
        out[0] = (float(np.sum(w * rew)), {} if last or w.sum() <= 0 else {0: Belief(nxt, w)})
    acts = np.array([a for a in actions if a != 0], dtype=np.int64)
    if acts.size == 0:
        return out
    rep = np.tile(np.repeat(np.arange(P), nO), acts.size)
    codes = np.tile(np.arange(nO), P * acts.size)
    act = np.repeat(acts, P * nO)
    nxt, lik, rew = model.likelihood(belief.states.take(rep), act, codes)
    w = belief.weights[rep] * lik
    if last:
        q = (w * (rew + model.terminal_value(nxt))).reshape(acts.size, P * nO).sum(1)
        out.update((a, (float(v), {})) for a, v in zip(acts.tolist(), q))
        return out
    pos = w > 0
    for i, a in enumerate(acts.tolist()):
        block = slice(i * P * nO, (i + 1) * P * nO)
        wa, ca, pa = w[block], codes[block], pos[block]
        children = {}
        for code in np.unique(ca[pa]).tolist():
            sel = np.nonzero(pa & (ca == code))[0] + i * P * nO
            children[code] = Belief(nxt.take(sel), w[sel])
        out[a] = (float(np.sum(wa * rew[block])), children)
    return out


def expand(model: CupsPOMDP, belief: Belief, action: int):
    """Exact successors of one action: (expected immediate reward * mass, {obs_code: Belief})."""
    return expand_all(model, belief, [action])[int(action)]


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


def _terminal(model: CupsPOMDP, b: Belief) -> float:
    return float(np.sum(b.weights * model.terminal_value(b.states)))


def solve(world: WorldModel, horizon: int, budget_s: float | None = None) -> Solution:
    """Optimal first action and value of the T-step look-ahead from the world's belief
    (ties between first actions go to the lower action index). `budget_s`: raise
    `OutOfBudget` when the solve has taken longer (CPU time of this process)."""
    model = CupsPOMDP(world)
    _check_size(model, horizon)
    b0 = initial_belief(model, world)
    memo: dict[tuple[int, bytes], float] = {}
    deadline = None if budget_s is None else time.process_time() + budget_s

    def q_values(b: Belief, h: int) -> dict[int, float]:
        if deadline is not None and time.process_time() > deadline:
            raise OutOfBudget(f"no exact solution within {budget_s:g} s")
        return {a: r + sum(value(c, h - 1) for c in children.values())
                for a, (r, children) in expand_all(model, b, legal_actions(model, b), last=h == 1).items()}

    def value(b: Belief, h: int) -> float:
        if h == 0 or b.states.done[0]:
            return _terminal(model, b)
        key = (h, b.key())
        v = memo.get(key)
        if v is None:
            v = memo[key] = max(q_values(b, h).values()) / b.mass
        return v * b.mass

    q = q_values(b0, horizon)
    best = max(q, key=lambda a: (q[a], -a))
    return Solution(q[best], best, q)


def solve_factored(world: WorldModel, horizon: int, budget_s: float | None = None) -> Solution:
    """`solve` on the factored belief (planning/belief_tree.py: P(dirty) per object beside the
    observed state) instead of the 2^N dirtiness vectors: the same values (tests/test_belief_tree.py
    checks them against `solve` to 1e-10), in time that does not grow with 2^N, so it reaches the
    10-object beliefs of the corpus. Expectimax with every action expanded and values memoised per
    (steps to go, belief)."""
    from planning import belief_tree as BT

    model = CupsPOMDP(world)
    if horizon > MAX_HORIZON:
        raise ValueError(f"exact solver is for horizon at most {MAX_HORIZON} (got {horizon})")
    deadline = None if budget_s is None else time.process_time() + budget_s
    memo: dict[tuple[int, bytes], float] = {}

    def q_values(b, h: int) -> dict[int, float]:
        if deadline is not None and time.process_time() > deadline:
            raise OutOfBudget(f"no exact solution within {budget_s:g} s")
        acts = np.nonzero(model.legal_mask(b.on[0]))[0]
        out = BT.expand(model, b.take(np.zeros(len(acts), dtype=np.int64)), acts, symbols=h > 1)
        if h == 1:
            tail = BT.terminal(model, out.beliefs)
        else:
            keys = out.beliefs.keys()
            tail = np.array([value(out.beliefs, i, keys[i], h - 1) for i in range(len(out.row))])
        q = np.bincount(out.row, weights=out.prob * (out.reward + tail), minlength=len(acts))
        return {int(a): float(v) for a, v in zip(acts, q)}

    def value(bs, i: int, key: bytes, h: int) -> float:
        if bs.done[i]:
            return 0.0
        v = memo.get((h, key))
        if v is None:
            v = memo[(h, key)] = max(q_values(bs.take([i]), h).values())
        return v

    b0 = BT.root_belief(model, world)
    q = q_values(b0, horizon)
    best = max(q, key=lambda a: (q[a], -a))
    return Solution(q[best], best, q)


def evaluate_policy_factored(world: WorldModel, horizon: int, root: Hashable,
                             action_of: Callable[[Hashable], int],
                             next_node: Callable[[Hashable, int], Hashable]) -> float:
    """`evaluate_policy` on the factored belief (as `solve_factored` is `solve` on it): the same
    value (tests/test_belief_tree.py checks it to 1e-10), for beliefs of more objects than the
    enumeration holds (MAX_OBJECTS)."""
    from planning import belief_tree as BT

    model = CupsPOMDP(world)
    if horizon > MAX_HORIZON:
        raise ValueError(f"exact solver is for horizon at most {MAX_HORIZON} (got {horizon})")
    memo: dict[tuple, float] = {}

    def value(bs, i: int, key: bytes, node, h: int) -> float:
        if bs.done[i]:
            return 0.0
        v = memo.get((node, h, key))
        if v is None:
            out = BT.expand(model, bs.take([i]), [action_of(node)], symbols=h > 1)
            if h == 1:
                tail = BT.terminal(model, out.beliefs)
            else:
                keys = out.beliefs.keys()
                tail = np.array([value(out.beliefs, j, keys[j], next_node(node, int(out.obs[j])), h - 1)
                                 for j in range(len(out.row))])
            v = memo[(node, h, key)] = float(np.sum(out.prob * (out.reward + tail)))
        return v

    b0 = BT.root_belief(model, world)
    return value(b0, 0, b0.keys()[0], root, horizon) if horizon > 0 else float(BT.terminal(model, b0)[0])


def evaluate_policy(world: WorldModel, horizon: int, root: Hashable,
                    action_of: Callable[[Hashable], int],
                    next_node: Callable[[Hashable, int], Hashable]) -> float:
    """Exact expected total reward of a conditional plan (e.g. a policy graph) over `horizon`
    steps: `action_of(node)` gives the node's action index, `next_node(node, obs)` the
    node reached on observation code `obs`."""
    model = CupsPOMDP(world)
    _check_size(model, horizon)
    memo: dict[tuple, float] = {}

    def value(b: Belief, node, h: int) -> float:
        if h == 0 or b.states.done[0]:
            return _terminal(model, b)
        key = (node, h, b.key())
        v = memo.get(key)
        if v is None:
            a = action_of(node)
            r, children = expand_all(model, b, [a], last=h == 1)[a]
            if a != 0:
                r += sum(value(c, next_node(node, o), h - 1) for o, c in children.items())
            v = memo[key] = r / b.mass
        return v * b.mass

    return value(initial_belief(model, world), root, horizon)
