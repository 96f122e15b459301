"""Scores of the completed shapes (scene/perception/shape.py) on Drake frames of scenes.

`python -m scene.perception.shape_bench [SCENE ...] [--seeds N] [--grasps] [--json]`: per scene
and seed, build the world, render one frame, perceive it, complete every object and score it
against the simulator's true solid (`hulltruth.score_frame`), next to the old extent (the hull of
the visible points and their drop onto the table, and their mean as the centroid). With
`--grasps`, every perceived object's grasp is also checked (scene/grasping.py, at its
perceived centroid) three times: against the true solids of the other objects, the completed
extents and the visible hulls; "refused as blocked when it is not" counts the objects refused
as blocked with an extent and feasible with the truth; each grasp that passes is then measured against the true solids
("within 5 mm", "touching": below 0, an object it was checked against touched). SCENE is a built-in scenario's name, a
YAML file, `block-cup` (a toy block 6 cm in front of a cup seen from a camera 25 cm above
the table, the issue-24 case) or `mug-duck` (a mug half hidden behind a duck, a cup with
straws beside them, a camera 32 cm up). Truth is for scoring only.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

BLOCK_CUP = """name: block-cup
description: "a toy block in front of a cup, seen from a low camera (issue 24)"
objects:
  - {name: cup1, kind: cup, x: 0.50, y: 0.0, dirty: true}
  - {name: block, kind: toy, shape: block, x: 0.59, y: 0.0}
camera: {position: [0.95, 0.0, 0.25], target: [0.55, 0.0, 0.03]}
"""
MUG_DUCK = """name: mug-duck
description: "a mug (handle to the side) half hidden behind a duck, and a cup with straws"
objects:
  - {name: mug, kind: cup, handle: true, x: 0.50, y: -0.05, yaw_deg: 0}
  - {name: duck, kind: toy, shape: duck, x: 0.60, y: -0.04, yaw_deg: 40}
  - {name: straws, kind: cup, straws: true, x: 0.52, y: 0.12}
