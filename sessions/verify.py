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
from dataclasses import dataclass, field
from typing import Any

from planning.errors import DishbotError
from sessions.errors import SessionError

TOLERANCE = 1e-9
MAX_STEPS = 1000
PARAM_MAX = {"horizon": 10, "width": 64, "particles": 100_000, "workers": 256}  # as the command line allows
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
    """`ok`: every recorded step was re-run and gave the same result. Otherwise `difference`
    is the first that differs, or `problem` says what could not be verified (a file with no
    complete step, steps lost to damage). `warnings`: where what was re-run differs from what
    the session recorded without changing a result (the scenario's recorded text)."""

    ok: bool
    steps_checked: int
    difference: Difference | None
    problem: str | None = None
    warnings: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        d = self.difference
        return {"ok": self.ok, "steps_checked": self.steps_checked, "problem": self.problem,
                "warnings": list(self.warnings),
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


# The Drake environment's parameters a session may record in /meta.env_params, with their
# ranges (the others - perception parameters, rewards, model parameters - are objects a
# session records elsewhere or not at all).
ENV_PARAMS = {"aim_noise_mm": (0.0, 100.0)}


def check_rerunnable(meta: dict, path: str) -> list[str]:
    """The metadata a re-run uses, checked field by field (a hand-edited or foreign meta is
    one line naming the file and the field, never a crash or a blamed command-line option).
    Returns warnings: where what is re-run differs from what the session recorded."""
    from planning.planner import REGISTRY
    from sessions.setup import ENVIRONMENTS

    warnings: list[str] = []

    def bad(fld: str, problem: str):
        raise SessionError(path, f"/meta.{fld}", problem)

    def whole(fld: str, value, lo: int, hi: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            bad(fld, f"must be a whole number in {lo}..{hi}, got {_short(value)}")

    if meta.get("env") not in ENVIRONMENTS:
        bad("env", f"expected one of {', '.join(ENVIRONMENTS)}, got {_short(meta.get('env'))}")
    whole("seed", meta.get("seed"), 0, 2 ** 64 - 1)
    whole("steps", meta.get("steps"), 1, MAX_STEPS)
    planner = meta.get("planner") or {}
    name = planner.get("name")
    if name not in REGISTRY:
        bad("planner.name", f"unknown planner {_short(name)} (known: {', '.join(REGISTRY)})")
    params = planner.get("params")
    if not isinstance(params, dict):
        bad("planner.params", f"expected an object, got {_short(params)}")
    from planning.planner import planner_parameters

    taken = planner_parameters(name)
    for key, value in params.items():
        if key not in taken:
            bad(f"planner.params.{key}", f"not a parameter of the {name} planner")
        if key not in PARAM_MAX:
            bad(f"planner.params.{key}", f"not a parameter a session records (it records "
                                         f"{', '.join(sorted(PARAM_MAX))})")
        whole(f"planner.params.{key}", value, 1, PARAM_MAX[key])
    params_file = meta.get("params_file")
    if params_file is not None and not (isinstance(params_file, dict) and isinstance(params_file.get("params"), dict)):
        bad("params_file", f"expected an object with the model's `params`, got {_short(params_file)}")
    perception_file = meta.get("perception_file")
    if perception_file is not None:
        if not (isinstance(perception_file, dict) and isinstance(perception_file.get("params"), dict)):
            bad("perception_file", f"expected an object with perception's `params`, got {_short(perception_file)}")
        if meta["env"] != "drake":
            bad("perception_file", "only a Drake session has perception parameters")
        from planning.errors import InputError
        from scene.perception.params_file import perception_changes

        try:  # the re-run perceives with these: each checked as a --perception file's field is
            perception_changes(perception_file["params"], "perception_file.params")
        except InputError as exc:
            bad(f"perception_file.params{'.' + exc.field if exc.field else ''}", exc.problem)
    if meta["env"] == "simulated":
        if not isinstance(meta.get("initial_world"), dict) and not isinstance(meta.get("world"), str):
            bad("initial_world", "missing (a simulated session records its initial world model)")
        if meta.get("initial_world") is not None and not isinstance(meta.get("initial_world"), dict):
            bad("initial_world", f"expected a world-model object, got {_short(meta.get('initial_world'))}")
    else:
        data = meta.get("scenario_data")
        if data is None and isinstance(meta.get("scenario"), str):
            warnings.append(f"{path}: /meta has no scenario_data: the re-run loads the scenario "
                            f"{meta['scenario']!r} as this installation has it, which may differ")
        else:
            warnings += _check_scenario_data(data, path)
    env_params = meta.get("env_params") or {}
    if not isinstance(env_params, dict):
        bad("env_params", f"expected an object, got {_short(env_params)}")
    if env_params and meta["env"] != "drake":
        bad("env_params", "only a Drake session has environment parameters")
    for key, value in env_params.items():
        if key not in ENV_PARAMS:
            bad(f"env_params.{key}", "not a parameter a session records "
                                     f"(it records {', '.join(sorted(ENV_PARAMS))})")
        lo, hi = ENV_PARAMS[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
            bad(f"env_params.{key}", f"must be a number in {lo}..{hi}, got {_short(value)}")
    return warnings


def _check_scenario_data(data, path: str) -> list[str]:
    """/meta.scenario_data: the scenario's YAML text as recorded (`yaml`) and with every
    default written out (`resolved_yaml`, what a re-run uses when present). Both are parsed
    with the scenario loader (safe YAML: no tag is ever executed; a bad one is one line
    naming the field); a warning says so when they describe different scenarios."""
    from scene.scenario import ScenarioError, parse_scenario

    if not isinstance(data, dict) or not isinstance(data.get("yaml"), str):
        raise SessionError(path, "/meta.scenario_data", "expected an object with the scenario's "
                           f"YAML text in `yaml`, got {_short(data)}")
    parsed = {}
    for key in ("yaml", "resolved_yaml"):
        if key not in data:
            continue
        if not isinstance(data[key], str):
            raise SessionError(path, f"/meta.scenario_data.{key}", f"expected YAML text, got {_short(data[key])}")
        try:
            parsed[key] = parse_scenario(data[key], "scenario")
        except ScenarioError as exc:
            raise SessionError(path, f"/meta.scenario_data.{key}",
                               str(exc).removeprefix("scenario: ")) from None
    if "resolved_yaml" not in parsed:
        return []
    from pydrake.common.yaml import yaml_dump_typed

    recorded, rerun = (yaml_dump_typed(parsed[k]) for k in ("yaml", "resolved_yaml"))
    if recorded == rerun:
        return []
    import yaml

    a, b = yaml.safe_load(recorded), yaml.safe_load(rerun)
    diff = first_difference(a, b)
    where = f" first in {diff[0]} ({_short(diff[1], 60)} against {_short(diff[2], 60)})" if diff else ""
    return [f"{path}: the recorded scenario text (/meta.scenario_data.yaml) and the scenario "
            f"the re-run uses (/meta.scenario_data.resolved_yaml) differ{where}: the re-run is "
            "of resolved_yaml, the world the session recorded"]


def verify_session(session) -> VerifyResult:
    """Re-run `session` (a sessions.reader.Session) and compare it step by step."""
    from sessions.reader import step_numbers

    notes = check_rerunnable(session.meta, session.path)
    if not session.steps:
        what = ("every step was lost to the damage" if session.lost_steps else
                "the file holds no complete step (it was cut before its first step ended)")
        return VerifyResult(False, 0, None, f"nothing was verified: {what}", notes)
    from sessions.setup import episode_from_meta

    try:
        episode = episode_from_meta(session.meta)
    except (DishbotError, TypeError, ValueError) as exc:  # values the checks above let through
        raise SessionError(session.path, None, f"its /meta cannot be re-run: {exc}") from None
    try:
        sample = session.meta.get("world_sample")
        env_sim = getattr(getattr(episode, "env", None), "sim", None)
        if sample is not None and env_sim is not None:   # the randomised world (scene.variation)
            diff = first_difference(sample, env_sim.sample.to_json())
            if diff:
                return VerifyResult(False, 0, Difference(0, f"world_sample.{diff[0]}", diff[1], diff[2]), None, notes)
        initial = session.meta.get("initial_world")
        if initial is not None:
            diff = first_difference(initial, episode.world.to_json())
            if diff:
                return VerifyResult(False, 0, Difference(0, f"world.{diff[0]}", diff[1], diff[2]), None, notes)
        for rec in session.steps:
            n = rec.index + 1
            if rec.index != len(episode.records):   # steps lost to damage come before this one
                gap = list(range(len(episode.records), rec.index))
                return VerifyResult(False, len(episode.records), None, (
                    f"{len(episode.records)} steps re-ran identically; then step{'s' if len(gap) > 1 else ''} "
                    f"{step_numbers(gap)} {'are' if len(gap) > 1 else 'is'} lost (the file is damaged), so "
                    f"steps {step_numbers(list(range(rec.index, session.steps[-1].index + 1)))} cannot be "
                    "re-run"), notes)
            if episode.done:
                return VerifyResult(False, rec.index, Difference(n, "done", "a step", "episode over"), None, notes)
            if rec.decision is not None:
                decision = episode.plan()
                for seed in rec.decision.get("replans") or []:  # the operator's `r`s
                    decision = episode.replan(int(seed))
                if str(decision.action) != rec.decision.get("action"):
                    return VerifyResult(False, rec.index, Difference(
                        n, "decision.action", rec.decision.get("action"), str(decision.action)), None, notes)
                diff = first_difference(rec.decision.get("value"), decision.value)
                if diff:
                    return VerifyResult(False, rec.index, Difference(
                        n, "decision.value", rec.decision.get("value"), decision.value), None, notes)
            try:
                new = episode.step(rec.action, chooser=rec.chooser).to_json()
            except DishbotError as exc:  # e.g. a hand-edited action that is not legal there
                raise SessionError(session.path, f"/step {n}", f"cannot be re-run: {exc}") from None
            old = rec.to_json()
            for name in STEP_FIELDS:
                diff = first_difference(old[name], new[name], name)
                if diff:
                    return VerifyResult(False, rec.index, Difference(n, diff[0], diff[1], diff[2]), None, notes)
        after = [i for i in session.lost_steps if i > session.steps[-1].index]
        if after:
            return VerifyResult(False, len(session.steps), None, (
                f"{len(session.steps)} steps re-ran identically; step{'s' if len(after) > 1 else ''} "
                f"{step_numbers(after)} {'are' if len(after) > 1 else 'is'} lost (the file is damaged)"), notes)
        return VerifyResult(True, len(session.steps), None, None, notes)
    finally:
        episode.close()
