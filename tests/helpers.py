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
