"""Checking an experiment's command line into its spec."""

from __future__ import annotations

from planning.errors import UsageError


def require_min(args, **minimums: int) -> None:
    """Each named argument (None: not given, fine) is at least its minimum, else the one-line
    UsageError `--name must be at least M, got V` (exit status 2)."""
    for name, minimum in minimums.items():
        value = getattr(args, name)
        if value is not None and value < minimum:
            raise UsageError(f"--{name.replace('_', '-')} must be at least {minimum}, got {value}")
