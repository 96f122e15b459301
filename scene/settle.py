"""Is a scene physically valid in Drake? Nothing interpenetrates at load, nothing moves after.

`settle_check(scenario, seed)` builds the world of `seed` without the start's settling, asks
SceneGraph for every pair of objects in contact with penetration at time 0 (point-pair
penetration of their collision geometry: objects touching the table are not counted), lets
the world run `seconds` of simulated time with the arm at home, and reports how far each
object moved and turned. The truth is read (this is the simulator checking itself), never by
the robot. Used by `dishbot scenes generate --check N` and tests/test_generate.py.
"""

from __future__ import annotations

import math

import numpy as np

SETTLE_CHECK_S = 1.5
MOVE_LIMIT_M = 0.003        # a valid scene: no object moves more than this while settling ...
TURN_LIMIT_DEG = 3.0        # ... or turns more than this
PENETRATION_LIMIT_M = 0.0005  # ... and no two objects overlap by more than this at load


def settle_check(scenario, seed: int, seconds: float = SETTLE_CHECK_S) -> dict:
    from scene.world import DrakeWorld

    world = DrakeWorld(scenario, seed, settle_s=0.0)
    plant, sg = world.plant, world.h.scene_graph
    names = {int(b.index()): n for n, b in world.h.bodies.items()}
    sg_ctx = sg.GetMyContextFromRoot(world.context)
    query = sg.get_query_output_port().Eval(sg_ctx)
    inspector = query.inspector()
    worst, pair = 0.0, None
    for p in query.ComputePointPairPenetration():
        a = names.get(int(plant.GetBodyFromFrameId(inspector.GetFrameId(p.id_A)).index()))
        b = names.get(int(plant.GetBodyFromFrameId(inspector.GetFrameId(p.id_B)).index()))
        if a is not None and b is not None and a != b and p.depth > worst:
            worst, pair = float(p.depth), (a, b)
    before = world.truth.poses()
    world.station.advance_to(world.time + seconds)
    after = world.truth.poses()
    moved, turned = {}, {}
    for n, X0 in before.items():
        X1 = after[n]
        moved[n] = float(np.linalg.norm(X1[:3, 3] - X0[:3, 3]))
        c = (np.trace(X0[:3, :3].T @ X1[:3, :3]) - 1) / 2
        turned[n] = math.degrees(math.acos(max(-1.0, min(1.0, c))))
    m = max(moved, key=moved.get)
    t = max(turned, key=turned.get)
    return {"scenario": scenario.name, "seed": int(seed), "penetration_m": round(worst, 5),
            "penetrating": list(pair) if pair else None,
            "max_move_m": round(moved[m], 5), "moved_most": m, "max_turn_deg": round(turned[t], 3), "turned_most": t,
            "valid": worst <= PENETRATION_LIMIT_M and moved[m] <= MOVE_LIMIT_M and turned[t] <= TURN_LIMIT_DEG}
