"""POMCP against the exact solver, its determinism, tree reuse and node beliefs."""

import numpy as np
import pytest

from helpers import cup, world
from planning import exact
from planning.actions import Action, Observation
from planning.errors import UsageError
from planning.model import dirty_probability, legal_actions, observe
from planning.planner import make_planner
from planning.pomcp import POMCPPlanner
from planning.pomdp import CupsPOMDP
from planning.simulation import run_episode
from planning.world import load_world


def decide(w, seed=0, **kw):
    p = POMCPPlanner(**kw)
    p.reset(w, seed)
    return p, p.choose()


@pytest.mark.parametrize("seed", [0, 1])
def test_first_action_matches_exact_on_dirty_behind_clean(seed):
    w = load_world("worked-example")
    sol = exact.solve(w, 3)
    model_action = CupsPOMDP(w).action(sol.action)
    assert str(model_action) == "LIFT:front"
    _, d = decide(w, seed, horizon=3, simulations=20000)
    assert d.action == model_action
    # UCT's mean return includes exploration below the root: it approaches the optimum from below
    assert sol.value - 0.5 < d.value < sol.value + 0.15


def test_horizon_one_finishes_like_exact():
    w = load_world("worked-example")
    sol = exact.solve(w, 1)
    assert sol.action == 0
    _, d = decide(w, horizon=1, simulations=3000)
    assert d.action == Action("FINISH")
    assert d.value == pytest.approx(sol.value, abs=0.15)  # FINISH's value is -5 E[dirty], sampled


@pytest.mark.parametrize("build, horizon, kw", [
    # a cup seen dirty in plain view and one seen clean: WASH the dirty one
    (lambda: world(cup("a", mem=[{"occluders": [], "observed": "dirty"}]),
                   cup("b", y=0.1, mem=[{"occluders": [], "observed": "clean"}])), 2, {}),
    # three cups seen clean in plain view: nothing to gain, FINISH
    (lambda: world(*[cup(c, y=0.1 * i, mem=[{"occluders": [], "observed": "clean"}])
                     for i, c in enumerate("abc")]), 2, {}),
    # a clean front cup hides two cups: LIFT it (exact: -2.32 against FINISH -4.60). UCT starves
    # the LIFT at the default exploration constant (its early mean returns are poor); it needs
    # an exploration constant of the returns' spread and more simulations.
    (lambda: world(cup("f", mem=[{"occluders": [], "observed": "clean"}]),
                   cup("b1", x=0.6, y=0.05, occ={"f": 90}, mem=[{"occluders": ["f"], "observed": "clean"}]),
                   cup("b2", x=0.6, y=-0.05, occ={"f": 100}, mem=[{"occluders": ["f"], "observed": "clean"}])),
     3, dict(exploration=20.0, simulations=60000)),
])
def test_first_action_matches_exact_on_tiny_worlds(build, horizon, kw):
    w = build()
    sol = exact.solve(w, horizon)
    gap = sorted(sol.q.values())[-1] - sorted(sol.q.values())[-2]
    assert gap > 0.3, "the test world must have a clear optimum"
    _, d = decide(w, horizon=horizon, **{"simulations": 15000, **kw})
    assert CupsPOMDP(w).action_index(d.action) == sol.action


def test_same_seed_same_result_and_different_seed_differs():
    w = load_world("eight-cups")
    _, a = decide(w, 7, simulations=1500)
    _, b = decide(w, 7, simulations=1500)
    _, c = decide(w, 8, simulations=1500)
    assert (a.action, a.value, a.info["q"], a.info["root_visits"]) == (b.action, b.value, b.info["q"], b.info["root_visits"])
    assert a.info["q"] != c.info["q"]


def test_simulation_count_is_exact_and_time_budget_runs():
    w = load_world("eight-cups")
    _, d = decide(w, simulations=1000, batch=64)
    assert d.info["simulations"] == 1000
    assert sum(d.info["root_visits"].values()) == 1000
    _, t = decide(w, time_budget_s=0.05)
    assert t.info["simulations"] >= 64 and t.info["simulations"] % 64 == 0


