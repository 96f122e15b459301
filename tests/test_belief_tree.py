"""The factored exact belief (planning/belief_tree.py) and its compiled kernel (planning/kernel_exact.py)
against the enumerating exact solver (planning/exact.py, CupsPOMDP.likelihood on every dirtiness vector)."""

import numpy as np
import pytest

from planning import belief_tree as BT
from planning import exact, kernel_exact as KX, pgi_exact as X
from planning.policy_graph import PolicyGraph
from planning.pomdp import CupsPOMDP
from planning.world import load_world
from tests.helpers import cup, world
from tests.test_pgi import TINY, dirty_pair, three_cups


def lifted_and_washed():
    # a cup behind two occluders (one lifted once before), a cup in the dishwasher, a cup with
    # failed grasps, memory in two settings: exercises settings, removal, counts and "none" symbols
    return world(cup("a", x=0.45, succ=1, mem=[{"occluders": [], "observed": "clean"}]),
                 cup("b", x=0.45, y=0.1, mem=[{"occluders": [], "observed": "dirty"}]),
                 cup("c", x=0.56, y=0.05, per=200, occ={"a": 60, "b": 40},
                     mem=[{"occluders": ["a", "b"], "observed": "clean"}, {"occluders": ["b"], "observed": "dirty"}]),
                 cup("d", x=0.6, fail=2, mem=[{"occluders": [], "observed": "dirty"}]),
                 cup("e", x=0.5, loc="dishwasher"))


WORLDS = {**TINY, "lifted-and-washed": lifted_and_washed, "dirty-pair": dirty_pair, "three-cups": three_cups}


def solve_factored(w, T):
    """Expectimax on the factored belief (the test's own, written plainly)."""
    model = CupsPOMDP(w)

    def value(b, h):
        if h == 0 or b.done[0]:
            return float(BT.terminal(model, b)[0])
        acts = np.nonzero(model.legal_mask(b.on[0]))[0]
        return max(q(b, int(a), h) for a in acts)

    def q(b, a, h):
        out = BT.expand(model, b, [a])
        return sum(out.prob[i] * (out.reward[i] + value(out.beliefs.take([i]), h - 1)) for i in range(len(out.row)))

    b0 = BT.root_belief(model, w)
    acts = np.nonzero(model.legal_mask(b0.on[0]))[0]
    return {int(a): q(b0, int(a), T) for a in acts}


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_factored_expectimax_equals_the_enumerating_solver(name):
    w = WORLDS[name]()
    for T in (1, 2, 3):
        sol = exact.solve(w, T)
        q = solve_factored(w, T)
        assert set(q) == set(sol.q)
        for a in q:
            assert q[a] == pytest.approx(sol.q[a], abs=1e-10), (name, T, a)


@pytest.mark.parametrize("name", sorted(WORLDS))
def test_graph_values_equal_the_enumerating_policy_evaluation(name):
    w = WORLDS[name]()
    model = CupsPOMDP(w)
    root = BT.root_belief(model, w)
    rng = np.random.default_rng(5)
    for _ in range(4):
        g = PolicyGraph.random(model, 3, 3, rng)
        want = exact.evaluate_policy(w, 3, *g.as_plan())
        assert exact.evaluate_policy_factored(w, 3, *g.as_plan()) == pytest.approx(want, abs=1e-10)
        for kernel in ("numpy", "numba"):
            assert X.forward(model, g, root, kernel).value == pytest.approx(want, abs=1e-10)
            v = X.node_values(model, g, root, np.zeros(1, dtype=np.int64), 0, kernel)[0]
            assert v == pytest.approx(want, abs=1e-10)


@pytest.mark.parametrize("name", ["lifted-and-washed", "eight-cups"])
def test_kernel_expand_is_the_numpy_expand(name):
    w = WORLDS[name]() if name in WORLDS else load_world(name)
    model = CupsPOMDP(w)
    root = BT.root_belief(model, w)
    rng = np.random.default_rng(0)
    g = PolicyGraph.random(model, 3, 3, rng)
    for layer in X.forward(model, g, root, "numpy").layers:
        acts = rng.integers(0, model.n_actions, len(layer.node))
        for symbols in (True, False):
            a = BT.expand(model, layer.beliefs, acts, symbols)
            b = KX.expand(model, layer.beliefs, acts, symbols)
            assert np.array_equal(a.row, b.row) and np.array_equal(a.obs, b.obs)
            for x, y in ((a.prob, b.prob), (a.reward, b.reward), (a.beliefs.p, b.beliefs.p)):
                np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
            for f in ("on", "ns", "nf", "mem", "done"):
                assert np.array_equal(getattr(a.beliefs, f), getattr(b.beliefs, f))


def test_outcomes_sum_to_one_and_posteriors_average_to_the_prior():
    w = lifted_and_washed()
    model = CupsPOMDP(w)
    b = BT.root_belief(model, w)
    for a in range(model.n_actions):
        out = BT.expand(model, b, [a])
        assert out.prob.sum() == pytest.approx(1.0, abs=1e-12)
        # a martingale: the expected posterior P(dirty) is the prior (WASH removes, so compare on-table mass)
        np.testing.assert_allclose(out.prob @ out.beliefs.p, b.p[0], atol=1e-12)
