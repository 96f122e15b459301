"""What occlusion inheritance is worth: paired episodes in the simulated dynamics.

The truth evolves with inheritance (`SimulatedEnvironment` on a world model with
`params.occlusion_inheritance` true and its `inherited` predictions: once an occluder A is
washed, the inherited occluder C partly hides B, and B's dirt is seen and its grasp succeeds as
the model then says). Two planners of the same kind act in it, with the same truths (the same
environment seed) and the same planner seeds: one plans with the inheritance model, the other
with the paper's (`paper_view`: the same world model with the option off). The difference of
their episode rewards is paired (`planning.stats.paired_compare`).
"""

from __future__ import annotations

import time
from dataclasses import replace

from planning.planner import make_planner
from planning.simulation import SimulatedEnvironment, play
from planning.stats import paired_compare
from planning.world import MemoryEntry, WorldModel


def paper_view(world: WorldModel) -> WorldModel:
    """The world model as the paper's model reads it: occlusion inheritance off, and each
    remembered setting cut down to the object's occluders (the paper cannot tell a setting
    with an inherited occluder from the same setting without it: of two that become one, the
    first remembered is kept)."""
    objs = []
    for o in world.objects:
        mem, seen = [], set()
        for e in o.memory:
            key = frozenset(a for a in e.occluders if a in o.occluders)
            if key not in seen:
                seen.add(key)
                mem.append(MemoryEntry(key, e.observed))
        objs.append(replace(o, memory=tuple(mem)))
    return world.with_objects(objs, params=replace(world.params, occlusion_inheritance=False))


class PaperView:
    """A planner that is handed `paper_view` of every world model (the Planner contract)."""

    def __init__(self, planner):
        self.planner = planner

    def reset(self, world, seed):
        self.planner.reset(paper_view(world), seed)

    def choose(self):
        return self.planner.choose()

    def update(self, action, observation, world):
        self.planner.update(action, observation, paper_view(world))


def episode(world: WorldModel, planner, seed: int) -> float:
    env = SimulatedEnvironment(world, seed)
    for _ in play(env, planner, world, seed):
        pass
    return env.total_reward


def measure(worlds: dict[str, WorldModel], runs: int, seed: int = 0, planner: str = "pomdp", **params) -> dict:
    """For every world (with inheritance on): `runs` paired episodes of `planner` with the
    inheritance model and with the paper's; the paired comparison per world and pooled."""
    t0 = time.process_time()
    per, pooled_on, pooled_off = {}, {}, {}
    for name, w in worlds.items():
        w = replace(w, params=replace(w.params, occlusion_inheritance=True))
        on, off = {}, {}
        for r in range(runs):
            s = seed + r
            on[r] = episode(w, make_planner(planner, **params), s)
            off[r] = episode(w, PaperView(make_planner(planner, **params)), s)
            pooled_on[(name, r)], pooled_off[(name, r)] = on[r], off[r]
        per[name] = {"inherited": sum(len(by) for o in w.objects for by in o.inherited.values()),
                     **paired_compare(on, off, seed)}
    return {"planner": planner, "runs": runs, "seed": seed, "worlds": per,
            "pooled": paired_compare(pooled_on, pooled_off, seed), "cpu_s": time.process_time() - t0}
