"""The compiled inner loop (planning/kernel.py): bitwise the NumPy model, whatever the threads."""

import numpy as np
import pytest

from planning import kernel as K
from planning.pgi import PolicyGraphPlanner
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
