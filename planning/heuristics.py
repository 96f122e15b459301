"""The paper's two greedy heuristics (section 4, "Methods").

Both take observations as accurate and deterministic: move the object observed dirty with
the highest grasp-success probability into the dishwasher; FINISH when none is observed
dirty. `heuristic` computes grasp probability from the occlusion prior alone (no grasp
history); `heuristic-history` uses the Beta mean with the object's grasp counts. Objects whose
LIFT/WASH is known infeasible (`ObjectModel.infeasible`) are never chosen, nor are toys
(`ObjectModel.can_be_dirty`: only a cup can be dirty).
Ties go to the object listed first in the world model.

`heuristic_actions` is the same rule on particle states of the POMDP (`planning.pomdp.States`),
vectorised over rows: POMCP's `heuristic` rollout policy.
"""

from __future__ import annotations

import time

import numpy as np

from planning.actions import Action, FINISH
from planning import model as M
from planning.model import current_observation, grasp_probability
from planning.planner import Decision
from planning.world import WorldModel


class HeuristicPlanner:
    name = "heuristic"
    uses_history = False

    def __init__(self, seed: int = 0):
        self.world: WorldModel | None = None

    def reset(self, world: WorldModel, seed: int = 0) -> None:
        self.world = world

    def choose(self) -> Decision:
        t0 = time.perf_counter()
        world = self.world
        scores = {
            o.id: grasp_probability(world, o.id, history=self.uses_history)
            for o in world.objects
            if o.actionable and o.can_be_dirty and current_observation(world, o.id) == "dirty"
        }
        if scores:
            best = max(scores, key=lambda i: (scores[i], -world.index(i)))
            action = Action("WASH", best)
        else:
            action = FINISH
        return Decision(action=action, value=None, plan_s=time.perf_counter() - t0,
                        info={"grasp_probability": scores})

    def update(self, action, observation, world: WorldModel) -> None:
        self.world = world


class HistoryHeuristicPlanner(HeuristicPlanner):
    name = "heuristic-history"
    uses_history = True


def _fallback_slots(model) -> np.ndarray:
    """[objects, slots] each object's memory slots from the least to the most occluded
    setting (equal ratios: the setting whose occluders come first in the world model), -1
    padded: where `current_observation` looks when the present setting was never observed."""
    order = getattr(model, "_fallback_slots", None)
    if order is None:
        n = model.n_objects
        m = [int(model.occ_valid[i].sum()) for i in range(n)]
        order = np.full((n, max(1 << mi for mi in m)), -1, dtype=np.int64)
        for i in range(n):
            def key(mask, i=i):
                occ = sorted(int(model.occ_idx[i, b]) for b in range(m[i]) if mask >> b & 1)
                return (float(model.slot_ratio[model.offset[i] + mask]), occ)
            masks = sorted(range(1 << m[i]), key=key)
            order[i, :len(masks)] = model.offset[i] + np.array(masks)
        model._fallback_slots = order
    return order


def heuristic_actions(model, states, rows: np.ndarray, history: bool = True) -> np.ndarray:
    """The heuristic's action (WASH of the object seen dirty with the highest grasp-success
    probability, FINISH when none is seen dirty) in each particle state states[rows], taking
    the remembered observations as accurate, exactly as `HeuristicPlanner` does on a world
    model (`tests/test_pomcp.py` checks it). `history=False` ignores the grasp counts."""
    from planning.pomdp import DIRTY

    rows = np.asarray(rows, dtype=np.int64)
    R, N = len(rows), model.n_objects
    rr = np.repeat(rows, N)
    obj = np.tile(np.arange(N), R)
    slot = model.setting_slot(states, rr, obj, np.full(R * N, -1))
    seen = states.memory_at(rr, slot)
    order = _fallback_slots(model)
    for f in range(order.shape[1]):
        missing = (seen < 0) & (order[obj, f] >= 0)
        if not missing.any():
            break
        idx = np.nonzero(missing)[0]
        seen[idx] = states.memory_at(rr[idx], order[obj[idx], f])
    dirty_seen = ((seen == DIRTY) & states.on_table_at(rr, obj)).reshape(R, N)
    dirty_seen &= model.feasible[None, :]  # contract 1: LIFT/WASH of infeasible objects are not legal
    dirty_seen &= model.can_be_dirty[None, :]  # a toy is never washed as dirty (HeuristicPlanner)
    if history:
        pg = model.grasp_prob(states, rr, obj)
    else:
        pg = M.grasp_success_prob(model.slot_grasp_prior[slot], 0.0, 0.0, model.params.n_prior)
    score = np.where(dirty_seen, np.asarray(pg).reshape(R, N), -1.0)
    best = np.argmax(score, axis=1)  # ties: the object listed first
    return np.where(dirty_seen.any(axis=1), 1 + N + best, 0).astype(np.int64)
