"""`dishbot bench grasps [--trials N] [--json]`: WASH success of the whole grasp pipeline.

Per case, over N seeded trials (default 20): build the world, render one RGB-D frame, perceive
it (the real perception), take the perceived object nearest the case's target as the target
(its centroid is the target point), the other perceived objects' completed extents
(scene/perception/shape.py) as obstacles,
choose a grasp (scene/grasping.py) and execute the WASH (scene/motion.py). A trial succeeds
when the simulator has the target in the dishwasher at the end. Failures are grouped by reason
(numbers replaced by N); "infeasible: ..." means the pre-check refused the grasp (the arm did
not move).

`knowable_infeasible_attempts` counts grasp attempts the arm started although the pre-check
could have known they would fail: an attempt whose IK failed after the start (cannot happen:
every waypoint is solved first) or in which the arm touched (simulator contacts at the end of
the descent), pushed or knocked over an object that perception had as an object of its own
(target 0). Failures from the target's own shape, friction or mass (straws, slips, drops) are
physical, and a neighbour merged into the target's segment by perception's merge rule is
beyond the check: neither counts.

After a failure whose cause the hand sensed (`ActionOutcome.sensed`: the descent stopped
short), the trial goes on as the robot would: perceive again and choose a grasp that keeps
clear of what was felt (`after_sensed`: "known infeasible" - no candidate does -, "second
grasp ok" / "second grasp failed", or "same grasp", which must not happen). `success_rate`
counts the first attempt, as before.

Cases:
- isolated cup: one cup, the first 8 trials at the corners and edge midpoints of the placement
  box (where the loader accepts it: the reach map), the others uniformly inside it;
- tight row: four cups in a row across the view with 4 mm gaps at the rims, an inner one the target;
- behind a tall toy: a cup right behind (farther from the camera than) a toy tower, 6 mm gap;
- lying cup: a cup on its side at a random yaw;
- cup with straws;
- low friction: a cup with friction 0.15.
Each trial's positions are jittered by the trial's seed (1 cm, and 15 degrees of yaw).
"""

from __future__ import annotations

import re
import sys
import time

import numpy as np

CASES = ("isolated cup", "tight row", "behind a tall toy", "lying cup", "cup with straws", "low friction")
ROW_GAP = 0.0041          # between the cups' rims (m): 4 mm (the loader needs >= 4)
TOY_GAP = 0.006


def _edge_points():
    from scene.scenario import WORKSPACE_X, WORKSPACE_Y
    (x0, x1), (y0, y1) = WORKSPACE_X, WORKSPACE_Y
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
    return [(x0, y0), (x0, y1), (x1, y0), (x1, y1), (x0, ym), (x1, ym), (xm, y0), (xm, y1)]


def case_scenario(case: str, trial: int, rng: np.random.Generator):
    """(scenario YAML objects text, target object name) of one trial of a case."""
    from scene.scenario import CUP_RADIUS, TOY_RADIUS, WORKSPACE_X, WORKSPACE_Y

    jx, jy = rng.uniform(-0.01, 0.01, 2)
    yaw = rng.uniform(-15, 15)
    if case == "isolated cup":
        edges = _edge_points()
        if trial < len(edges):
            x, y = edges[trial]
        else:
            x, y = rng.uniform(*WORKSPACE_X), rng.uniform(*WORKSPACE_Y)
        return [f"{{name: cup1, kind: cup, x: {x:.4f}, y: {y:.4f}, yaw_deg: {yaw:.1f}, dirty: true}}"], "cup1"
    if case == "tight row":
        pitch = 2 * CUP_RADIUS + ROW_GAP
        x, y0 = 0.52 + jx, -1.5 * pitch + jy
        objs = [f"{{name: cup{i + 1}, kind: cup, x: {x:.4f}, y: {y0 + i * pitch:.4f}, yaw_deg: {yaw:.1f}}}"
                for i in range(4)]
        return objs, "cup2" if trial % 2 == 0 else "cup3"
    if case == "behind a tall toy":
        x, y = 0.50 + jx, jy
        d = CUP_RADIUS + TOY_RADIUS["tower"] + TOY_GAP
        return [f"{{name: cup1, kind: cup, x: {x:.4f}, y: {y:.4f}, yaw_deg: {yaw:.1f}, dirty: true}}",
                f"{{name: tower, kind: toy, shape: tower, x: {x + d:.4f}, y: {y:.4f}}}"], "cup1"
    if case == "lying cup":
        return [f"{{name: cup1, kind: cup, x: {0.48 + jx:.4f}, y: {jy:.4f}, dirty: true, lying: true, "
                f"yaw_deg: {rng.uniform(0, 180):.1f}}}"], "cup1"
    if case == "cup with straws":
        return [f"{{name: cup1, kind: cup, x: {0.52 + jx:.4f}, y: {jy:.4f}, yaw_deg: {yaw:.1f}, dirty: true, "
                f"straws: true}}"], "cup1"
    if case == "low friction":
        return [f"{{name: cup1, kind: cup, x: {0.52 + jx:.4f}, y: {jy:.4f}, yaw_deg: {yaw:.1f}, dirty: true, "
                f"friction: 0.15}}"], "cup1"
    raise ValueError(case)


