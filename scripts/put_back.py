"""Where LIFT puts an object back, over randomised worlds (docs/drake-world.md, "Putting an object back").

    python -m scripts.put_back [--seeds N] [--cases lying,duck,duck1,clutter] [--json] [--before] [--before-retry]

Per case and world seed 0..N-1 (scene/variation.py: 1 cm, 10 degrees, friction, mass, arm
gains): render a frame, perceive it (the real perception), aim at the perceived object nearest
the object (its centroid at its kind's grasp height, `scene.grasping.grasp_target`, as
sessions/drake_env.py aims; the kind is the true one, which the tracker reads from colour),
plan among the other perceived objects, LIFT, wait 1 s, and measure from the simulator's truth
how far the object ended from where it was picked (in the table plane), how far its axis turned
(the body's z: a lying cup's axis, a duck's up) and its whole rotation (a lying cup that rolls
about its axis turns without its axis moving), with the outcome's reason and the put-down's
readings (`hand.put_down`). A perceived lying cup's axis goes to the planner (`along`, the line
the fingers close along), as sessions/drake_env.py plans; `--before` plans without it and opens
the fingers on the table as fast as before (`scene.motion.T_PUT_OPEN` = `T_OPEN`).

Cases:
- lying: one lying cup at (0.50, 0.0), yaw 18 degrees x seed (0, 18, ..., 162: every hand
  turn relative to its axis), the default camera;
- duck: the duck of tests/test_grasp_drake.py's randomised-world test (a duck at (0.52, 0) and a
  lying cup at (0.48, 0.15));
- duck1: gen-1-000's duck alone in that scene's camera (the duck test's world);
- clutter: gen-0-013's lying cups cup1, cup5 and cup10 (`dishbot scenes generate --seed 0`,
  scene 13: 16 objects, standing cups with straws, ducks and towers 5-13 cm away), each as a
  first-step LIFT in that scene (its camera), world seed k; the summary counts the put-downs that
  stopped on a contact more than 4 cm above the put pose at the first try (`high_first`) and at
  the last (`high_last`: released there);
- gen-S-K:NAME: object NAME of generated scene K of seed S (scene/generate.py);
- FILE.yaml:NAME: object NAME of a scenario file (e.g. a generated scene), in that scene.

`--before` also puts down as before s9-putback2: released wherever the first contact stopped the
descent, however high (`scene.motion.PUT_TRIES` = 1, no "unreached" fault).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

CASES = {
    "lying": ("name: lying\nobjects:\n  - {{name: cup1, kind: cup, x: 0.50, y: 0.0, lying: true, "
              "yaw_deg: {yaw}}}\n", "cup1", "cup"),
    "duck": ("name: duck\nobjects:\n  - {name: duck, kind: toy, shape: duck, x: 0.52, y: 0.0}\n"
             "  - {name: lying, kind: cup, x: 0.48, y: 0.15, lying: true, yaw_deg: 90}\n", "duck", "duck"),
    "clutter": None,                      # gen-0-013:cup1, cup5, cup10 (run_case)
    "duck1": ("name: duck1\nseed: 558555015\n"
              "camera: {position: [1.1384, -0.2167, 0.2623], target: [0.5165, 0.0721, 0.0]}\n"
              "objects:\n  - {name: toy3, kind: toy, shape: duck, x: 0.5635, y: -0.0719, yaw_deg: 10.3}\n",
              "toy3", "duck"),
}


CLUTTER = ["gen-0-013:cup1", "gen-0-013:cup5", "gen-0-013:cup10"]


def _angle(R0, R1) -> float:
    c = (np.trace(R0.T @ R1) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def run_one(world, target: str, kind: str, use_axis: bool = True) -> dict:
    from scene.grasp_bench import perceived_target
    from scene.grasping import Infeasible, grasp_target

    X0 = {t.name: t.pose for t in world.ground_truth()}[target]
    frame = world.render()
    point, obstacles, _, tid, along = perceived_target(world, frame, target)
    if point is None:
        return {"reason": "not perceived"}
    aim = grasp_target(point, kind)
    along = along if use_axis else None
    plan = world.plan_grasp(aim, obstacles, exclude=tid, along=along)
    if isinstance(plan, Infeasible):
        return {"reason": "infeasible: " + plan.reason}
    out = world.execute("LIFT", aim, plan=plan, observe=lambda f: None)
    world.simulator.AdvanceTo(world.time + 1.0)
    X = {t.name: t.pose for t in world.ground_truth()}[target]
    world.simulator.AdvanceTo(world.time + 2.0)
    X3 = {t.name: t.pose for t in world.ground_truth()}[target]
    axis = math.degrees(math.acos(max(-1.0, min(1.0, float(X[:3, 2] @ X0[:3, 2])))))
    return {"reason": out.reason, "ok": out.ok, "moved_cm": round(float(np.linalg.norm(X[:2, 3] - X0[:2, 3])) * 100, 1),
            "moved_3s_cm": round(float(np.linalg.norm(X3[:2, 3] - X0[:2, 3])) * 100, 1),
            "axis_deg": round(axis, 1), "turned_deg": round(_angle(X0[:3, :3], X[:3, :3]), 1),
            "candidate": out.grasp.get("candidate") if out.grasp else None, "along": along is not None,
            "put_down": (out.hand or {}).get("put_down")}


def run_case(name: str, seeds: int, log=None, use_axis: bool = True) -> list[dict]:
    from scene.scenario import parse_scenario
    from scene.world import DrakeWorld

    if name == "clutter":
        return [r for n in CLUTTER for r in run_case(n, seeds, log, use_axis)]
    if ":" in name:                       # FILE.yaml:OBJECT - an object of a scenario file, in its scene
        path, target = name.rsplit(":", 1)
        if path.startswith("gen-") and not path.endswith(".yaml"):    # gen-S-K: generated scene K of seed S
            from scene.generate import generate_one
            _, s_, k_ = path.split("-")
            text = generate_one(int(s_), int(k_)).text
        else:
            text = open(path).read()
        obj = next(o for o in parse_scenario(text, path).objects if o.name == target)
        kind = "duck" if getattr(obj, "shape", None) == "duck" else "cup" if obj.kind == "cup" else obj.kind
    else:
        text, target, kind = CASES[name]
    rows = []
    world = None
    for seed in range(seeds):
        sc = parse_scenario(text.format(yaw=18 * seed) if "{yaw}" in text else text, f"{name}.yaml")
        t0 = time.perf_counter()
        if "{yaw}" in text or world is None:
            world = DrakeWorld(sc, seed)
        else:
            world.reset(seed)
        r = {"case": name, "seed": seed, **run_one(world, target, kind, use_axis), "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(r)
        if log:
            log(json.dumps(r))
    return rows


HIGH = 0.04       # scene.motion.PUT_HIGH_M


def _dz(r: dict, k: int) -> float:
    """The grasp point's height above the put pose where try k of the put-down stopped (-inf: none)."""
    pd = r.get("put_down") or {}
    if not pd.get("stopped_on_contact", True) and "tries" not in pd:
        return -math.inf
    tries = pd.get("tries") or ([pd] if pd else [])
    if not tries or not tries[k].get("stopped_on_contact"):
        return -math.inf
    return tries[k]["grasp_point_dz_m"]