def test_tree_reuse_after_a_real_step_and_rebuild_otherwise():
    w = load_world("worked-example")
    p, d = decide(w, horizon=3, simulations=5000)
    act, obs = Action("LIFT", "front"), Observation(True, ("C", "-"))
    child = p.tree.children[p.tree.key(p.root, p.model.action_index(act), p.model.obs_code(obs))]
    visits = p.tree.visits[child].sum()
    assert visits > 0
    p.update(act, obs, observe(w, act, obs))
    assert p.root == child and p.tree.visits[p.root].sum() == visits
    nxt = p.choose()
    assert nxt.info["reused"] and nxt.info["depth"] == 3
    assert sum(nxt.info["root_visits"].values()) == visits + 5000
    # a world that disagrees with the tree's history (the back cup already in the dishwasher)
    p2, _ = decide(w, horizon=3, simulations=5000)
    after = observe(w, act, obs)
    moved = after.with_objects([o if o.id != "back" else type(o)(**{**o.__dict__, "location": "dishwasher"})
                                for o in after.objects])
    p2.update(act, obs, moved)
    assert p2.root is None
    assert not p2.choose().info["reused"]


def test_node_particle_belief_is_the_bayes_posterior():
    """The particles simulations bring to a history node follow the posterior of that history."""
    w = load_world("worked-example")
    p, _ = decide(w, horizon=3, simulations=20000)
    act = Action("LIFT", "front")
    for obs in (Observation(True, ("D", "-")), Observation(True, ("C", "-"))):
        child = p.tree.children[p.tree.key(p.root, p.model.action_index(act), p.model.obs_code(obs))]
        b = p.node_belief(child)
        exact_p = dirty_probability(observe(w, act, obs))
        n = b["particles"]
        assert n > 200
        se = np.sqrt(exact_p * (1 - exact_p) / n) + 1e-9
        assert np.all(np.abs(b["p_dirty"] - exact_p) < 4 * se + 1e-6)


def test_horizon_is_clipped_to_the_steps_left():
    w = load_world("worked-example")
    w = w.with_objects(w.objects, step=w.episode_steps - 1)
    _, d = decide(w, horizon=3, simulations=3000)
    assert d.info["depth"] == 1 and d.action == Action("FINISH")
    over = w.with_objects(w.objects, step=w.episode_steps)
    _, d = decide(over, horizon=3, simulations=100)
    assert d.action == Action("FINISH") and d.info["simulations"] == 0


def test_episode_in_the_simulated_dynamics_reuses_the_tree():
    w = load_world("eight-cups")
    p = make_planner("pomcp", horizon=3, simulations=600, width=3, particles=100)
    reused = []
    orig = p.choose

    def spy():
        d = orig()
        reused.append(d.info.get("reused", False))
        return d

    p.choose = spy
    res = run_episode(w, p, env_seed=3, planner_seed=4)
    assert 2 <= len(res.steps) <= 10 and np.isfinite(res.total_reward)
    assert reused[0] is False and any(reused[1:])  # a real outcome that the search had simulated


@pytest.mark.parametrize("kw", [dict(horizon=0), dict(simulations=0), dict(time_budget_s=-1.0),
                                dict(exploration=-2.0), dict(rollout="greedy"), dict(batch=0)])
def test_bad_parameters_are_usage_errors(kw):
    with pytest.raises(UsageError):
        POMCPPlanner(**kw)


def test_update_with_a_new_geometry_rebuilds_the_model():
    w = load_world("worked-example")
    p, _ = decide(w, simulations=500)
    act, obs = Action("LIFT", "front"), Observation(True, ("C", "-"))
    bigger = load_world("eight-cups")
    p.update(act, obs, bigger)
    d = p.choose()
    assert p.model.n_objects == 8 and not d.info["reused"] and d.action in legal_actions(bigger)
