"""The model's formulas against hand-computed values (model.md's table and worked example)."""

import math

import numpy as np
import pytest

from planning import model as M
from planning.actions import Action, Observation
from planning.exact import solve
from planning.pomdp import CupsPOMDP, ParticleBelief
from planning.world import ModelParams, WorldModel, load_world
from tests.helpers import cup, world

P = ModelParams()


def test_probability_table_of_model_md():
    assert M.grasp_prior(0.0, P) == pytest.approx(0.917, abs=5e-4)
    assert M.grasp_prior(1.0, P) == pytest.approx(0.371, abs=5e-4)
    assert M.p_seen_dirty_given_dirty(0.0, P) == pytest.approx(0.917, abs=5e-4)
    assert M.p_seen_dirty_given_dirty(1.0, P) == pytest.approx(0.375, abs=5e-4)
    assert M.p_seen_clean_given_clean(0.0, P) == pytest.approx(1.0)
    assert M.p_seen_clean_given_clean(1.0, P) == pytest.approx(0.824, abs=5e-4)


def test_probabilities_are_clipped_to_unit_interval():
    hot = ModelParams(theta_grasp=(1.0, 0.5))
    assert M.grasp_prior(1.0, hot) == 1.0


def test_occlusion_ratio_three_cases():
    assert M.occlusion_ratio(190, 0) == 0.0  # TOU == 0
    assert M.occlusion_ratio(190, 100) == 1.0  # TOT - TOU (90) < TOU (100)
    assert M.occlusion_ratio(190, 90) == pytest.approx(0.9)  # 90 / (190 - 90)
    r = M.occlusion_ratio(np.array([190, 190, 190]), np.array([0, 100, 90]))
    assert np.allclose(r, [0.0, 1.0, 0.9])


def test_grasp_success_is_beta_mean_with_occlusion_prior():
    prior = M.grasp_prior(0.0, P)
    expected = (prior * 0.5 + 2) / (0.5 + 2 + 3)
    assert M.grasp_success_prob(prior, 2, 3, 0.5) == pytest.approx(expected)
    w = world(cup("a", succ=2, fail=3))
    assert M.grasp_probability(w, "a") == pytest.approx(expected)
    assert M.grasp_probability(w, "a", history=False) == pytest.approx(prior)


def test_dirty_probability_is_bayes_over_settings():
    w = world(cup("front", mem=[{"occluders": [], "observed": "clean"}]),
              cup("back", x=0.6, occ={"front": 90}, mem=[{"occluders": ["front"], "observed": "clean"},
                                                           {"occluders": [], "observed": "dirty"}]))
    r = 0.9
    like_d = (1 - math.exp(-0.895 * r - 0.087)) * math.exp(-0.087)
    like_c = math.exp(-0.193 * r) * (1 - 1.0)
    # a clean cup in plain view is never seen dirty (P(seen clean | clean, r=0) = 1)
    assert like_c == 0.0
    p = M.dirty_probability(w)
    seen_clean_if_dirty = 1 - math.exp(-0.087)
    assert p[0] == pytest.approx(seen_clean_if_dirty / (seen_clean_if_dirty + 1.0))
    assert p[1] == pytest.approx(like_d / (like_d + like_c))


def test_belief_update_against_bayes_by_hand():
    # back is hidden by front (TOU 90) and side (TOU 40), TOT 190: ratio 1 with both present.
    w = world(cup("front", x=0.4, mem=[{"occluders": [], "observed": "clean"}]),
              cup("side", x=0.45, y=0.1, mem=[{"occluders": [], "observed": "clean"}]),
              cup("back", x=0.55, occ={"front": 90, "side": 40},
                  mem=[{"occluders": ["front", "side"], "observed": "clean"}]))
    m = CupsPOMDP(w)
    rng = np.random.default_rng(0)
    belief = ParticleBelief(m, m.states_from_world(w, 20000, rng))
    ok = belief.update(m.action_index(Action("LIFT", "front")), m.obs_code(Observation(True, ("D", "-"))), rng)
    assert ok
    # prior: seen clean at r = 1; new: seen dirty at r = 40 / 150 with front lifted
    r1, r2 = 1.0, 40 / 150
    prior_d = 0.5 * (1 - math.exp(-0.895 * r1 - 0.087))
    prior_c = 0.5 * math.exp(-0.193 * r1)
    post_d = prior_d * math.exp(-0.895 * r2 - 0.087)
    post_c = prior_c * (1 - math.exp(-0.193 * r2))
    expected = post_d / (post_d + post_c)
    got = belief.dirty_probability()[2]
    assert got == pytest.approx(expected, abs=0.02)
    # the real-history belief of the world after the same observation agrees exactly
    after = M.observe(w, Action("LIFT", "front"), Observation(True, ("D", "-")))
    assert M.dirty_probability(after)[2] == pytest.approx(expected, rel=1e-9)


