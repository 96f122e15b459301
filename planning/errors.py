"""Errors that the command line turns into one clear line and exit status 2.

Every error a user can cause with a file or an argument derives from `DishbotError`;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class DishbotError(Exception):
    """A user-facing error: the message names the file, the field and the problem."""

    exit_code = 2


class InputError(DishbotError):
    """Bad input in a file: `InputError(file, field, problem)` -> 'file: field: problem'."""

    def __init__(self, source: str | None, field: str | None, problem: str):
        self.source = source
        self.field = field
        self.problem = problem
        parts = [p for p in (source, field) if p]
        super().__init__(": ".join(parts + [problem]))


class WorldModelError(InputError):
    """A world-model file (planning JSON format) is invalid."""


class UsageError(DishbotError):
    """A bad command-line argument or combination."""
