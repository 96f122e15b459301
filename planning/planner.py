"""The two contracts of an episode, and the registry of planners by name.

- `Planner`: every planner implements `reset(world, seed)`, `choose() -> Decision` and
  `update(action, observation, world)`, so the simulated environment, the Drake loop and
  the console swap planners by name: `pomdp`, `heuristic`, `heuristic-history`, `pomcp`.
- `Environment`: the world the agent acts in - `world_model()`, `execute(action,
  progress=None) -> StepResult`, `final_summary()`, `done`, `total_reward`; implemented by
  `planning.simulation.SimulatedEnvironment` and `sessions.drake_env.DrakeEnvironment`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, runtime_checkable

from planning.actions import Action, Observation
from planning.errors import UsageError
from planning.world import WorldModel


@dataclass
class Decision:
    action: Action
    value: float | None = None  # the planner's estimate of the expected total reward from here
    plan_s: float = 0.0  # wall time spent choosing
    graph: Any = None  # PolicyGraph for the `pomdp` planner (to_json(), render_text())
    info: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "action": str(self.action),
            "value": self.value,
            "plan_s": self.plan_s,
            "graph": self.graph.to_json() if self.graph is not None else None,
            "info": self.info,
        }


@dataclass
class StepResult:
    """What one executed action gave: the observation (None after FINISH or when nothing was
    observed), the reward, whether a grasp held (None: no grasp), whether the episode is over,
    and the environment's details (`info`: 'fault', 'frame', 'perception', 'hand', 'grasp',
    'infeasible', ...)."""

    observation: object  # Observation | None (None after FINISH)
    reward: float
    grasp: bool | None
    done: bool
    info: dict = field(default_factory=dict)


@runtime_checkable
class Environment(Protocol):
    """The world the agent acts in, as the episode loops call it (planning.simulation.run_episode,
    sessions.episode.Episode)."""

    done: bool            # the episode is over (FINISH, or the step budget spent)
    total_reward: float   # the rewards so far

    def world_model(self) -> WorldModel: ...   # what the robot knows now

    def execute(self, action: Action, progress: Callable[[Any], None] | None = None) -> StepResult: ...
    # progress: called while the arm moves (Drake: scene.datatypes.MotionProgress; ignored by the simulation)

    def final_summary(self) -> dict: ...   # in_dishwasher, dirty_on_table, clean_in_dishwasher, ...


class Planner(Protocol):
    name: str

    def reset(self, world: WorldModel, seed: int) -> None: ...

    def choose(self) -> Decision: ...

    def update(self, action: Action, observation: Observation | None, world: WorldModel) -> None: ...


# name -> (module, class or factory function); imported lazily
REGISTRY: dict[str, tuple[str, str]] = {
    "pomdp": ("planning.pomdp_planner", "policy_graph_planner"),
    "pomdp-paper": ("planning.pomdp_planner", "paper_planner"),
    "heuristic": ("planning.heuristics", "HeuristicPlanner"),
    "heuristic-history": ("planning.heuristics", "HistoryHeuristicPlanner"),
    "pomcp": ("planning.pomcp", "POMCPPlanner"),
}


def planner_names() -> list[str]:
    return list(REGISTRY)


def planner_parameters(name: str) -> set[str]:
    """The parameters planner `name` takes (its class's `__init__` or its factory's)."""
    import inspect

    if name not in REGISTRY:
        raise UsageError(f"unknown planner {name!r} (choose from {', '.join(REGISTRY)})")
    mod, attr = REGISTRY[name]
    make = getattr(importlib.import_module(mod), attr)
    sig = inspect.signature(make.__init__ if isinstance(make, type) else make)
    return {p for p in sig.parameters if p != "self"}


def make_planner(name: str, **params) -> Planner:
    """A planner by name. Parameters a planner does not take are ignored (so one command line
    can carry --horizon/--width for any planner), None values mean the planner's default."""
    accepted = planner_parameters(name)
    mod, attr = REGISTRY[name]
    make = getattr(importlib.import_module(mod), attr)
    return make(**{k: v for k, v in params.items() if k in accepted and v is not None})
