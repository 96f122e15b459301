"""The planner's estimate of every legal first action (the console's override list) and the
operator's replan: against the exact solver, and without changing later plans."""

from __future__ import annotations

import math

import pytest

from planning import exact
from planning.pgi import PolicyGraphPlanner
from planning.pomdp import CupsPOMDP
from planning.world import load_world
from sessions.setup import open_episode


@pytest.mark.parametrize("horizon", [1, 2])
def test_each_legal_action_is_valued_as_the_exact_solver_values_it(horizon):
    world = load_world("worked-example")
    model = CupsPOMDP(world)
    oracle = exact.solve(world, horizon)
    planner = PolicyGraphPlanner(horizon=horizon, particles=2000)
    planner.reset(world, 0)
    planner.choose()
    values = planner.action_values()
    assert {str(a) for a in values} == {str(model.action(a)) for a in oracle.q}
    for a, q in oracle.q.items():
        # 2000 particles: the estimates' standard errors are about 0.1 here
        assert math.isclose(values[model.action(a)], q, abs_tol=0.3), (model.action(a), values, oracle.q)


def test_asking_for_the_values_changes_no_later_plan():
    world = load_world("eight-cups")
    a, b = PolicyGraphPlanner(), PolicyGraphPlanner()
    a.reset(world, 3)
    b.reset(world, 3)
    first_a, first_b = a.choose(), b.choose()
    a.action_values()
    a.action_values()
    assert (first_a.action, first_a.value) == (first_b.action, first_b.value)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


def test_replan_uses_a_recorded_seed_and_verify_repeats_it(tmp_path):
    from sessions.reader import read_session
    from sessions.verify import verify_session

    path = str(tmp_path / "s.mcap")
    episode = open_episode(env="simulated", source="eight-cups", planner="pomdp", params={},
                           seed=4, steps=3, record=path)
    with episode:
        first = episode.plan()
        again = episode.replan()
        assert episode.decision is again and again is not first
        episode.step(chooser="operator-approve")
        episode.step(chooser="planner")
    session = read_session(path)
    seeds = session.steps[0].decision["replans"]
    assert len(seeds) == 1 and "replans" not in session.steps[1].decision
    assert verify_session(session).ok