def summary(rows: list[dict]) -> dict:
    moved = [r["moved_cm"] for r in rows if "moved_cm" in r]
    return {"runs": len(rows), "ok": sum(bool(r.get("ok")) for r in rows),
            "moved_cm_median": float(np.median(moved)) if moved else None, "moved_cm_max": max(moved, default=None),
            "moved_over_5cm": sum(m > 5 for m in moved),
            "fell_over": sum("fell over" in r.get("reason", "") for r in rows),
            "high_first": sum(_dz(r, 0) > HIGH for r in rows), "high_last": sum(_dz(r, -1) > HIGH for r in rows),
            "moved_beside": sum(len((r.get("put_down") or {}).get("tries", [])) > 1 and _dz(r, -1) <= HIGH for r in rows),
            "axis_deg_max": max((r["axis_deg"] for r in rows if "axis_deg" in r), default=None),
            "turned_deg_max": max((r["turned_deg"] for r in rows if "turned_deg" in r), default=None)}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--cases", default="lying,duck,duck1")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--before", action="store_true",
                    help="as before s9-putback: plan without a lying cup's perceived axis (the fingers' closing "
                         "line free) and open the fingers on the table in T_OPEN (0.4 s), not T_PUT_OPEN")
    ap.add_argument("--before-retry", action="store_true",
                    help="only the put-down as before s9-putback2 (released wherever the first contact stopped it)")
    args = ap.parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr)) if not args.json else None
    if args.before:
        from scene import motion
        motion.T_PUT_OPEN = motion.T_OPEN
    if args.before or args.before_retry:
        from scene import motion
        motion.PUT_TRIES = 1
        motion.PUT_HIGH_M = math.inf
    result = {}
    for name in args.cases.split(","):
        rows = run_case(name, args.seeds, log, use_axis=not args.before)
        result[name] = {"summary": summary(rows), "runs": rows}
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for name, r in result.items():
            print(name, json.dumps(r["summary"]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
