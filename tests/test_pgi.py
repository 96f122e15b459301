"""Policy-graph improvement with particles (planning/pgi.py) against the exact oracle, and `dishbot plan`."""

import json

import numpy as np
import pytest

from console.cli import main as cli_main
from planning import exact
from planning.actions import Action, Observation
from planning.model import observe
from planning.planner import make_planner
from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
from planning.pgi import (annotate, evaluate, improve_round, project,
                          random_numbers)
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP
from planning.world import load_world
from tests.helpers import cup, world


def three_cups():
    # a clean cup hiding a cup seen clean, and a cup seen dirty that failed twice
    return world(cup("a", x=0.45, mem=[{"occluders": [], "observed": "clean"}]),
                 cup("b", x=0.55, occ={"a": 90}, mem=[{"occluders": ["a"], "observed": "clean"}]),
                 cup("c", x=0.45, y=0.2, fail=2, mem=[{"occluders": [], "observed": "dirty"}]))


def dirty_pair():
    return world(cup("a", x=0.45, mem=[{"occluders": [], "observed": "dirty"}]),
                 cup("b", x=0.55, per=180, occ={"a": 60}, mem=[{"occluders": ["a"], "observed": "dirty"}]))


TINY = {"worked-example": lambda: load_world("worked-example"), "three-cups": three_cups,
        "dirty-pair": dirty_pair}


# ---- monotonic improvement ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["worked-example", "eight-cups", "three-cups"])
def test_rounds_never_lower_the_value_under_common_random_numbers(name):
    # Many small, noisy problems (few particles, fresh random graphs) so that many changes are
    # accepted: with the simulations of next nodes fed other random numbers than the forward
    # pass's, this test fails on worked-example (checked by hand when it was written).
    w = three_cups() if name == "three-cups" else load_world(name)
    model = CupsPOMDP(w)
    rng = np.random.default_rng(3)
    P = 40
    gains = []
    for _ in range(15):
        states = model.states_from_world(w, P, rng)
        weights = np.full(P, 1.0 / P)
        graph = PolicyGraph.random(model, 3, 3, rng)
        for _ in range(2):
            U = random_numbers(model, rng, 3, P)
            before = evaluate(model, graph, states, weights, U)
            res = improve_round(model, graph, states, weights, rng, U=U)
            assert res.value_before == pytest.approx(before, abs=1e-12)
            after = evaluate(model, graph, states, weights, U)
            assert after >= before - 1e-9, (before, after)
            gains.append(after - before)
    assert max(gains) > 0  # rounds do improve random graphs (the test can fail)


def test_an_improved_node_is_valued_on_the_samples_the_forward_pass_uses():
    # the value the backward pass credits the root with equals the forward pass of the new graph
    w = load_world("worked-example")
    model = CupsPOMDP(w)
    rng = np.random.default_rng(0)
    P = 200
    states = model.states_from_world(w, P, rng)
    weights = np.full(P, 1.0 / P)
    graph = PolicyGraph.random(model, 2, 3, rng)
    U = random_numbers(model, rng, 2, P)
    improve_round(model, graph, states, weights, rng, U=U, reseed=False)
    v1 = evaluate(model, graph, states, weights, U)
    # a second round on the same samples cannot find anything better for the root
    improve_round(model, graph, states, weights, rng, U=U, reseed=False)
    assert evaluate(model, graph, states, weights, U) >= v1 - 1e-12


# ---- decisions ------------------------------------------------------------------------------


@pytest.mark.parametrize("horizon,expected", [(1, "FINISH"), (2, "LIFT:front"), (3, "LIFT:front")])
def test_dirty_behind_clean_first_action(horizon, expected):
    w = load_world("worked-example")
    assert str(CupsPOMDP(w).action(exact.solve(w, horizon).action)) == expected  # the oracle agrees
    p = make_planner("pomdp", horizon=horizon)
    p.reset(w, 0)
    d = p.choose()
    assert str(d.action) == expected
    assert d.graph.horizon == horizon


# The gaps over seeds (the statistic: mean and worst of 5 seeds per case, docs/planner.md's
# table) are `python -m scripts.pgi_gaps`; the tests keep one seed of each case.


@pytest.mark.parametrize("name", sorted(TINY))
def test_width_that_represents_the_optimal_tree_reaches_the_optimum_t2(name):
    w = TINY[name]()
    opt = exact.solve(w, 2).value
    p = PolicyGraphPlanner(horizon=2, width=5, particles=1000)
    p.reset(w, 0)
    gap = opt - p.choose().graph.exact_value(w)
    assert -1e-9 <= gap <= 0.05, (name, gap)


