"""The compiled inner loop (planning/kernel.py): bitwise the NumPy model, whatever the threads."""

import numpy as np
import pytest

from planning import kernel as K
from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
from planning.simulation import SimulatedEnvironment
from planning.world import load_world
from tests.test_pgi import TINY


def test_numba_is_installed():
    # a dependency in pyproject.toml: the planner's default kernel must not silently fall back
    assert K.available()


def _episode(world, steps: int, **kw):
    """(action, value, graph bytes) of every decision of a short simulated episode."""
    env = SimulatedEnvironment(world, 5)
    p = PolicyGraphPlanner(**kw)
    p.reset(world, 3)
    out = []
    for _ in range(steps):
        d = p.choose()
        out.append((str(d.action), d.value, d.graph.actions.tobytes(), d.graph.next.tobytes()))
        r = env.execute(d.action)
        if env.done:
            break
        p.update(d.action, r.observation, env.world_model())
    return out


@pytest.mark.parametrize("name", sorted(TINY))
def test_numba_kernel_gives_the_numpy_models_graphs_bitwise(name):
    w = TINY[name]()
    kw = dict(horizon=3, particles=60, offline_rounds=4, online_rounds=2)
    assert _episode(w, 3, kernel="numba", **kw) == _episode(w, 3, kernel="numpy", **kw)


def test_same_results_with_one_and_two_workers():
    w = load_world("eight-cups")
    kw = dict(horizon=3, particles=100, offline_rounds=3, online_rounds=2)
    one = _episode(w, 3, workers=1, **kw)
    two = _episode(w, 3, workers=2, **kw)
    assert one == two and len(one) == 3
    assert K.set_workers(1) == 1


def test_workers_must_be_positive():
    from planning.errors import UsageError

    with pytest.raises(UsageError):
        PolicyGraphPlanner(workers=0)


def test_without_numba_the_planner_says_so(monkeypatch):
    """A broken installation (numba missing) is a one-line error, not a NameError mid-plan."""
    from planning.errors import UsageError

    monkeypatch.setattr(K, "numba", None)
    with pytest.raises(UsageError, match="needs the numba package"):
        PolicyGraphPlanner(kernel="numba")
    PolicyGraphPlanner(kernel="numpy")  # the reference path needs no numba


def test_np_sum_is_bitwise_numpys_sum():
    # `decide` sums over observations as np.sum does (pairwise, blocks of 8): every length up to
    # past the 128 block and the halving, values of mixed magnitude and sign
    rng = np.random.default_rng(1)
    for n in list(range(0, 300)) + [511, 1000, 4097]:
        x = rng.normal(size=n) * rng.choice([1e-3, 1.0, 1e3], size=n)
        assert K.np_sum(x) == np.sum(x), n


def test_observation_distribution_is_the_sum_of_the_likelihoods_of_every_code():
    """Only the codes with non-zero likelihood are visited: bitwise the serial sum over all codes."""
    from planning.pomdp import CupsPOMDP

    for name in ("eight-cups", "worked-example"):
        w = load_world(name)
        m = CupsPOMDP(w)
        rng = np.random.default_rng(4)
        s = m.states_from_world(w, 40, rng)
        s, _, _ = m.step(s, rng.integers(1, m.n_actions, 40), m.random_numbers(rng, 40))  # varied histories
        wt = rng.random(40)
        idx = np.array([0, 3, 7, 8, 20, 39])
        for a in range(m.n_actions):
            got = K.observation_distribution(m, s, wt, a, idx)
            lik = np.stack([K.likelihood(m, s, a, o)[1] for o in range(m.n_obs)], axis=1)
            want = np.zeros(m.n_obs)
            for j in idx:
                for o in range(m.n_obs):
                    want[o] += wt[j] * lik[j, o]
            assert got.tobytes() == want.tobytes(), (name, a)
            ref = np.zeros(m.n_obs)  # and the same support as the NumPy model's likelihoods
            for o in range(m.n_obs):
                ref[o] = wt[idx] @ m.likelihood(s.take(idx), a, o)[1]
            assert np.array_equal(got > 1e-9, ref > 1e-9)


@pytest.mark.parametrize("name", ["eight-cups", "worked-example"])
def test_compiled_improve_nodes_is_bitwise_the_numpy_one(name):
    """Every layer of random graphs: the same changes, graphs and candidate values."""
    from planning.pgi import improve_nodes, project, random_numbers
    from planning.policy_graph import PolicyGraph
    from planning.pomdp import CupsPOMDP

    w = load_world(name)
    m = CupsPOMDP(w)
    rng = np.random.default_rng(7)
    for trial in range(6):
        g = PolicyGraph.random(m, 3, 3, rng)
        s = m.states_from_world(w, 50, rng)
        wt = np.full(50, 1 / 50)
        U = random_numbers(m, rng, 3, 50)
        proj = project(m, g, s, wt, U)
        for t in (2, 1, 0):
            out = {}
            for kernel in ("numba", "numpy"):
                gg, table = g.copy(), {}
                mask = np.bincount(proj.node[t], minlength=3) > 0 if t else np.arange(3) == 0
                ch = improve_nodes(m, gg, t, proj.states[t], proj.node[t], wt, np.arange(50), U, mask, kernel,
                                   table, pin=(1 + trial % (m.n_actions - 1) if t == 0 and trial % 2 else None))
                out[kernel] = (ch.tobytes(), gg.actions.tobytes(), gg.next.tobytes(), table["Q"].tobytes(),
                               None if table["edges"] is None else table["edges"].tobytes())
            assert out["numba"] == out["numpy"], (name, trial, t)


def test_compiled_annotate_and_belief_update_are_bitwise_the_numpy_ones():
    from planning.pgi import annotate, belief_update, random_numbers
    from planning.policy_graph import PolicyGraph
    from planning.pomdp import CupsPOMDP

    w = load_world("eight-cups")
    m = CupsPOMDP(w)
    rng = np.random.default_rng(2)
    s = m.states_from_world(w, 300, rng)
    wt = rng.random(300)
    g = PolicyGraph.random(m, 3, 3, rng)
    U = random_numbers(m, rng, 3, 300)
    stats = []
    for kernel in ("numba", "numpy"):
        gg = g.copy()
        annotate(m, gg, s, wt, U, kernel)
        stats.append([a.tobytes() for a in (gg.visit, gg.value, gg.p_dirty, gg.p_grasp, gg.p_on_table,
                                             gg.edge_prob)] + [gg.value_se])
    assert stats[0] == stats[1]
    for a in range(1, m.n_actions):
        for o in (0, 1, 3, 7):
            out = [belief_update(m, s, wt / wt.sum(), a, o, np.random.default_rng(a), kernel, ess_threshold=0.5)
                   for kernel in ("numba", "numpy")]
            if out[0] is None or out[1] is None:
                assert out[0] is None and out[1] is None
                continue
            (s0, w0), (s1, w1) = out
            assert w0.tobytes() == w1.tobytes() and s0.on_table.tobytes() == s1.on_table.tobytes()