def perceived_target(world, frame, target: str):
    """(target point, obstacles, separate, target id, along) from perception: the perceived object
    nearest the true target's footprint centre is the target; every perceived object's extent is
    an obstacle, the target's under the target id, which the grasp check leaves out but for its
    straws (scene/grasping.py `straws_name`), and the target's axis if it is a lying cup (the
    line its grasp closes along, `GraspPlanner.plan`), as sessions/drake_env.py plans."""
    from scene.perception import PerceptionParams, perceive
    from scene.perception.shape import completed_extents
    from scene.scenario import footprint_centre

    p = perceive(frame, PerceptionParams())
    if not p.objects:
        return None, {}, {}, None, None
    cents = np.array([o.centroid[:2] for o in p.objects])

    def nearest(name):
        d = np.linalg.norm(cents - np.array(footprint_centre(world.scenario.object(name))), axis=1)
        return int(np.argmin(d)) if d.min() < 0.06 else None

    i = nearest(target)
    if i is None:
        return None, {}, {}, None, None
    ids = [f"p{k}" for k in range(len(p.objects))]
    clouds, axes, centres = completed_extents(frame, p, ids)  # completed extents, lying cups' axes, fitted cups' centres
    # truth names perceived as objects of their own (not merged into the target's segment)
    separate = {o.name for o in world.scenario.objects if o.name != target and nearest(o.name) not in (None, i)}
    from scene.grasping import aim

    planner = world.grasp_planner           # (aimed as sessions/drake_env.py aims)
    point = aim(p.objects[i].centroid, centres.get(ids[i]), p.objects[i].ratio, planner.camera_xy,
                planner.centroid_bias, lying=ids[i] in axes)
    return point, clouds, separate, ids[i], axes.get(ids[i])


def _after_sensed(w, target: str, point, out) -> str:
    """The next attempt after a failure whose cause the hand sensed (docs/drake-world.md,
    "Learning from what the hand senses"): perceive again, keep clear of what was felt (moved
    with the target if perception finds it moved, as sessions/drake_env.py does), choose again.
    "known infeasible", "same grasp" (must not happen), or the second WASH's "ok" / "failed"."""
    from scene.grasping import Infeasible

    frame = w.render()
    point2, obstacles, _, tid, along = perceived_target(w, frame, target)
    if point2 is None:
        return "target not perceived"
    shift = np.asarray(point2, float)[:2] - np.asarray(point, float)[:2]
    felt = out.sensed["points"] + [shift[0], shift[1], 0.0]
    plan = w.plan_grasp(point2, obstacles, exclude=tid, felt={"felt": felt}, along=along)
    if isinstance(plan, Infeasible):
        return "known infeasible"
    if out.grasp and str(plan.candidate) == out.grasp.get("candidate"):
        return "same grasp"
    w.execute("WASH", point2, plan=plan)
    return "second grasp ok" if {t.name: t for t in w.ground_truth()}[target].location == "dishwasher" \
        else "second grasp failed"


def _knowable(out, separate: set) -> bool:
    """Did an attempt fail in a way the pre-check could have known (module docstring)? The
    arm touched, pushed or knocked over an object perception had as one of its own
    (`separate`: not merged into the target's segment, which the check cannot tell apart)."""
    m = re.search(r"collision while descending: (?:pushed|knocked over) (\S+)", out.reason)
    return bool(set(out.collided) & separate or "no IK solution" in out.reason or (m and m.group(1) in separate))


def _reason(text: str) -> str:
    return re.sub(r"(?<![A-Za-z_])-?\d+(\.\d+)?", "N", text)


