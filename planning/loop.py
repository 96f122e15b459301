"""The one episode loop: plan -> [the caller may approve, override or replan] -> act -> observe
-> update.

`Loop(env, planner, world, planner_seed)` is the loop as a stepper: it resets the planner on
`world`, then each step is `plan()` (the planner's `choose`, as a `Turn`) and `act(action)`
(the environment executes the action - the planner's or another one -, the new world model is
read, and while the episode runs the planner is updated with it). Every caller goes through
it: `play` below (the simulated dynamics' episodes, the benches, the kernels' warm-up,
scripts/) and `sessions.episode.Episode` (the Drake sessions: `dishbot run`, the console's
operator mode, `replay --verify`, the robot experiments, `bench loop`), which keeps what is
session-specific - the legality check, recording, signals held while a step is recorded -
around `act`.

The planner's calls are timed (wall and CPU, `time.process_time`), the environment's `act`
in wall time; the timings are reported, never used to decide.
"""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass
from typing import Callable, Iterator

from planning.actions import Action
from planning.planner import Decision, Environment, Planner, StepResult
from planning.world import WorldModel

_wall, _cpu = time.perf_counter, time.process_time


@dataclass
class Turn:
    """One decision of an episode (`Loop.plan`, `play`)."""

    decision: Decision
    now: WorldModel | None  # the world model the planner was updated with; None: the first decision after a reset
    plan_s: float           # wall time of the planner's calls that made it: reset + choose, or update + choose
    choose_s: float         # wall time of its `choose` alone
    plan_cpu_s: float       # the same two in this process's CPU time (`time.process_time`)
    choose_cpu_s: float
    rows: int               # `counter()` growth over those calls (0 without a counter)
    result: StepResult | None = None  # what executing the decision gave (set by `play` when the loop goes on)


@dataclass
class Acted:
    """One executed step (`Loop.act`)."""

    action: Action
    result: StepResult
    world: WorldModel   # the environment's world model after the step
    done: bool          # the episode is over: the environment said so, FINISH, or the step limit
    act_s: float        # wall time of the environment's execute and world model
    update_s: float     # wall time of the planner's update (0: not updated, the episode is over)


def _takes_progress(execute) -> bool:
    """Whether an environment's `execute` takes the motion-progress callback (environments
    without motion, and test doubles, may not)."""
    try:
        return "progress" in inspect.signature(execute).parameters
    except (TypeError, ValueError):
        return False


class Loop:
    """The episode loop of `planner` in `env`, from `world` (the environment's world model now).

    `steps`: the episode ends after this many steps whatever the environment says (None: when
    the environment says so or after FINISH). `counter`: a work counter read around the
    planner's calls (`Turn.rows`). `done` is the environment's `done` at the start (a world with
    no step left: nothing to decide), then set by `act`. The planner is not updated after the
    final step (nothing is left to plan for)."""

    def __init__(self, env: Environment, planner: Planner, world: WorldModel, planner_seed: int, *,
                 steps: int | None = None, counter: Callable[[], int] | None = None):
        self.env, self.planner, self.world, self.steps = env, planner, world, steps
        self.taken = 0                      # steps executed
        self.now: WorldModel | None = None  # the world model of the planner's last update (None: reset since)
        self._count = counter or (lambda: 0)
        self._since = (0.0, 0.0, 0)         # the planner's time and work since its last choose
        self.reset(planner_seed)
        self.done = bool(env.done)

    def _timed(self, call, *args) -> float:
        r0, t0, p0 = self._count(), _wall(), _cpu()
        call(*args)
        t1, p1, r1 = _wall(), _cpu(), self._count()
        w, c, r = self._since
        self._since = (w + t1 - t0, c + p1 - p0, r + r1 - r0)
        return t1 - t0

    def reset(self, planner_seed: int) -> None:
        """Reset the planner on the current world with `planner_seed` (a replan starts here)."""
        self._since = (0.0, 0.0, 0)
        self.now = None
        self._timed(self.planner.reset, self.world, planner_seed)

    def plan(self) -> Turn:
        """The planner's decision for the current world."""
        w0, c0, r0 = self._since
        t0, p0, q0 = _wall(), _cpu(), self._count()
        decision = self.planner.choose()
        t1, p1, q1 = _wall(), _cpu(), self._count()
        self._since = (0.0, 0.0, 0)
        return Turn(decision, self.now, w0 + t1 - t0, t1 - t0, c0 + p1 - p0, p1 - p0, r0 + q1 - q0)

    def replan(self, planner_seed: int) -> Turn:
        """Plan afresh for the current world: reset with `planner_seed`, then choose."""
        self.reset(planner_seed)
        return self.plan()

    def act(self, action: Action, progress: Callable | None = None) -> Acted:
        """Execute `action` (`progress` goes to the environment's execute when it takes it),
        read the new world model and, while the episode runs, update the planner with it."""
        if self.done:
            raise RuntimeError("the episode is over")
        t0 = _wall()
        if progress is not None and _takes_progress(self.env.execute):
            result = self.env.execute(action, progress=progress)
        else:
            result = self.env.execute(action)
        world = self.env.world_model()
        act_s = _wall() - t0
        self.taken += 1
        done = (bool(result.done) or action.kind == "FINISH"
                or (self.steps is not None and self.taken >= self.steps))
        self.world, self.done = world, done
        update_s = 0.0
        if not done:
            self.now = world
            update_s = self._timed(self.planner.update, action, result.observation, world)
        return Acted(action, result, world, done, act_s, update_s)


def play(env: Environment, planner: Planner, world: WorldModel, planner_seed: int,
         counter: Callable[[], int] | None = None) -> Iterator[Turn]:
    """The loop with the planner deciding every step: `Loop(...)`, then plan and act until done.

    Yields each `Turn` right after its `choose`, before its action is executed, so that a
    consumer can stop (no further planner or environment call is made) or change the
    planner's options; `turn.result` is filled in when the loop goes on."""
    loop = Loop(env, planner, world, planner_seed, counter=counter)
    while not loop.done:
        turn = loop.plan()
        yield turn
        turn.result = loop.act(turn.decision.action).result
