"""Errors of the sessions package (user-facing: the CLI prints them and exits 2)."""

from __future__ import annotations

from planning.errors import DishbotError, InputError


class SessionError(InputError):
    """A session file cannot be written, or is not a (readable) dishbot session."""


class EpisodeError(DishbotError):
    """A request the episode cannot honour: an illegal action, a step after the end."""
