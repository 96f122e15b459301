"""RowStates (rows stored as small edits of base particles) against plain States: the dynamics
must give bitwise the same next states, observations, rewards and likelihoods."""

import numpy as np
import pytest

from planning.bench import rows_world
from planning.pomdp import CupsPOMDP, RowStates, States
from planning.world import load_world


def assert_same(rows: RowStates, plain: States):
    m = rows.materialize()
    for name in ("dirty", "on_table", "n_succ", "n_fail", "memory", "done"):
        assert np.array_equal(getattr(m, name), getattr(plain, name)), name
    assert np.array_equal(rows.dirty_left(), plain.dirty_left())


@pytest.mark.parametrize("world", [load_world("eight-cups"), load_world("sim-3"), rows_world(12, seed=3)],
                         ids=["eight-cups", "sim-3", "rows-12"])
@pytest.mark.parametrize("inplace", [False, True])
def test_steps_match_plain_states(world, inplace):
    model = CupsPOMDP(world)
    rng = np.random.default_rng(7)
    n, P = model.n_objects, 40
    base = model.states_from_world(world, P, rng)
    # some particles with objects already washed, to exercise the off-table cases
    base.on_table[rng.random((P, n)) < 0.15] = False
    src = rng.integers(0, P, 300)
    first = rng.integers(0, model.n_actions, len(src))
    own = np.where(first == 0, -1, (first - 1) % n)
    rows = RowStates.of(base, src, own, memory_room=1)  # little room: the patches must grow
    plain = base.take(src)
    base_copy = base.copy()
    actions = first
    for step in range(5):
        u = rng.random((len(plain), 1 + model.k))
        r1, o1, w1 = model.step(rows, actions, u, inplace=inplace)
        r2, o2, w2 = model.step(plain, actions, u, inplace=inplace)
        assert np.array_equal(o1, o2) and np.array_equal(w1, w2)
        assert np.array_equal(model.terminal_value(r1), model.terminal_value(r2))
        assert_same(r1, r2)
        # the likelihood of the sampled observations, through the same dynamics
        la = rng.integers(0, model.n_actions, len(r1))
        _, l1, _ = model.likelihood(r1, la, o1)
        _, l2, _ = model.likelihood(r2, la, o1)
        assert np.array_equal(l1, l2)
        keep = np.sort(rng.choice(len(r1), size=len(r1) * 3 // 4, replace=True))
        rows, plain = r1.take(keep), r2.take(keep)
        # later steps act on few objects (like a graph's layers) and sometimes on the own one
        pool = rng.integers(0, model.n_actions, 3)
        on_own = 1 + np.maximum(rows.own, 0) + n * rng.integers(0, 2, len(plain))  # LIFT or WASH of the own object
        actions = np.where(rng.random(len(plain)) < 0.3, on_own, pool[rng.integers(0, 3, len(plain))])
    for name in ("dirty", "on_table", "n_succ", "n_fail", "memory", "done"):
        assert np.array_equal(getattr(base, name), getattr(base_copy, name)), f"base changed: {name}"


def test_likelihood_matches_plain_states():
    world = load_world("eight-cups")
    model = CupsPOMDP(world)
    rng = np.random.default_rng(1)
    base = model.states_from_world(world, 30, rng)
    src = rng.integers(0, 30, 200)
    a = rng.integers(1, model.n_actions, 200)
    rows = RowStates.of(base, src, (a - 1) % model.n_objects)
    obs = rng.integers(0, model.n_obs, 200)
    n1, l1, w1 = model.likelihood(rows, a, obs)
    n2, l2, w2 = model.likelihood(base.take(src), a, obs)
    assert np.array_equal(l1, l2) and np.array_equal(w1, w2)
    assert (l1 > 0).any() and (l1 == 0).any()
    assert_same(n1, n2)


def test_row_storage_does_not_grow_with_the_number_of_objects():
    """What makes a planner round O(n): a row's storage (copied by take) is independent of n."""
    per_row = {}
    for n in (8, 64):
        world = rows_world(n, seed=0)
        model = CupsPOMDP(world)
        rng = np.random.default_rng(0)
        base = model.states_from_world(world, 20, rng)
        src = rng.integers(0, 20, 500)
        a = rng.integers(1, model.n_actions, 500)
        rows = RowStates.of(base, src, (a - 1) % n, memory_room=2 * 3)
        for later in ([1, 2 + n], [3, 4], [2 + n, 5]):  # two graph-like layers of few actions
            rows, _, _ = model.step(rows, np.array(later)[rng.integers(0, 2, 500)], rng.random((500, 3)), inplace=True)
        per_row[n] = sum(x.nbytes for x in rows._arrays()) / len(rows)
    assert per_row[8] == per_row[64]
    full = model.states_from_world(world, 1, rng)
    assert per_row[64] < sum(x.nbytes for x in full._arrays())
