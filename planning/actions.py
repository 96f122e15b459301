"""Actions (LIFT, WASH, FINISH) and observations (`S,D,C`) as the planner and the user see them."""

from __future__ import annotations

from dataclasses import dataclass

from planning.errors import UsageError

KINDS = ("LIFT", "WASH", "FINISH")
NONE_SYMBOL = "-"


@dataclass(frozen=True, order=True)
class Action:
    kind: str
    target: str | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise UsageError(f"unknown action kind {self.kind!r} (expected LIFT, WASH or FINISH)")
        if (self.kind == "FINISH") != (self.target is None):
            raise UsageError(f"{self.kind} {'takes no' if self.kind == 'FINISH' else 'needs a'} target")

    def __str__(self) -> str:
        return self.kind if self.target is None else f"{self.kind}:{self.target}"

    @classmethod
    def parse(cls, text: str) -> "Action":
        text = text.strip()
        kind, _, target = text.partition(":")
        kind = kind.upper()
        if kind not in KINDS:
            raise UsageError(f"cannot read action {text!r}: expected LIFT:ID, WASH:ID or FINISH")
        if kind == "FINISH":
            if target:
                raise UsageError(f"cannot read action {text!r}: FINISH takes no target")
            return cls("FINISH")
        if not target:
            raise UsageError(f"cannot read action {text!r}: {kind} needs a target, e.g. {kind}:cup1")
        return cls(kind, target)


FINISH = Action("FINISH")


@dataclass(frozen=True)
class Observation:
    """Grasp success (S/F) and the dirt symbols (D/C, '-' for none) of the k observed objects."""

    grasp: bool
    symbols: tuple[str, ...] = ()

    def __str__(self) -> str:
        return ",".join(["S" if self.grasp else "F", *self.symbols])

    @classmethod
    def parse(cls, text: str) -> "Observation":
        parts = [p.strip().upper() for p in text.split(",")]
        if not parts or parts[0] not in ("S", "F") or any(p not in ("D", "C", NONE_SYMBOL) for p in parts[1:]):
            raise UsageError(f"cannot read observation {text!r}: expected e.g. S,D,C")
        return cls(parts[0] == "S", tuple(parts[1:]))