def test_memory_lifting_the_same_cup_twice_gives_no_new_information():
    w = load_world("worked-example")
    m = CupsPOMDP(w)
    rng = np.random.default_rng(1)
    s = m.states_from_world(w, 5000, rng)
    lift = m.action_index(Action("LIFT", "front"))
    s1, o1, _ = m.step(s, lift, m.random_numbers(rng, len(s)))
    lifted = (o1 & 1) == 1
    s2, o2, _ = m.step(s1, lift, m.random_numbers(rng, len(s)))
    both = lifted & ((o2 & 1) == 1)
    assert both.sum() > 1000
    # the second look in the same setting repeats the remembered symbol exactly
    assert np.array_equal(o1[both] // 2, o2[both] // 2)
    # the first look was informative: both symbols occur
    syms = set((o1[lifted] // 2 % 3).tolist())
    assert syms == {1, 2}


def test_observed_objects_are_k_nearest_occluded_on_table():
    w = world(cup("a", x=0.4), cup("b", x=0.5, occ={"a": 30}), cup("c", x=0.7, occ={"a": 20}),
              cup("d", x=0.45, occ={"a": 10}, loc="dishwasher"), cup("e", x=0.42))
    assert M.observed_objects(w, "a") == ["b", "c"]
    assert M.observed_objects(w, "e") == []


def _tie_world(names, order=(0, 1, 2)):
    # k = 1: acting on the front cup reveals ONE of the two cups it hides, both 10 cm away
    # (left and right, mirror images): the tie decides which. The left one was seen clean
    # through heavy occlusion (maybe dirty), the right one seen clean in almost plain view.
    front, left, right = names
    cups = [cup(front, x=0.45, mem=[{"occluders": [], "observed": "clean"}]),
            cup(left, x=0.55, y=0.1, per=190, occ={front: 95}, mem=[{"occluders": [front], "observed": "clean"}]),
            cup(right, x=0.55, y=-0.1, per=190, occ={front: 10}, mem=[{"occluders": [front], "observed": "clean"}])]
    return world(*(cups[i] for i in order), params={"k": 1})


def test_equal_distances_go_to_the_object_listed_first_whatever_the_names():
    # model.md: ties by the order in the world model, never by id spelling. The same table
    # under names that sort the other way round must be the same model.
    a = _tie_world(["f", "a_left", "b_right"])
    b = _tie_world(["f", "z_left", "b_right"])  # "z_left" sorts after "b_right" but is listed first
    d = np.linalg.norm(np.subtract(a.objects[1].centroid, a.objects[0].centroid))
    assert d == np.linalg.norm(np.subtract(a.objects[2].centroid, a.objects[0].centroid))  # a real tie
    assert M.observed_objects(a, "f") == ["a_left"] and M.observed_objects(b, "f") == ["z_left"]
    ma, mb = CupsPOMDP(a), CupsPOMDP(b)
    assert np.array_equal(ma.cand, mb.cand) and ma.cand[0, 0] == 1
    for T in (1, 2, 3):
        sa, sb = solve(a, T), solve(b, T)
        assert sa.value == sb.value and sa.q == sb.q
    # the planner too: the same seed gives the same graph under either naming
    from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner

    decisions = []
    for w in (a, b):
        p = PolicyGraphPlanner(horizon=2, particles=100, offline_rounds=3)
        p.reset(w, 5)
        decisions.append(p.choose())
    assert decisions[0].value == decisions[1].value
    assert np.array_equal(decisions[0].graph.actions, decisions[1].graph.actions)
    # the tie matters: with the right cup listed first, it is the one revealed, and the value
    # of the same table changes (so id spelling deciding the tie would change the model)
    c = _tie_world(["f", "a_left", "b_right"], order=(0, 2, 1))
    assert M.observed_objects(c, "f") == ["b_right"]
    assert abs(solve(c, 2).value - solve(a, 2).value) > 1e-3


def test_exact_values_of_model_md_worked_example():
    w = load_world("worked-example")
    m = CupsPOMDP(w)
    values = {T: solve(w, T) for T in (1, 2, 3, 4)}
    assert m.action(values[1].action) == Action("FINISH")
    for T in (2, 3, 4):
        assert m.action(values[T].action) == Action("LIFT", "front")
    got = [round(values[T].value, 2) for T in (1, 2, 3, 4)]
    assert got == [-2.45, -1.64, -1.45, -1.39]


def test_step_rewards_and_finish():
    w = world(cup("a", mem=[{"occluders": [], "observed": "dirty"}]))
    m = CupsPOMDP(w)
    rng = np.random.default_rng(0)
    s = m.states_from_world(w, 4000, rng)
    wash = m.action_index(Action("WASH", "a"))
    s1, o, r = m.step(s, wash, m.random_numbers(rng, len(s)))
    succ = (o & 1) == 1
    assert np.all(r[succ & s.dirty[:, 0]] == 5.0)
    assert np.all(r[~succ] == -0.5)
    assert not s1.on_table[succ, 0].any() and s1.on_table[~succ, 0].all()
    # the success rate is the Beta mean at r = 0 with no history: 0.917
    assert succ.mean() == pytest.approx(M.grasp_prior(0.0, P), abs=0.02)
    s2, o2, r2 = m.step(s1, 0, m.random_numbers(rng, len(s)))
    left = s1.on_table[:, 0] & s1.dirty[:, 0]
    assert np.all(r2 == np.where(left, -5.0, 0.0)) and s2.done.all()
    # finished particles stay finished and earn nothing
    _, _, r3 = m.step(s2, wash, m.random_numbers(rng, len(s)))
    assert np.all(r3 == 0.0)


def test_likelihood_sums_to_one_over_observations():
    w = load_world("eight-cups")
    m = CupsPOMDP(w)
    s = m.states_from_world(w, 50, np.random.default_rng(3))
    for a in (m.action_index(Action("LIFT", "cup3")), m.action_index(Action("WASH", "cup4"))):
        total = np.zeros(len(s))
        for code in range(m.n_obs):
            _, lik, _ = m.likelihood(s, a, code)
            total += lik
        assert np.allclose(total, 1.0)


def test_a_toy_is_never_dirty_for_any_planner():
    # a toy seen "dirty" in plain view (a green-looking patch), and a cup behind it seen clean
    # through it: only a cup can be dirty (the scenario loader's rule; perception tells a toy
    # by its colour), so no planner washes the toy or counts it at FINISH, but a toy still
    # occludes and can be lifted to look behind it
    from planning.heuristics import HeuristicPlanner, HistoryHeuristicPlanner, heuristic_actions
    from planning.planner import make_planner

    def scene(kind):
        return world({**cup("duck", mem=[{"occluders": [], "observed": "dirty"}]), "kind": kind},
                     cup("behind", x=0.6, occ={"duck": 120}, mem=[{"occluders": ["duck"], "observed": "clean"}]))

    as_cup, as_toy = scene("cup"), scene("toy")
    assert M.dirty_probability(as_cup)[0] > 0.9
    p = M.dirty_probability(as_toy)
    assert p[0] == 0.0 and p[1] == pytest.approx(M.dirty_probability(as_cup)[1])
    assert Action("LIFT", "duck") in M.legal_actions(as_toy)
    for planner in (HeuristicPlanner(), HistoryHeuristicPlanner(), make_planner("pomdp")):
        planner.reset(as_cup, 0)
        assert planner.choose().action == Action("WASH", "duck")
        planner.reset(as_toy, 0)
        assert planner.choose().action != Action("WASH", "duck")
    model = CupsPOMDP(as_toy)
    states = model.states_from_world(as_toy, 8, np.random.default_rng(0))
    assert {str(model.action(int(a))) for a in heuristic_actions(model, states, np.arange(8))} == {"FINISH"}
    # the exact value of FINISH at once: the cup behind may be dirty, the toy never
    sol = solve(as_toy, 1)
    assert sol.q[0] == pytest.approx(as_toy.rewards.dirty_left * p[1])
    assert solve(as_cup, 1).q[0] < sol.q[0] + as_cup.rewards.dirty_left * 0.9


def test_evidence_counts_at_its_own_ratio_and_leaves_the_setting_unobserved():
    # a setting that moved away (the tracker's Evidence): its symbol counts in P(dirty) at the
    # ratio it was seen at, and a look in that setting is no longer predicted to repeat it
    from planning.pomdp import UNKNOWN

    seen = [{"occluders": ["front"], "observed": "clean"}]
    kept = world(cup("front"), cup("back", x=0.6, occ={"front": 20}, mem=seen))
    moved = world(cup("front"), {**cup("back", x=0.6, occ={"front": 20}), "evidence": [{"ratio": 0.8, "observed": "clean"}]})
    f_d, f_c = M._ratio_factors(0.8, False, moved.params)
    assert M.dirty_probability(moved)[1] == pytest.approx(np.exp(f_d) / (np.exp(f_d) + np.exp(f_c)))
    assert M.dirty_probability(moved)[1] > M.dirty_probability(kept)[1] > 0.0    # seen at 0.8, not at 20/170
    assert moved.object("back").remembered(["front"]) is None
    model = CupsPOMDP(moved)
    states = model.states_from_world(moved, 4, np.random.default_rng(0))
    slot = model.setting_slot(states, np.arange(4), np.full(4, 1), np.full(4, -1))
    assert (states.memory_at(np.arange(4), slot) == UNKNOWN).all()
    assert WorldModel.from_json(moved.to_json()).to_json() == moved.to_json()
