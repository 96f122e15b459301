"""The paper's two greedy heuristics (section 4, "Methods").

Both take observations as accurate and deterministic: move the object observed dirty with
the highest grasp-success probability into the dishwasher; FINISH when none is observed
dirty. `heuristic` computes grasp probability from the occlusion prior alone (no grasp
history); `heuristic-history` uses the Beta mean with the object's grasp counts. Objects whose
LIFT/WASH is known infeasible (`ObjectModel.infeasible`) are never chosen.
Ties go to the object listed first in the world model.
"""

from __future__ import annotations

import time

from planning.actions import Action, FINISH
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
            if o.actionable and current_observation(world, o.id) == "dirty"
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
