"""The one episode loop (planning/loop.py): `play` and the sessions' `Episode` both run it."""

import pytest

from planning.actions import Action
from planning.loop import Loop, play
from planning.planner import make_planner
from planning.seeds import child_seeds
from planning.simulation import SimulatedEnvironment
from planning.world import load_world
from sessions.episode import Episode


class _Calls:
    """Wraps a planner and logs its calls (name, and the world's step for reset/update)."""

    def __init__(self, inner, log):
        self.inner, self.log, self.name = inner, log, inner.name

    def reset(self, world, seed):
        self.log.append(("reset", world.step, seed))
        self.inner.reset(world, seed)

    def choose(self):
        self.log.append(("choose",))
        return self.inner.choose()

    def update(self, action, observation, world):
        self.log.append(("update", str(action), world.step))
        self.inner.update(action, observation, world)


def test_episode_and_play_are_one_loop():
    """A session's Episode in --auto and `play` make the same planner calls in the same order,
    the same actions and rewards, from the same seeds (the Episode's planner seed is the run
    seed's planner child)."""
    world = load_world("eight-cups")
    seed, env_seed = 4, 11
    plan_seed = child_seeds(seed)[1]
    log_play, log_episode = [], []
    turns = list(play(SimulatedEnvironment(world, env_seed), _Calls(make_planner("heuristic-history"), log_play),
                      world, plan_seed))
    episode = Episode(SimulatedEnvironment(world, env_seed), _Calls(make_planner("heuristic-history"), log_episode),
                      seed=seed, steps=world.episode_steps)
    records = episode.run_auto()
    assert log_play == log_episode and log_play[0] == ("reset", 0, plan_seed)
    assert [str(t.decision.action) for t in turns] == [str(r.action) for r in records]
    assert [t.result.reward for t in turns] == [r.reward for r in records]
    assert [t.result.observation for t in turns] == [r.observation for r in records]
    assert log_play[-1] == ("choose",)  # not updated after the final step


def test_loop_override_replan_and_step_limit():
    """The caller may execute another action than the planner's, replan with a seed (reset on
    the current world), and the loop stops at its step limit without updating the planner."""
    world = load_world("eight-cups")
    log = []
    env = SimulatedEnvironment(world, 0)
    loop = Loop(env, _Calls(make_planner("heuristic"), log), world, 5, steps=2)
    first = loop.plan()
    assert first.now is None and first.plan_s >= first.choose_s >= 0.0
    override = Action("LIFT", world.ids[-1])
    assert override != first.decision.action
    acted = loop.act(override)
    assert not acted.done and acted.world is env.world_model() is loop.world and loop.now is loop.world
    assert log[-1] == ("update", str(override), 1)
    again = loop.replan(9)
    assert log[-2:] == [("reset", 1, 9), ("choose",)] and again.now is None
    last = loop.act(again.decision.action)
    assert last.done and loop.done and last.update_s == 0.0 and not env.done  # the loop's limit, not the world's
    assert log[-1] == ("choose",)
    with pytest.raises(RuntimeError, match="over"):
        loop.act(again.decision.action)


def test_loop_counts_the_planners_work_and_starts_done_when_no_step_is_left():
    world = load_world("eight-cups")
    work = iter(range(0, 1000, 7))
    loop = Loop(SimulatedEnvironment(world, 0), make_planner("heuristic"), world, 0, counter=lambda: next(work))
    assert loop.plan().rows == 14  # read around reset, then around choose: two calls, 7 each
    spent = world.with_objects(world.objects, episode_steps=2, step=2)
    assert Loop(SimulatedEnvironment(spent, 0), make_planner("heuristic"), spent, 0).done
