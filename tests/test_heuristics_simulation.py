"""The heuristics and the simulated-dynamics environment."""

import numpy as np
import pytest

from planning.actions import Action, Observation
from planning.heuristics import HeuristicPlanner, HistoryHeuristicPlanner
from planning.model import observe
from planning.planner import make_planner
from planning.seeds import run_seeds
from planning.loop import play
from planning.simulation import SimulatedEnvironment, run_episode
from planning.world import load_world
from tests.helpers import cup, world


def test_heuristics_finish_on_dirty_behind_clean():
    w = load_world("worked-example")
    for name in ("heuristic", "heuristic-history"):
        p = make_planner(name)
        p.reset(w, 0)
        assert p.choose().action == Action("FINISH")


def test_history_heuristic_turns_to_the_other_cup_after_a_failure():
    # the straws demonstration in the model: b is easier a priori, its grasp fails once
    w = world(cup("a", occ={"c": 30}, per=200, mem=[{"occluders": ["c"], "observed": "dirty"}]),
              cup("b", y=0.2, mem=[{"occluders": [], "observed": "dirty"}]),
              cup("c", x=0.4, mem=[{"occluders": [], "observed": "clean"}]))
    plain, hist = HeuristicPlanner(), HistoryHeuristicPlanner()
    for p in (plain, hist):
        p.reset(w, 0)
        assert p.choose().action == Action("WASH", "b")
    after = observe(w, Action("WASH", "b"), Observation(False, ()))
    assert after.object("b").grasp_failure == 1
    for p in (plain, hist):
        p.update(Action("WASH", "b"), Observation(False, ()), after)
    assert plain.choose().action == Action("WASH", "b")
    assert hist.choose().action == Action("WASH", "a")


def test_simulated_environment_samples_truth_and_counts_deterministically():
    w = load_world("eight-cups")
    a, b = SimulatedEnvironment(w, 7), SimulatedEnvironment(w, 7)
    assert np.array_equal(a.dirty, b.dirty)
    assert np.array_equal(a.hidden_succ, b.hidden_succ)
    assert (a.hidden_succ >= 0).all() and (a.hidden_fail >= 0).all()


def test_episode_ends_after_ten_steps_with_penalty():
    w = world(cup("a", mem=[{"occluders": [], "observed": "clean"}]))
    env = SimulatedEnvironment(w, 0, dirty=np.array([True]), hidden_counts=(np.zeros(1), np.full(1, 1e6)))
    total = 0.0
    for _ in range(10):
        res = env.execute(Action("LIFT", "a"))
        total += res.reward
    assert env.done
    assert total == pytest.approx(10 * -0.5 - 5.0)
    assert env.final_summary()["dirty_on_table"] == ["a"]


def test_same_seed_same_episode():
    w = load_world("eight-cups")
    e, p = run_seeds(3, 5)
    r1 = run_episode(w, make_planner("heuristic-history"), e, p)
    r2 = run_episode(w, make_planner("heuristic-history"), e, p)
    assert r1.total_reward == r2.total_reward and r1.steps == r2.steps


def test_play_is_the_loop_of_run_episode_and_stops_when_asked():
    """`play` (the one episode loop of the simulated dynamics): the turns of a full episode are
    run_episode's steps; a consumer that stops after the first decision leaves the environment
    untouched; a world with no step left is reset only."""
    world = load_world("eight-cups")
    e, p = run_seeds(3, 5)
    res = run_episode(world, make_planner("heuristic"), e, p)
    env = SimulatedEnvironment(world, e)
    turns = list(play(env, make_planner("heuristic"), world, p))
    assert [str(t.decision.action) for t in turns] == [s["action"] for s in res.steps]
    assert [t.result.reward for t in turns] == [s["reward"] for s in res.steps]
    assert turns[0].now is None and all(t.now is not None for t in turns[1:])
    assert env.total_reward == res.total_reward
    env = SimulatedEnvironment(world, e)
    first = next(play(env, make_planner("heuristic"), world, p))
    assert first.result is None and env.total_reward == 0.0 and not env.done
    done = world.with_objects(world.objects, episode_steps=2, step=2)
    assert list(play(SimulatedEnvironment(done, e), make_planner("heuristic"), done, p)) == []