def test_width_that_represents_the_optimal_tree_reaches_the_optimum_t3():
    # T = 3, W = 7 >= the distinct sub-policies of a 2-object optimal tree. The improvement is a
    # local search, so a seed can end in a local optimum (every seed of docs/planner.md's table is
    # within 0.006 of the optimum).
    w = load_world("worked-example")
    opt = exact.solve(w, 3).value
    p = PolicyGraphPlanner(horizon=3, width=7, particles=1000)
    p.reset(w, 0)
    gap = opt - p.choose().graph.exact_value(w)
    print(f"T=3 W=7 gap {gap:.3f}")
    assert gap >= -1e-9  # nothing beats the optimum: the oracle and the planner agree on the model
    assert gap <= 0.05, gap


@pytest.mark.parametrize("name", sorted(TINY))
def test_gap_at_width_3_is_reported_and_not_negative(name):
    w = TINY[name]()
    for T in (2, 3):
        opt = exact.solve(w, T).value
        p = PolicyGraphPlanner(horizon=T, width=3, particles=500)
        p.reset(w, 0)
        gap = opt - p.choose().graph.exact_value(w)
        print(f"{name} T={T} W=3 gap {gap:.4f}")
        assert gap >= -1e-9
        assert gap <= 1.0  # far worse would mean the search is broken


@pytest.mark.parametrize("name", ["worked-example", "three-cups"])
def test_value_estimate_matches_exact_evaluation_within_sampling_error(name):
    w = TINY[name]()
    p = PolicyGraphPlanner(horizon=3, width=3, particles=4000)
    p.reset(w, 1)
    d = p.choose()
    ex = d.graph.exact_value(w)
    se = d.info["value_se"]
    assert se > 0
    assert abs(d.value - ex) <= 4 * se + 1e-6, (d.value, ex, se)


def test_same_seed_same_graph():
    w = load_world("eight-cups")
    ds = []
    for _ in range(2):
        p = PolicyGraphPlanner(particles=60, offline_rounds=3)
        p.reset(w, 11)
        ds.append(p.choose())
    assert ds[0].action == ds[1].action and ds[0].value == ds[1].value
    assert np.array_equal(ds[0].graph.actions, ds[1].graph.actions)
    assert np.array_equal(ds[0].graph.next, ds[1].graph.next)


def test_candidates_at_the_root_are_legal():
    w = world(cup("a", loc="dishwasher", mem=[{"occluders": [], "observed": "dirty"}]),
              cup("b", y=0.2, mem=[{"occluders": [], "observed": "dirty"}]))
    p = PolicyGraphPlanner(particles=100, offline_rounds=3)
    p.reset(w, 0)
    d = p.choose()
    assert d.action in (Action("FINISH"), Action("LIFT", "b"), Action("WASH", "b"))
    assert d.action == Action("WASH", "b")


# ---- online -----------------------------------------------------------------------------------


def test_update_shifts_along_the_real_observation_and_runs_online_rounds():
    w = load_world("worked-example")
    p = PolicyGraphPlanner(particles=300)
    p.reset(w, 0)
    d = p.choose()
    assert d.info["rounds"] == 10
    g = d.graph
    obs = Observation(True, ("D", "-"))
    code = g.model.obs_code(obs)
    child = int(g.next[0][0, code])
    expected_action = int(g.actions[1, child])
    expected_edges = g.next[1][child].copy()
    w2 = observe(w, d.action, obs)
    p.update(d.action, obs, w2)
    assert p.graph.root_action == expected_action
    assert np.array_equal(p.graph.next[0][0], expected_edges) or p.graph.horizon == 1
    d2 = p.choose()
    assert d2.info["rounds"] == 4 and not d2.info["rebuilt"]
    # the back cup is now known dirty (seen with the front cup lifted): wash it
    assert d2.action == Action("WASH", "back")
    assert p.choose() is d2  # no new rounds without an update


def test_override_rebuilds_from_scratch():
    w = load_world("worked-example")
    p = PolicyGraphPlanner(particles=100)
    p.reset(w, 0)
    assert p.choose().action == Action("LIFT", "front")
    other = Action("WASH", "back")
    obs = Observation(False, ())
    p.update(other, obs, observe(w, other, obs))
    d = p.choose()
    assert d.info["rebuilt"] and d.info["rounds"] == 10


def test_look_ahead_shrinks_at_the_end_of_the_episode():
    w = load_world("worked-example")
    w = w.with_objects(w.objects, step=9)
    p = PolicyGraphPlanner(horizon=3, particles=200)
    p.reset(w, 0)
    d = p.choose()
    assert d.graph.horizon == 1
    assert d.action == Action("FINISH")  # with one step left, LIFT cannot pay off (T=1 optimum)


