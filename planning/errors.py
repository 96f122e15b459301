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


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread as Ctrl-C's KeyboardInterrupt is, so that
    every clean-up path written for Ctrl-C (closing the session file with its summary) runs.
    The process then exits with 128 + the signal number (143 for SIGTERM, 129 for SIGHUP)."""

    def __init__(self, signum: int):
        import signal

        super().__init__(signum)
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        self.signal_name = signal.Signals(self.signum).name


def exit_code_of_interrupt(exc: BaseException) -> int:
    """130 for Ctrl-C, 128 + N for a signal N turned into `Terminated`."""
    return int(getattr(exc, "exit_code", 130))


def describe_interrupt(exc: BaseException) -> str:
    """'interrupted (Ctrl-C)' or 'terminated (SIGTERM)' / 'hung up (SIGHUP)'."""
    name = getattr(exc, "signal_name", None)
    if name is None:
        return "interrupted (Ctrl-C)"
    return {"SIGHUP": "hung up (SIGHUP)"}.get(name, f"terminated ({name})")


class OutputClosed(DishbotError):
    """stdout (or stderr) cannot be written any more - a closed pipe (`| head -1`), a full
    disk (`> /dev/full`): the command stops and exits 1, its session file closed."""

    exit_code = 1
