"""`verify_session`: re-run a recorded session's scenario, seed and choices; find the first difference.

The re-run builds a fresh episode from the session's metadata (`sessions.setup`), asks the
planner whenever the recording did (its proposal must be the recorded one), executes the
recorded action with the recorded chooser, and compares what the step produced. Wall-clock
timings are not compared. Floats are compared with a relative and absolute tolerance of
1e-9 (a re-run in the same installation is expected to be bit-identical; the tolerance only
absorbs JSON's float printing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

TOLERANCE = 1e-9
# Fields of a step that must agree (timing never does; info may hold timings of its own).
STEP_FIELDS = ("observation", "grasp", "reward", "fault", "done", "world_after")


@dataclass
class Difference:
    step: int            # 1-based step number; 0 = the initial world
    field: str
    recorded: Any
    rerun: Any

    def __str__(self) -> str:
        where = "the initial world" if self.step == 0 else f"step {self.step}"
        return (f"{where} differs in {self.field}: recorded {_short(self.recorded)}, "
                f"re-run {_short(self.rerun)}")


@dataclass
class VerifyResult:
    ok: bool
    steps_checked: int
    difference: Difference | None

    def to_json(self) -> dict:
        d = self.difference
        return {"ok": self.ok, "steps_checked": self.steps_checked,
                "difference": None if d is None else {
                    "step": d.step, "field": d.field, "recorded": d.recorded, "rerun": d.rerun}}


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def first_difference(a: Any, b: Any, path: str = "") -> tuple[str, Any, Any] | None:
    """The first place where JSON values `a` and `b` differ: (path, a's part, b's part)."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return None if a == b and type(a) is type(b) else (path, a, b)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isclose(float(a), float(b), rel_tol=TOLERANCE, abs_tol=TOLERANCE):
            return None
        return path, a, b
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            sub = f"{path}.{key}" if path else str(key)
            if key not in a or key not in b:
                return sub, a.get(key, "<missing>"), b.get(key, "<missing>")
            diff = first_difference(a[key], b[key], sub)
            if diff:
                return diff
        return None
    if isinstance(a, list) and isinstance(b, list):
        for i, (x, y) in enumerate(zip(a, b)):
            diff = first_difference(x, y, f"{path}[{i}]")
            if diff:
                return diff
        if len(a) != len(b):
            return f"{path} (length)", len(a), len(b)
        return None
    return None if a == b else (path, a, b)


def verify_session(session) -> VerifyResult:
    """Re-run `session` (a sessions.reader.Session) and compare it step by step."""
    from sessions.setup import episode_from_meta

    episode = episode_from_meta(session.meta)
    try:
        sample = session.meta.get("world_sample")
        env_sim = getattr(getattr(episode, "env", None), "sim", None)
        if sample is not None and env_sim is not None:   # the randomised world (scene.variation)
            diff = first_difference(sample, env_sim.sample.to_json())
            if diff:
                return VerifyResult(False, 0, Difference(0, f"world_sample.{diff[0]}", diff[1], diff[2]))
        initial = session.meta.get("initial_world")
        if initial is not None:
            diff = first_difference(initial, episode.world.to_json())
            if diff:
                return VerifyResult(False, 0, Difference(0, f"world.{diff[0]}", diff[1], diff[2]))
        for rec in session.steps:
            n = rec.index + 1
            if episode.done:
                return VerifyResult(False, rec.index, Difference(n, "done", "a step", "episode over"))
            if rec.decision is not None:
                decision = episode.plan()
                for seed in rec.decision.get("replans") or []:  # the operator's `r`s
                    decision = episode.replan(int(seed))
                if str(decision.action) != rec.decision.get("action"):
                    return VerifyResult(False, rec.index, Difference(
                        n, "decision.action", rec.decision.get("action"), str(decision.action)))
                diff = first_difference(rec.decision.get("value"), decision.value)
                if diff:
                    return VerifyResult(False, rec.index, Difference(
                        n, "decision.value", rec.decision.get("value"), decision.value))
            new = episode.step(rec.action, chooser=rec.chooser).to_json()
            old = rec.to_json()
            for name in STEP_FIELDS:
                diff = first_difference(old[name], new[name], name)
                if diff:
                    return VerifyResult(False, rec.index, Difference(n, diff[0], diff[1], diff[2]))
        return VerifyResult(True, len(session.steps), None)
    finally:
        episode.close()
