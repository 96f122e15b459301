"""Small world models for tests, built as the JSON a user would write, and test utilities."""

import asyncio
import functools

from planning.world import WorldModel


def cup(id, x=0.5, y=0.0, per=190, occ=None, mem=None, loc="table", succ=0, fail=0):
    return {"id": id, "kind": "cup", "location": loc, "centroid": [x, y, 0.05], "perimeter": per,
            "occluders": occ or {}, "memory": mem or [], "grasps": {"success": succ, "failure": fail}}


def world(*objects, **extra) -> WorldModel:
    return WorldModel.from_json({"name": "test", "objects": list(objects), **extra}, source="test.json")


def run_async(fn):
    """Run an async test with asyncio.run (the project has no pytest async plugin)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        return asyncio.run(fn(*args, **kwargs))

    return wrapper


def generated_kinect_frame(index: int, generator_seed: int = 0):
    """(bench frame, perception params, the frame's truth) of generated scene gen-S-index
    rendered in Drake through the Kinect model, in the world of the seed it carries."""
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios
    from scene.perception.groundtruth import truth
    from scene.perception.params import PerceptionParams

    sc = generate_one(generator_seed, index).scenario.with_noise("kinect")
    bf = render_scenarios([(sc, (sc.seed,))])[0]
    pp = PerceptionParams(seed=bf.seed)
    return bf, pp, truth(bf.truth, bf.label_to_object, pp, bf.off_table)


def perceived_relations(bf, t, params):
    """({(occluder, occluded)} of the perceived objects by their true names, the frame's score)."""
    from scene.perception.groundtruth import compare, match
    from scene.perception.perceive import perceive

    p = perceive(bf.frame, params)
    m = match(p, t)
    return ({(m.get(a), m.get(o.index)) for o in p.objects for a in o.occluders},
            compare(bf.truth, bf.label_to_object, p, params, exclude=bf.off_table))
