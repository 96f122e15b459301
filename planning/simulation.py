"""The paper's simulated-dynamics environment (section 4.1) and an episode runner.

Per run: the true dirtiness is sampled from the initial belief (the attribute probability
of the world model's memory); hidden per-object grasp counts n_i ~ Gamma(shape 0.2,
scale 5.0), n_succ_i ~ Uniform(0, n_i), n_fail_i = n_i - n_succ_i, constant in the run;
the true grasp probability is the Beta mean with these hidden counts and the current
occlusion prior. The world then evolves with the model's own dynamics (`CupsPOMDP`), for
`episode_steps` steps or until FINISH; the 10th step's reward includes the penalty for
dirty objects left on the table.

The robot sees what the model says it sees: locations, grasp outcomes (its own grasp
counts grow from the world model's) and the observed symbols (`model.observe`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.actions import Action
from planning.model import observe, dirty_probability
from planning.loop import play
from planning.planner import Planner, StepResult
from planning.pomdp import CupsPOMDP
from planning.world import WorldModel


class SimulatedEnvironment:
    """Implements the Environment contract (`planning.planner.Environment`) with the model's dynamics."""

    def __init__(self, world: WorldModel, seed: int, *, dirty: np.ndarray | None = None,
                 hidden_counts: tuple[np.ndarray, np.ndarray] | None = None):
        self.model = CupsPOMDP(world)
        self.rng = np.random.default_rng(seed)
        n = self.model.n_objects
        self.truth = self.model.states_from_world(world, 1, self.rng)
        if dirty is None:
            dirty = self.rng.random(n) < dirty_probability(world)
        self.truth.dirty[0] = np.asarray(dirty, dtype=bool)
        if hidden_counts is None:
            total = self.rng.gamma(0.2, 5.0, size=n)
            succ = self.rng.uniform(0.0, total)
            hidden_counts = (succ, total - succ)
        self.hidden_succ, self.hidden_fail = (np.asarray(c, dtype=float) for c in hidden_counts)
        self._world = world
        self.total_reward = 0.0
        self.done = world.steps_left == 0

    def world_model(self) -> WorldModel:
        return self._world

    @property
    def dirty(self) -> np.ndarray:
        return self.truth.dirty[0].copy()

    def execute(self, action: Action, progress=None) -> StepResult:
        """One step of the model's dynamics (`progress` is ignored: nothing moves here)."""
        if self.done:
            raise RuntimeError("the episode is over")
        m = self.model
        if action.kind != "FINISH" and self._world.object(action.target).infeasible is not None:
            # known infeasible (contract 3): not executed, no reward, the step passes
            self._world = self._world.with_objects(self._world.objects, step=self._world.step + 1)
            self.done = self._world.steps_left == 0
            reward = float(m.terminal_value(self.truth)[0]) if self.done else 0.0
            self.total_reward += reward
            return StepResult(None, reward, None, self.done,
                              {"infeasible": self._world.object(action.target).infeasible})
        a = m.action_index(action)
        self.truth.n_succ[0] = self.hidden_succ
        self.truth.n_fail[0] = self.hidden_fail
        nxt, obs, rew = m.step(self.truth, a, m.random_numbers(self.rng, 1))
        self.truth = nxt
        reward = float(rew[0])
        if action.kind == "FINISH":
            observation, grasp = None, None
        else:
            observation = m.observation(int(obs[0]))
            grasp = observation.grasp
        self._world = observe(self._world, action, observation)
        self.done = action.kind == "FINISH" or self._world.steps_left == 0
        if self.done and action.kind != "FINISH":
            reward += float(m.terminal_value(self.truth)[0])
        self.total_reward += reward
        return StepResult(observation, reward, grasp, self.done)

    def final_summary(self) -> dict:
        on_table = self.truth.on_table[0]
        dirty = self.truth.dirty[0]
        ids = self.model.ids
        return {
            "in_dishwasher": [ids[i] for i in np.nonzero(~on_table)[0]],
            "dirty_on_table": [ids[i] for i in np.nonzero(on_table & dirty)[0]],
            "clean_in_dishwasher": [ids[i] for i in np.nonzero(~on_table & ~dirty)[0]],
            "total_reward": self.total_reward,
        }


@dataclass
class EpisodeResult:
    total_reward: float
    steps: list[dict]
    final: dict
    plan_s: list[float]


def run_episode(world: WorldModel, planner: Planner, env_seed: int, planner_seed: int,
                steps: int | None = None) -> EpisodeResult:
    """One episode of `planner` in the simulated dynamics (`plan_s`: each `choose`'s wall time)."""
    if steps is not None:
        world = world.with_objects(world.objects, episode_steps=steps, step=0)
    env = SimulatedEnvironment(world, env_seed)
    turns = list(play(env, planner, world, planner_seed))
    log = [{"action": str(t.decision.action), "observation": str(t.result.observation) if t.result.observation else None,
            "reward": t.result.reward} for t in turns]
    return EpisodeResult(env.total_reward, log, env.final_summary(), [t.choose_s for t in turns])
