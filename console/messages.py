"""Messages the console's workers post back to the app (thread-safe `post_message`).

Workers never touch widgets: they post one of these and the app updates the screen on
its own thread.
"""

from __future__ import annotations

from typing import Any

from textual.message import Message


class WorkStarted(Message):
    """A worker began (or moved on to) a phase: `label` is shown with its elapsed time."""

    def __init__(self, label: str) -> None:
        super().__init__()
        self.label = label


class PlanReady(Message):
    """The planner proposed an action (`decision` is a `planning.planner.Decision`) and
    estimated every legal action (`values`: `Episode.action_values()`, action text -> (value,
    standard error or None), or None) - the one source of the values the plan panel and the
    override list show; `replan_seed` is the planner seed when the operator asked for a
    replan (`r`)."""

    def __init__(self, decision: Any, values: dict | None = None, replan_seed: int | None = None) -> None:
        super().__init__()
        self.decision = decision
        self.values = values
        self.replan_seed = replan_seed


class Moving(Message):
    """The arm's progress during an action (from `scene.datatypes.MotionProgress`, on the episode
    thread): phase, simulated seconds since the action started, the real-time factor, and now
    and then a camera render (`rgb`, else None)."""

    def __init__(self, phase: str, sim_s: float, rtf: float | None, rgb: Any = None) -> None:
        super().__init__()
        self.phase = phase
        self.sim_s = sim_s
        self.rtf = rtf
        self.rgb = rgb


class StepDone(Message):
    """A step was executed and recorded (`record` is a `sessions.episode.StepRecord`); `final`
    is the environment's final summary when the step ended the episode."""

    def __init__(self, record: Any, final: dict | None = None) -> None:
        super().__init__()
        self.record = record
        self.final = final


class WorkFailed(Message):
    """A worker stopped on a user-facing error (`planning.errors.DishbotError`)."""

    def __init__(self, what: str, error: str) -> None:
        super().__init__()
        self.what = what
        self.error = error


class WorkFinished(Message):
    """The worker is done; the app may run the next queued command."""
