"""The heuristics and the simulated-dynamics environment."""

import numpy as np
import pytest

from planning.actions import Action, Observation
from planning.heuristics import HeuristicPlanner, HistoryHeuristicPlanner
from planning.model import observe
from planning.planner import make_planner
from planning.seeds import run_seeds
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