camera: {position: [0.95, 0.0, 0.32], target: [0.55, 0.0, 0.03]}
"""
HAND_MADE = {"block-cup": BLOCK_CUP, "mug-duck": MUG_DUCK}
DEFAULT_SCENES = ("robot-1", "robot-2", "robot-3", "robot-4", "clutter-10", "straws", "fallen-cup", "block-cup",
                  "mug-duck", "scene/scenarios/hard/lying-behind-standing.yaml", "scene/scenarios/hard/touching-cups.yaml")
HIDDEN_RATIO = 0.05        # an object with a larger occlusion ratio counts as hidden
OVERLAP_COUNTED = 0.005    # m: an extent reaching this deep into another object counts (the grasp check's margin)


def scenario(name: str):
    from scene.scenario import load_scenario, parse_scenario

    if name in HAND_MADE:
        return parse_scenario(HAND_MADE[name], name)
    return load_scenario(name)


def visible_completions(frame, perception) -> list:
    """The old extent of each object, as a Completion (for the comparison)."""
    from scene.perception import shape

    z0 = shape.table_height(perception.plane)
    out = []
    for o in perception.objects:
        pts = shape.object_points(frame.depth, frame.K, frame.X_WC, o.mask)[0]
        c = pts.mean(axis=0) if len(pts) else np.zeros(3)
        out.append(shape.Completion("visible", False, shape.visible_hull(pts, z0), c, c))
    return out


def run_scene(name: str, seed: int, grasps: bool = False) -> dict:
    from scene.perception import PerceptionParams, hulltruth, perceive, shape
    from scene.world import DrakeWorld

    world = DrakeWorld(scenario(name), seed=seed)
    frame = world.render()
    p = perceive(frame, PerceptionParams())
    t0 = time.process_time()
    comps = shape.complete(frame, p)
    cpu = time.process_time() - t0
    truth = world.ground_truth()
    rows = hulltruth.score_frame(frame, p, truth, world.label_to_object, comps)
    old = hulltruth.score_frame(frame, p, truth, world.label_to_object, visible_completions(frame, p))
    ratio = {}
    for o, r in zip(p.objects, rows):
        ratio[id(r)] = o.ratio
    objects = []
    k = 0
    for i, o in enumerate(p.objects):      # score_frame skips objects no true object holds
        if k >= len(rows):
            break
        objects.append({"index": i, "ratio": round(float(o.ratio), 3), "completed": rows[k], "visible": old[k],
                        "summary": comps[i].summary()})
        k += 1
    out = {"scene": name, "seed": seed, "objects": objects, "completion_cpu_s": round(cpu, 3)}
    if grasps:
        out["grasps"] = _grasps(world, frame, p, comps, truth)
    return out


def _grasps(world, frame, p, comps, truth) -> dict:
    from scene import shapes
    from scene.grasping import Infeasible
    from scene.perception import hulltruth, shape

    ids = [f"obj{i + 1}" for i in range(len(p.objects))]
    completed = shape.completed_clouds(frame, p, ids)
    visible = {ids[i]: c.hull for i, c in enumerate(visible_completions(frame, p))}
    solids = {o.name: hulltruth.true_solid(o.kind, o.pose, straws=o.straws) for o in truth if o.location == "table"}
    rows = hulltruth.score_frame(frame, p, truth, world.label_to_object, comps)
    names = [r["name"] for r in rows]
    out = {"checked": 0, "refused_completed_not_truth": 0, "refused_visible_not_truth": 0, "cases": []}
    for i, o in enumerate(p.objects):
        if i >= len(names):
            break
        own = names[i]
        others_truth = {n: s.samples(0.005) for n, s in solids.items() if n != own}
        # the target's own straws stop the hand too (perception's "blocked by its own straws")
        t = next((o for o in truth if o.name == own), None)
        if t is not None and t.straws:
            others_truth[f"{own}'s straws"] = shapes.Solid(shapes.STRAWS, np.asarray(t.pose, float)).samples(0.005)
        verdict, plans = {}, {}
        for label, obs in (("truth", others_truth), ("completed", completed), ("visible", visible)):
            plan = world.plan_grasp(o.centroid, obs, exclude=None if label == "truth" else ids[i])
            plans[label] = plan
            verdict[label] = plan.reason if isinstance(plan, Infeasible) else "ok"
        blocked = {k: v.startswith("blocked") for k, v in verdict.items()}
        out["checked"] += 1
        out["refused_completed_not_truth"] += int(blocked["completed"] and verdict["truth"] == "ok")
        out["refused_visible_not_truth"] += int(blocked["visible"] and verdict["truth"] == "ok")
        case = {"object": ids[i], "truth_name": own, **verdict}
        # the grasp the completed extents chose, against the true solids: its clearance there
        # (exact when >= the check's 5 mm, else the first sample below it: the check stops there)
        for label in ("completed", "visible"):
            if not isinstance(plans[label], Infeasible):
                planner = world.grasp_planner
                planner.scene.set_obstacles(others_truth)
                planner._exclude = ()
                case[f"{label}_truth_clearance_m"] = round(float(planner._path_clearance(plans[label].q)[0]), 4)
        out["cases"].append(case)
    for label in ("completed", "visible"):
        cl = [c[f"{label}_truth_clearance_m"] for c in out["cases"] if f"{label}_truth_clearance_m" in c]
        out[f"{label}_passed"] = len(cl)
        out[f"{label}_within_5mm_of_truth"] = sum(x < 0.005 for x in cl)
        out[f"{label}_touching_truth"] = sum(x < 0.0 for x in cl)
    return out


def summarise(results: list[dict]) -> dict:
    def stats(which):
        rows = [o for r in results for o in r["objects"]]
        hidden = [o for o in rows if o["ratio"] > HIDDEN_RATIO]
        ce = [o[which]["centroid_error_m"] for o in hidden]
        iou = [o[which]["iou"] for o in rows]
        over = [max(o[which]["overlap_m"].values(), default=0.0) for o in rows]
        return {"objects": len(rows), "hidden": len(hidden),
                "hidden_centroid_error_median_m": round(float(np.median(ce)), 4) if ce else None,
                "hidden_centroid_error_max_m": round(float(np.max(ce)), 4) if ce else None,
                "iou_median": round(float(np.median(iou)), 3) if iou else None,
                "overlapping_extents": int(sum(d > OVERLAP_COUNTED for d in over)),
                "overlap_max_m": round(float(max(over, default=0.0)), 4)}

    out = {"completed": stats("completed"), "visible": stats("visible"),
           "fitted": sum(o["summary"]["fitted"] for r in results for o in r["objects"]),
           "completion_cpu_s": round(sum(r["completion_cpu_s"] for r in results), 3)}
    g = [r["grasps"] for r in results if "grasps" in r]
    if g:
        out["grasps_checked"] = sum(x["checked"] for x in g)
        out["refused_as_blocked_not_truth"] = {"completed": sum(x["refused_completed_not_truth"] for x in g),
                                               "visible": sum(x["refused_visible_not_truth"] for x in g)}
        for key in ("passed", "within_5mm_of_truth", "touching_truth"):
            out[f"grasps_{key}"] = {lab: sum(x[f"{lab}_{key}"] for x in g) for lab in ("completed", "visible")}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scene.perception.shape_bench", description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="*", default=list(DEFAULT_SCENES))
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--grasps", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    results = []
    for name in a.scenes:
        for seed in range(a.seeds):
            try:
                results.append(run_scene(name, seed, a.grasps))
            except Exception as exc:  # noqa: BLE001 - a bad scene name or file: one line
                print(f"shape_bench: {name}: {exc}", file=sys.stderr)
                return 2
    summary = summarise(results)
    if a.json:
        print(json.dumps({"summary": summary, "results": results}, indent=1))
        return 0
    for r in results:
        for o in r["objects"]:
            c, v = o["completed"], o["visible"]
            print(f"{r['scene']:11s} s{r['seed']} {c['name']:8s} ratio {o['ratio']:.2f} {o['summary']['kind']:6s}"
                  f" fitted {str(o['summary']['fitted'])[0]}  centroid {c['centroid_error_m'] * 1000:5.1f} mm"
                  f" (visible {v['centroid_error_m'] * 1000:5.1f})  IoU {c['iou']:.2f} (visible {v['iou']:.2f})"
                  f"  overlap {max(c['overlap_m'].values(), default=0) * 1000:4.1f} mm"
                  f" (visible {max(v['overlap_m'].values(), default=0) * 1000:4.1f})")
        for g in r.get("grasps", {}).get("cases", []):
            print(f"{'':15s} grasp {g['object']} ({g['truth_name']}): truth {g['truth'][:60]} | completed "
                  f"{g['completed'][:60]} | visible {g['visible'][:60]}")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
