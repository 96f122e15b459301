"""`Episode`: the closed loop - belief from the real history, plan, act, observe, record.

The loop itself is `planning.loop.Loop` (the one episode loop, shared with the simulated
dynamics' `play`); the episode adds what a session needs around it: the legality check, the
operator's replans with recorded seeds, the step's record and its MCAP recording, and
signals held while a step is acted and recorded.

One step: the environment's current world model (for the Drake world: render, perceive,
track) is the belief; the planner proposes an action (`plan`); someone executes it or
another one (`step`); the environment acts and observes; the planner is told what happened
(its policy graph shifts along the real observation); the step is recorded.

The console drives `plan` and `step` separately (the operator approves or overrides the
proposal in between); `dishbot run --auto` calls `run_auto`. See docs/architecture.md,
"The episode".
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from planning.actions import Action
from planning.loop import Loop
from planning.model import legal_actions as _legal_actions
from planning.planner import Environment, Planner
from planning.seeds import child_seeds, derive_seed
from sessions.errors import EpisodeError
from sessions.records import CHOOSERS, StepRecord, to_jsonable
from sessions.safefile import SessionWriteError, deferred_signals

__all__ = ["Episode", "StepRecord", "decision_json", "replan_seed"]

# Keys of StepResult.info that the episode takes out of `info` into the record's own fields
# (or drops: the raw frame is large and not JSON; the annotated PNG is kept as frame_png).
_INFO_TAKEN = ("frame", "frame_png", "lifted_png", "timing", "fault")


def replan_seed(seed: int, step: int, n: int) -> int:
    """The planner seed of the n-th replan (1, 2, ...) before step `step` (0-based) of a run
    with seed `seed`: fixed by the three, so a re-run replans identically."""
    return derive_seed(seed, step, n)


def decision_json(decision: Any) -> dict | None:
    """The planner's Decision as JSON: action, value, plan_s, info and the policy graph."""
    if decision is None:
        return None
    if hasattr(decision, "to_json"):
        return to_jsonable(decision.to_json(), "decision")
    graph = getattr(decision, "graph", None)
    if graph is not None and hasattr(graph, "to_json"):
        graph = graph.to_json()
    value = getattr(decision, "value", None)
    return to_jsonable({
        "action": str(decision.action),
        "value": None if value is None else float(value),
        "plan_s": float(getattr(decision, "plan_s", 0.0) or 0.0),
        "info": dict(getattr(decision, "info", None) or {}),
        "graph": graph,
    }, "decision")


def decision_times(records) -> dict:
    """The planner's time of every decision: its `choose()` (plan_s) and the `update` after the
    step before it (update_s), in wall seconds; with the median and the 95th percentile."""
    import statistics

    s = [r.timing.get("plan_s", 0.0) + (records[i - 1].timing.get("update_s", 0.0) if i else 0.0)
         for i, r in enumerate(records)]
    return {"s": s, "median_s": statistics.median(s) if s else None,
            "p95_s": float(np.percentile(s, 95)) if s else None}


def _value_and_error(v) -> tuple[float, float | None]:
    """A planner's estimate of an action: a float, or (value, standard error or None)."""
    if isinstance(v, (tuple, list)):
        value, se = v
        return float(value), None if se is None else float(se)
    return float(v), None