def run_case(case: str, trials: int, seed: int = 0, log=None) -> dict:
    from scene.grasping import Infeasible
    from scene.scenario import parse_scenario
    from scene.world import DrakeWorld

    rng = np.random.default_rng(np.random.SeedSequence([seed, CASES.index(case)]))
    ok, failures, knowable, infeasible, sensed = 0, {}, 0, 0, 0
    tilts: dict[str, int] = {}
    after: dict[str, int] = {}
    t0 = time.perf_counter()
    for trial in range(trials):
        objs, target = case_scenario(case, trial, rng)
        text = "name: bench\nobjects:\n" + "".join(f"  - {o}\n" for o in objs)
        sc = parse_scenario(text, f"bench case {case!r} trial {trial}")
        w = DrakeWorld(sc, seed=seed + trial)
        frame = w.render()
        point, obstacles, separate, tid, along = perceived_target(w, frame, target)
        if point is None:
            failures["nothing perceived"] = failures.get("nothing perceived", 0) + 1
            continue
        plan = w.plan_grasp(point, obstacles, exclude=tid, along=along)
        if isinstance(plan, Infeasible):     # known before moving (the arm does not move)
            infeasible += 1
            reason = _reason("infeasible: " + plan.reason)
            failures[reason] = failures.get(reason, 0) + 1
            if log is not None:
                log(f"{case} {trial + 1}/{trials}: infeasible: {plan.reason}")
            continue
        out = w.execute("WASH", point, plan=plan)
        truth = {t.name: t for t in w.ground_truth()}
        success = truth[target].location == "dishwasher"
        ok += success
        if out.infeasible:
            infeasible += 1
        elif out.grasp:
            key = f"tilt {out.grasp['tilt_deg']:.0f}"
            tilts[key] = tilts.get(key, 0) + 1
        if not success:
            reason = _reason(("infeasible: " if out.infeasible else "") + out.reason)
            failures[reason] = failures.get(reason, 0) + 1
        if not out.infeasible and _knowable(out, separate):
            knowable += 1
        if out.sensed is not None and not success:
            sensed += 1
            again = _after_sensed(w, target, point, out)
            after[again] = after.get(again, 0) + 1
        if log is not None:
            log(f"{case} {trial + 1}/{trials}: {'ok' if success else out.reason}"
                f"{' (collided: ' + ', '.join(out.collided) + ')' if out.collided else ''}")
    return {"name": case, "trials": trials, "success_rate": round(ok / trials, 3) if trials else 0.0,
            "failures": dict(sorted(failures.items(), key=lambda kv: -kv[1])),
            "infeasible": infeasible, "grasps_by_tilt": tilts, "knowable_infeasible_attempts": knowable,
            "sensed_failures": sensed, "after_sensed": dict(sorted(after.items())),
            "wall_s": round(time.perf_counter() - t0, 1)}


def run_bench(args) -> dict:
    import os

    trials = int(getattr(args, "trials", None) or (4 if getattr(args, "quick", False) else 20))
    seed = int(getattr(args, "seed", 0))
    verbose = sys.stderr.isatty()
    log = (lambda s: print(s, file=sys.stderr)) if verbose else None
    cases = [run_case(c, trials, seed, log) for c in (getattr(args, "cases", None) or CASES)]
    return {"cases": cases, "knowable_infeasible_attempts": sum(c["knowable_infeasible_attempts"] for c in cases),
            "trials": trials, "seed": seed, "load_average": round(os.getloadavg()[0], 2)}


def format_bench(result: dict) -> str:
    lines = [f"WASH success over {result['trials']} seeded trials per case (perception -> grasp choice -> physics):"]
    for c in result["cases"]:
        fails = "; ".join(f"{k} x{v}" for k, v in c["failures"].items()) or "-"
        lines.append(f"  {c['name']:<18} {c['success_rate']:.2f}  ({c['wall_s']:.0f} s)  failures: {fails}")
        if c.get("sensed_failures"):
            then = ", ".join(f"{k} x{v}" for k, v in c["after_sensed"].items())
            lines.append(f"  {'':<18} sensed failures: {c['sensed_failures']}, the next attempt: {then}")
    lines.append(f"knowable infeasible attempts (arm started, pre-check could have known): "
                 f"{result['knowable_infeasible_attempts']}")
    return "\n".join(lines)
