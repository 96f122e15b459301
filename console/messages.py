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
    """The planner proposed an action (`decision` is a `planning.planner.Decision`)."""

    def __init__(self, decision: Any) -> None:
        super().__init__()
        self.decision = decision


class StepDone(Message):
    """A step was executed and recorded (`record` is a `sessions.episode.StepRecord`)."""

    def __init__(self, record: Any) -> None:
        super().__init__()
        self.record = record


class WorkFailed(Message):
    """A worker stopped on a user-facing error (`planning.errors.DishbotError`)."""

    def __init__(self, what: str, error: str) -> None:
        super().__init__()
        self.what = what
        self.error = error


class WorkFinished(Message):
    """The worker is done; the app may run the next queued command."""
