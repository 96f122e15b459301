"""The common planner interface and the registry of planners by name.

Every planner implements `reset(world, seed)`, `choose() -> Decision` and
`update(action, observation, world)`, so the simulated environment, the Drake loop and
the console swap planners by name: `pomdp`, `heuristic`, `heuristic-history`, `pomcp`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Protocol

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
