"""The planner's estimate of every legal first action (the console's override list) and the
operator's replan: against the exact solver, and without changing later plans."""

from __future__ import annotations

import math

import pytest

from planning import exact
from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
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
        v, se = values[model.action(a)]
        assert math.isclose(v, q, abs_tol=0.3) and 0 < se < 0.2, (model.action(a), values, oracle.q)


@pytest.mark.parametrize("name,horizon", [("worked-example", 1), ("worked-example", 3), ("sim-3", 3)])
def test_the_default_planner_values_each_legal_action_within_0_1_of_its_optimum(name, horizon):
    # the `pomdp` planner's override-list values: exact values of graphs it holds (se 0), at most
    # the action's optimum and within 0.1 of it (issue 22); its choice is an optimal action
    from planning.planner import make_planner

    world = load_world(name)
    model = CupsPOMDP(world)
    oracle = exact.solve(world, horizon)
    planner = make_planner("pomdp", horizon=horizon)
    planner.reset(world, 0)
    d = planner.choose()
    values = planner.action_values()
    assert {str(a) for a in values} == {str(model.action(a)) for a in oracle.q}
    for a, q in oracle.q.items():
        v, se = values[model.action(a)]
        assert se == 0.0 and q - 0.1 <= v <= q + 1e-9, (model.action(a), v, q)
    assert oracle.q[model.action_index(d.action)] >= oracle.value - 1e-9
    assert values[d.action][0] == pytest.approx(d.value, abs=1e-12)  # the plan panel's number is the list's


@pytest.mark.parametrize("planner", ["particles", "exact"])
def test_asking_for_the_values_changes_no_later_plan(planner):
    from planning.planner import make_planner

    world = load_world("eight-cups")
    a, b = (make_planner("pomdp", method=planner, particles=200) for _ in range(2))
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