def test_online_step_through_an_episode():
    from planning.simulation import run_episode

    w = load_world("eight-cups")
    res = run_episode(w, PolicyGraphPlanner(particles=60, offline_rounds=2, online_rounds=1), 1, 2)
    assert 1 <= len(res.steps) <= 10
    assert np.isfinite(res.total_reward)


def test_bad_parameters_are_usage_errors():
    from planning.errors import UsageError

    for kw in ({"width": 0}, {"horizon": -1}, {"particles": 0}, {"particles": 2.5}):
        with pytest.raises(UsageError):
            PolicyGraphPlanner(**kw)


# ---- dishbot plan -------------------------------------------------------------------------------


def test_plan_command_text_json_and_dot(tmp_path, capsys):
    dot = tmp_path / "g.dot"
    assert cli_main(["plan", "worked-example", "--particles", "200", "--dot", str(dot)]) == 0
    out = capsys.readouterr().out
    assert "next action  LIFT:front" in out and "layer 2" in out
    assert dot.read_text().startswith('digraph "worked-example"')
    assert cli_main(["plan", "worked-example", "--particles", "200", "--json", "--seed", "3"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["action"] == "LIFT:front" and data["graph"]["root"] == "0.0"
    assert data["graph"]["horizon"] == 3 and data["method"] == "exact" and data["particles"] is None


def test_plan_command_bad_input_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"objects": [{"id": "a", "location": "table", "centroid": [0.5, 0, 0.05],
                                            "perimeter": 100, "occluders": {"a": 3}}]}))
    assert cli_main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "occlude itself" in err and len(err.strip().splitlines()) == 1
    assert cli_main(["plan", "single-cup", "--horizon", "0"]) == 2
    assert cli_main(["plan", "single-cup", "--dot", str(tmp_path / "no" / "g.dot")]) == 2


def test_reseeding_paths_prefer_promising_actions_but_keep_every_action_possible():
    from planning.pgi import path_action_probabilities

    w = load_world("eight-cups")
    m = CupsPOMDP(w)
    states = m.states_from_world(w, 64, np.random.default_rng(0))
    weights = np.full(64, 1 / 64)
    acts = np.arange(1, m.n_actions)
    uni = path_action_probabilities(m, states, weights, acts, greedy=0.0)
    assert np.allclose(uni, 1 / len(acts))
    p = path_action_probabilities(m, states, weights, acts, greedy=0.5)
    assert p.sum() == pytest.approx(1.0) and (p >= 0.5 / len(acts) - 1e-12).all()
    best = {str(m.action(a)) for a in acts[np.argsort(p)[-2:]]}
    assert best == {"WASH:cup1", "WASH:cup3"}  # the two cups seen dirty in plain view
    pa = dict(zip((str(m.action(a)) for a in acts), p))
    assert pa["LIFT:cup2"] > pa["WASH:cup2"]  # washing a cup seen clean costs -10


def test_step_times_reports_offline_and_online_steps():
    from planning.particle_planner import step_times

    r = step_times(load_world("worked-example"), particles=30, episodes=1, seed=2)
    assert len(r["offline_s"]) == 1 and len(r["rewards"]) == 1
    assert len(r["online_s"]) == len(r["online_cpu_s"])
    assert all(x >= 0 for x in r["online_s"] + r["offline_cpu_s"])


def test_lift_front_is_robust_across_seeds_on_the_drake_capture_of_dirty_behind_clean():
    """Regression: the Drake camera sees the back cup only ~25 % occluded (TOT 362, TOU 75).
    Exact expectimax prefers LIFT of the front cup (-0.56) to FINISH (-1.50) at T = 3; with
    re-seeding observations sampled from the belief, about 1 seed in 40 stayed at FINISH."""
    from planning.exact import solve
    from planning.planner import make_planner
    from tests.helpers import cup, world

    w = world(cup("obj1", x=0.5135, per=362, occ={"obj2": 75}, mem=[{"occluders": ["obj2"], "observed": "clean"}]),
              cup("obj2", x=0.6328, per=426, mem=[{"occluders": [], "observed": "clean"}]))
    assert solve(w, 3).action == 2  # LIFT:obj2
    firsts = set()
    for seed in range(24):
        p = make_planner("pomdp", horizon=3)
        p.reset(w, seed)
        firsts.add(str(p.choose().action))
    assert firsts == {"LIFT:obj2"}