class Episode:
    """An episode of at most `steps` steps in `env`, decided by `planner`.

    `world` is the current belief from the real history (`env.world_model()` after the last
    step), `decision` the planner's pending proposal (after `plan()`, cleared by `step()`),
    `records` the finished steps, `done` whether the episode has ended (FINISH, the
    environment said so, or `steps` steps were taken), `total_reward` the sum of rewards.

    The environment is expected to end the episode itself after its last step (it charges
    the -5-per-dirty-object penalty from the ground truth); the episode also stops after
    `steps` steps whatever the environment says, so construct the environment with the same
    number of steps. The planner is not updated after the final step (nothing is left to
    plan for, and the POMDP's improvement rounds would cost time for nothing).

    `seed` is the run's seed; the planner is reset with its planner child seed
    (`planning.seeds.child_seeds`), the environment is built with the other child.
    `frame_png` is the latest annotated camera image (the environment's initial one before
    the first step; None in the simulated environment).
    """

    def __init__(self, env: Environment, planner: Planner, *, seed: int, steps: int = 10,
                 recorder=None, meta: dict | None = None):
        if steps < 1:
            raise EpisodeError(f"an episode needs at least one step (got steps={steps})")
        self.seed = int(seed)
        self.steps = int(steps)
        self.recorder = recorder
        self.meta = dict(meta if meta is not None else getattr(recorder, "meta", None) or {})
        self.decision = None
        self._shown = None  # (decision, the action values shown for it), see action_values()
        self.records: list[StepRecord] = []
        self.total_reward = 0.0
        self.interrupted = False
        self._closed = False
        # Set when writing the session file failed (full disk, I/O error): recording stopped
        # there (the partial file keeps the steps before), the episode itself may go on.
        self.record_error: SessionWriteError | None = None
        self.replan_seeds: list[int] = []  # planner seeds of the operator's replans this step
        self.frame_png: bytes | None = getattr(env, "frame_png", None)
        if recorder is not None and self.frame_png is not None:
            recorder.write_initial_frame(self.frame_png)
        # the loop resets the planner on the environment's world model now
        self.loop = Loop(env, planner, env.world_model(), child_seeds(self.seed)[1], steps=self.steps)

    @property
    def env(self) -> Environment | None:
        return self.loop.env

    @env.setter
    def env(self, env: Environment | None) -> None:
        """`episode.env = None` frees the environment (the console does it on the episode's
        thread after close: VTK frees its EGL context only from the thread that made it)."""
        self.loop.env = env

    @property
    def planner(self) -> Planner:
        return self.loop.planner

    @planner.setter
    def planner(self, planner: Planner) -> None:
        """Swap the planner from the next call on (the tests wrap the reset planner)."""
        self.loop.planner = planner

    @property
    def world(self):
        """The current belief: the environment's world model after the last step."""
        return self.loop.world

    @property
    def done(self) -> bool:
        return self.loop.done

    # ---- queries -----------------------------------------------------------------------
    def legal_actions(self) -> list[Action]:
        """FINISH, then LIFT and WASH of every object on the table."""
        return _legal_actions(self.world)

    # ---- the loop ----------------------------------------------------------------------
    def plan(self):
        """Ask the planner for its proposal for the current world (`self.decision`)."""
        if self.done:
            raise EpisodeError("the episode is over: nothing left to plan")
        decision = self.loop.plan().decision
        self.decision = decision
        return decision

    def replan(self, seed: int | None = None):
        """Plan afresh for the current belief (the console's `r`): the planner is reset on the
        current world with a new seed and asked again. `seed` defaults to the next replan seed
        of this step (`replan_seed(run seed, step, n)`), so a session re-runs identically; the
        seeds are recorded with the step's decision (`decision["replans"]`)."""
        if self.done:
            raise EpisodeError("the episode is over: nothing left to plan")
        if seed is None:
            seed = replan_seed(self.seed, len(self.records), len(self.replan_seeds) + 1)
        self.replan_seeds.append(int(seed))
        self.decision = None
        self.decision = self.loop.replan(int(seed)).decision
        return self.decision

    def action_values(self) -> dict[str, tuple[float, float | None]] | None:
        """The planner's estimated value of each legal action now, for the operator: action
        text -> (value, its standard error or None when the planner gives none); None when
        the planner has no such estimate. `pomdp`: each legal root action with the current
        policy graph below it (`PolicyGraphPlanner.action_values`); `pomcp`: its root Q
        values. A planner may give plain floats (v means (v, None)) or (v, se) pairs."""
        values = getattr(self.planner, "action_values", None)
        if callable(values):
            found = values()
        else:
            found = (getattr(self.decision, "info", None) or {}).get("q")
        out = {str(a): _value_and_error(v) for a, v in found.items()} if found else None
        if out is not None and self.decision is not None:
            self._shown = (self.decision, out)  # recorded with the step (`decision["action_values"]`)
        return out

    def step(self, action: Action | None = None, *, chooser: str = "planner",
             progress: Callable | None = None) -> StepRecord:
        """Execute `action` (None: the pending decision, planning first if there is none).

        `chooser` says who chose: "planner", "operator-approve", "operator-override" or
        "operator" (the operator chose with no proposal asked for). The pending decision,
        if any, is recorded with the step (so an override shows what it overrode).
        `progress` is passed to the environment's `execute` (docs/architecture.md, motion
        progress): called while the robot moves with a `scene.datatypes.MotionProgress`.
        """
        if self.done:
            raise EpisodeError("the episode is over: no more steps")
        if chooser not in CHOOSERS:
            raise EpisodeError(f"unknown chooser {chooser!r} (expected one of {', '.join(CHOOSERS)})")
        if action is None:
            if self.decision is None:
                self.plan()
            action = self.decision.action
        legal = self.legal_actions()
        if action not in legal:
            known = action.target in self.world.ids and self.world.object(action.target).infeasible
            why = f": known infeasible ({known})" if known else ""
            raise EpisodeError(f"{action} is not legal now{why} (legal: {', '.join(map(str, legal))})")

        # Acting and recording are one unit: a signal (Ctrl-C, SIGTERM, SIGHUP) that arrives
        # meanwhile is delivered once the step is recorded, so every executed action is in
        # the session file (planning, before this, stops at once).
        with deferred_signals():
            return self._act_and_record(action, chooser, progress)

    def _act_and_record(self, action: Action, chooser: str, progress: Callable | None) -> StepRecord:
        index = len(self.records)
        decision = self.decision
        world_before = self.world.to_json()
        acted = self.loop.act(action, progress)
        result, world_after, done = acted.result, acted.world, acted.done
        reward = float(result.reward)
        self.total_reward += reward

        info = dict(result.info or {})
        env_timing = info.get("timing") or {}
        frame_png = info.get("frame_png")
        lifted_png = info.get("lifted_png")
        fault = info.get("fault")
        for key in _INFO_TAKEN:
            info.pop(key, None)
        timing = {
            "plan_s": float(getattr(decision, "plan_s", 0.0) or 0.0) if decision is not None else 0.0,
            "update_s": acted.update_s,
            "act_s": acted.act_s,
            **{k: float(v) for k, v in env_timing.items()},
        }
        recorded_decision = decision_json(decision)
        if recorded_decision is not None and self.replan_seeds:
            recorded_decision["replans"] = list(self.replan_seeds)
        if recorded_decision is not None and self._shown is not None and self._shown[0] is decision:
            # the root action values the operator was shown for this decision, in the session too
            recorded_decision["action_values"] = {a: [v, se] for a, (v, se) in self._shown[1].items()}
        self._shown = None
        self.replan_seeds = []
        record = StepRecord(
            index=index,
            action=action,
            chooser=chooser,
            decision=recorded_decision,
            observation=result.observation,
            grasp=result.grasp,
            reward=reward,
            fault=fault,
            world_before=world_before,
            world_after=world_after.to_json(),
            timing=timing,
            frame_png=frame_png,
            info=info,
            total_reward=self.total_reward,
            done=done,
            lifted_png=lifted_png,
        )
        self.decision = None
        if frame_png is not None:
            self.frame_png = frame_png
        self.records.append(record)
        if self.recorder is not None:
            try:
                self.recorder.write_step(record)
            except SessionWriteError as exc:
                # The step happened (the robot moved) but is not in the file: stop recording,
                # keep the record in memory and say so (`exc.record`; the console shows it).
                self.recorder, self.record_error = None, exc
                exc.record = record
                raise
        return record

    def run_auto(self, on_step: Callable[[StepRecord], None] | None = None) -> list[StepRecord]:
        """Plan and step until done (the headless `--auto` mode)."""
        while not self.done:
            record = self.step()
            if on_step is not None:
                on_step(record)
        return self.records

    def timing_totals(self) -> dict[str, float]:
        """Each timing key summed over the finished steps (seconds)."""
        totals: dict[str, float] = {}
        for r in self.records:
            for k, v in r.timing.items():
                totals[k] = totals.get(k, 0.0) + float(v)
        return totals

    # ---- the end -----------------------------------------------------------------------
    def final_summary(self) -> dict:
        """The environment's final state (in_dishwasher, dirty_on_table, ...)."""
        return to_jsonable(self.env.final_summary(), "final")

    def summary(self) -> dict:
        ended = "done" if self.done else ("interrupted" if self.interrupted else "closed")
        return {
            "steps": len(self.records),
            "total_reward": self.total_reward,
            "done": self.done,
            "ended": ended,
            "final": self.final_summary(),
        }

    def close(self) -> None:
        """Close the recorder with a summary (idempotent). Safe to call after Ctrl-C."""
        if self._closed:
            return
        self._closed = True
        if self.recorder is not None:
            try:
                summary = self.summary()
            except Exception:  # the environment may be broken after an interrupt
                summary = {"steps": len(self.records), "total_reward": self.total_reward,
                           "done": self.done, "ended": "interrupted", "final": None}
                self.recorder.close(summary)
                raise
            self.recorder.close(summary)

    def __enter__(self) -> "Episode":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:  # Ctrl-C, SIGTERM/SIGHUP, a closed stdout, an error
            self.interrupted = True
        self.close()
