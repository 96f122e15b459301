"""The planner's decisions, values and graphs for fixed seeds, as the code of commit a2db0ff
gave them (before the re-seeding and improve_nodes bookkeeping were compiled, issue 16): the
optimality benchmark and the section 4.1 experiment in docs/planner.md were measured without
the compiled bookkeeping, so a speed change must not change a single bit. Both kernels must
give these. (The offline plan's later refinement and racing, planning/search.py, keep the
graph in these cases; a search change that does not is a change of these references.)

Recorded with the function `episode` below on a2db0ff (values as float.hex, graphs as the first
16 hex digits of sha256(actions bytes + next bytes)).
"""

import hashlib

import pytest

from planning.particle_planner import ParticlePolicyGraphPlanner as PolicyGraphPlanner
from planning.simulation import SimulatedEnvironment
from planning.world import load_world
from tests.test_pgi import TINY

REFERENCE = {
    "eight-cups": [
        ("WASH:cup3", "0x1.4947ae147ae12p+2", "4cf81a04a37d5ce4"),
        ("WASH:cup7", "0x1.733333333332cp+1", "d1d1248044c7f949"),
        ("WASH:cup1", "0x1.6999999999995p+0", "d4e4b7d8d77d0824"),
        ("WASH:cup5", "0x1.cf5c28f5c28fap-2", "16a255a451a4cc0f"),
        ("WASH:cup5", "-0x1.46147ae147ae7p+2", "957f39212a403ea8"),
    ],
    "three-cups": [
        ("LIFT:a", "-0x1.2ee147ae147b2p+2", "e4f680cb75140b83"),
        ("WASH:b", "-0x1.2666666666667p+2", "3384478d75567461"),
        ("WASH:b", "-0x1.c9c28f5c28f60p+2", "72c3d62dc29cb5d0"),
        ("WASH:c", "-0x1.433333333333fp+1", "6a477728f99f32dc"),
    ],
    "dirty-pair-uniform": [
        ("WASH:a", "0x1.e200000000002p+2", "e3ea9b6e5d65b7b7"),
        ("WASH:a", "-0x1.4999999999996p-1", "87e12a4c47d96445"),
        ("WASH:b", "0x1.f999999999998p+1", "7d68353a90ceae7c"),
    ],
    "worked-belief-greedy": [
        ("LIFT:front", "-0x1.29999999999a1p+0", "c294a67e357b76db"),
        ("WASH:back", "-0x1.419999999999ep+0", "78630100f347100a"),
        ("WASH:back", "-0x1.dd99999999993p+1", "105bb9ed47932214"),
    ],
}

CASES = {  # world, steps, environment seed, planner seed, planner options
    "eight-cups": (lambda: load_world("eight-cups"), 5, 1, 2, dict(workers=2)),
    "three-cups": (TINY["three-cups"], 4, 5, 3, dict(workers=1)),
    "dirty-pair-uniform": (TINY["dirty-pair"], 3, 0, 7, dict(path_observations="uniform", particles=80)),
    "worked-belief-greedy": (lambda: load_world("worked-example"), 3, 2, 4,
                             dict(path_observations="belief", path_greedy=0.5, particles=80)),
}


def episode(world, steps, env_seed, plan_seed, **kw):
    env = SimulatedEnvironment(world, env_seed)
    p = PolicyGraphPlanner(**kw)
    p.reset(world, plan_seed)
    out = []
    for _ in range(steps):
        d = p.choose()
        h = hashlib.sha256(d.graph.actions.tobytes() + d.graph.next.tobytes()).hexdigest()[:16]
        out.append((str(d.action), float(d.value).hex(), h))
        r = env.execute(d.action)
        if env.done:
            break
        p.update(d.action, r.observation, env.world_model())
    return out


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_plans_are_bitwise_those_of_a2db0ff(case, kernel):
    make, steps, env_seed, plan_seed, kw = CASES[case]
    if kernel == "numpy" and case == "eight-cups":
        steps = 2  # the reference path is slow on eight cups: the offline plan and one online step
    got = episode(make(), steps, env_seed, plan_seed, kernel=kernel, **kw)
    assert got == REFERENCE[case][:steps]
