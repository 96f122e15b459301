"""`StepRecord`: one finished step of an episode, as the console shows it and a session stores it.

`sessions.episode` re-exports it; it lives here so that the reader does not import the
episode loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planning.actions import Action, Observation

CHOOSERS = ("planner", "operator-approve", "operator-override", "operator")


def to_jsonable(value: Any, where: str = "value") -> Any:
    """`value` as plain JSON types (NumPy scalars and arrays become numbers and lists).

    Non-finite floats become None (JSON has no NaN/inf). Objects with a `to_json()` method
    are converted with it; anything else is a programming error and raises TypeError, so
    that a session never silently drops data.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), where)
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, (Action, Observation)):
        return str(value)
    if hasattr(value, "to_json"):
        return to_jsonable(value.to_json(), where)
    raise TypeError(f"{where}: {type(value).__name__} is not JSON-serialisable")


@dataclass
class StepRecord:
    """A finished step.

    `decision` is the planner's proposal for this step as JSON (`action`, `value`, `plan_s`,
    `info`, `graph`) or None when nobody asked the planner (the operator chose directly).
    `world_before`/`world_after` are world-model JSON (the belief from the real history before
    and after the step). `timing` holds seconds: plan_s (planner.choose), update_s
    (planner.update), act_s (env.execute as a whole), and from the environment render_s,
    perceive_s, sim_s where it measures them. `frame_png` is the annotated perception image
    after the step (None in the simulated environment); `lifted_png` the annotated image
    taken while a LIFT held the object up (the frame its observation was made in). `info` is the environment's
    JSON-friendly step info (perception result, ground truth, ...).
    """

    index: int
    action: Action
    chooser: str
    decision: dict | None
    observation: Observation | None
    grasp: bool | None
    reward: float
    fault: str | None
    world_before: dict
    world_after: dict
    timing: dict
    frame_png: bytes | None = None
    info: dict = field(default_factory=dict)
    total_reward: float = 0.0
    done: bool = False
    lifted_png: bytes | None = None

    def to_json(self) -> dict:
        """The `/step` message: everything but the image (that goes to `/camera`)."""
        return {
            "index": int(self.index),
            "action": str(self.action),
            "chooser": self.chooser,
            "decision": to_jsonable(self.decision, "decision"),
            "observation": None if self.observation is None else str(self.observation),
            "grasp": None if self.grasp is None else bool(self.grasp),
            "reward": float(self.reward),
            "total_reward": float(self.total_reward),
            "done": bool(self.done),
            "fault": self.fault,
            "world_before": to_jsonable(self.world_before, "world_before"),
            "world_after": to_jsonable(self.world_after, "world_after"),
            "timing": to_jsonable(self.timing, "timing"),
            "has_frame": self.frame_png is not None,
            "has_lifted_frame": self.lifted_png is not None,
            "info": to_jsonable(self.info, "info"),
        }

    @classmethod
    def from_json(cls, data: dict, frame_png: bytes | None = None,
                  lifted_png: bytes | None = None) -> "StepRecord":
        """Rebuild from a `/step` message (already checked against STEP_SCHEMA).

        Raises ValueError for an unparsable action or observation; the reader turns it
        into a SessionError naming the step.
        """
        obs = data.get("observation")
        return cls(
            index=int(data["index"]),
            action=Action.parse(data["action"]),
            chooser=data["chooser"],
            decision=data.get("decision"),
            observation=None if obs is None else Observation.parse(obs),
            grasp=data.get("grasp"),
            reward=float(data["reward"]),
            fault=data.get("fault"),
            world_before=data["world_before"],
            world_after=data["world_after"],
            timing=data["timing"],
            frame_png=frame_png,
            info=data["info"],
            total_reward=float(data["total_reward"]),
            done=bool(data["done"]),
            lifted_png=lifted_png,
        )

    def summary_line(self) -> str:
        """One human line: index, action (its object under the robot's id, the simulator's name
        beside it where the step recorded one), who chose, outcome, observation, reward, fault."""
        from sessions.naming import label

        grasp = {True: "grasp ok", False: "grasp FAILED", None: "-"}[self.grasp]
        target = self.action.target
        action = str(self.action) if target is None else \
            f"{self.action.kind}:{label(target, (self.info or {}).get('names'))}"
        obs = "-" if self.observation is None else str(self.observation)
        who = "" if self.chooser == "planner" else f" [{self.chooser}]"
        fault = f"  fault: {self.fault}" if self.fault else ""
        if not fault:       # a LIFT put back beside where it was picked (the hand's put-down retries)
            put = ((self.info if isinstance(self.info, dict) else {}).get("hand") or {}).get("put_down")
            if isinstance(put, dict) and put.get("note"):
                fault = f"  note: {put['note']}"
        return (f"step {self.index + 1:2d}: {action:<18s}{who} {grasp:<13s} "
                f"obs {obs:<8s} reward {self.reward + 0.0:+6.2f}  total {self.total_reward + 0.0:+6.2f}{fault}")
