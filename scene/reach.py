"""Building the reach map (scene/reach_map.py): `python -m scene.reach build`.

Every node of the map's grid (scene/reach_map.py: x, y every 2 cm, three heights) is measured
with the same IK, seeds and order as the robot uses before it moves (`GraspPlanner.chain`,
seeded from the home pose), for every tilt of the grasp family. Regenerate (about 50 minutes
with 2 workers on the shared 2 cores; the map depends on the arm model, the home pose, the
grasp family and the camera position, which sets the centroid bias direction):

    python -m scene.reach build [--workers 2] [--out scene/reach_map.json] [--figure docs/reach-map.png]

`tests/test_reach.py` spot-checks the shipped map against fresh IK.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from planning.safeio import write_atomic
from scene.camera import project
from scene.diagram import build_diagram, model_renderer
from scene.grasping import TILTS_DEG, standard_planner
from scene.layout import CAMERA_POSITION
from scene.reach_map import GRID_X, GRID_Y, HEIGHTS, MAP_PATH, ReachMap, _axis, shipped_map
from scene.scenario import WORKSPACE_X, WORKSPACE_Y, Scenario

# ----------------------------------------------------------------------------- building

def node_bits(planner, x: float, y: float, z: float, tilts_deg, known_min: int | None = None) -> int:
    """Bit k set when tilt k's IK chain for the target (x, y, z) solves. `known_min`: the
    node's least reaching tilt index measured before with an IK at least as permissive (a
    version-1 map, whose chains split a failing step up to 4x): the tilts below it fail
    and are not tried again (-1: none reaches)."""
    if known_min is not None and known_min < 0:
        return 0
    out = 0
    for k, tilt in enumerate(tilts_deg):
        if known_min is not None and k < known_min:
            continue
        if not isinstance(planner.chain(np.array([x, y, z]), tilt), str):
            out |= 1 << k
    return out


_WORKER: dict = {}


def _row(args) -> tuple[int, int, list[int]]:
    """One grid row (a worker process keeps its own planner)."""
    iz, iy, z, y, xs, known = args
    planner = _WORKER.get("planner")
    if planner is None:
        planner = _WORKER["planner"] = standard_planner(CAMERA_POSITION[:2], reach_map=None)
    out = [node_bits(planner, float(x), float(y), float(z), TILTS_DEG, None if known is None else known[i])
           for i, x in enumerate(xs)]
    planner._chains.clear()
    return iz, iy, out


def build(progress: bool = True, workers: int = 1, known: dict | None = None) -> ReachMap:
    """Measure the map (every node, every tilt), in `workers` processes. `known`: a version-1
    map (JSON, `min_tilt` per node, same grid) whose failures are taken as measured."""
    xs, ys, zs = _axis(GRID_X), _axis(GRID_Y), np.array(HEIGHTS)
    out = np.zeros((len(zs), len(ys), len(xs)), dtype=np.int16)
    prior = None
    if known is not None:
        if not (np.allclose(known["x"], xs) and np.allclose(known["y"], ys) and np.allclose(known["z"], zs)):
            raise ValueError("the known map's grid differs from this build's")
        prior = np.asarray(known["min_tilt"], dtype=int)
    t0 = time.perf_counter()
    jobs = [(iz, iy, float(z), float(y), xs.tolist(), None if prior is None else prior[iz, iy].tolist())
            for iz, z in enumerate(zs) for iy, y in enumerate(ys)]
    if workers > 1:
        import multiprocessing as mp
        pool = mp.get_context("spawn").Pool(workers)
        results = pool.imap_unordered(_row, jobs)
    else:
        pool, results = None, map(_row, jobs)
    for done, (iz, iy, row) in enumerate(results, 1):
        out[iz, iy, :] = row
        if progress:
            print(f"\r{done}/{len(jobs)} rows, {time.perf_counter() - t0:.0f} s", end="", file=sys.stderr)
    if pool is not None:
        pool.close()
        pool.join()
    if progress:
        print(file=sys.stderr)
    meta = {"camera_xy": list(CAMERA_POSITION[:2]), "built_s": round(time.perf_counter() - t0, 1),
            "workers": workers, "command": "python -m scene.reach build" + (" --known V1MAP" if known else "")}
    return ReachMap(xs, ys, zs, TILTS_DEG, out, meta)


def draw_figure(m: ReachMap, path: Path, z: float = 0.075) -> None:
    """The map over the camera's view of the empty table: each grid node at table height
    coloured by the least tilt that reaches a target at height `z` there (none: red), with
    the scenario placement box and the region where a cup is fully in view outlined."""
    import cv2

    sc = Scenario(name="empty table", objects=[])
    h = build_diagram(sc)
    model_renderer(h)
    ctx = h.diagram.CreateDefaultContext()
    cam = h.camera
    rgb = np.array(cam.color_image_output_port().Eval(cam.GetMyContextFromRoot(ctx)).data[:, :, :3], dtype=np.uint8)
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    X, K = h.X_WC, h.K
    hgt, wid = img.shape[:2]

    colours = {0.0: (60, 200, 60), 15.0: (40, 220, 230), 30.0: (30, 140, 255), None: (60, 60, 220)}
    overlay = img.copy()
    iz = int(np.argmin(np.abs(m.zs - z)))
    for iy, y in enumerate(m.ys):
        for ix, x in enumerate(m.xs):
            k = int(m.min_tilt[iz, iy, ix])
            col = colours[m.tilts_deg[k] if k >= 0 else None]
            u, v = project([x, y, 0.0], K, X)
            if 0 <= u < wid and 0 <= v < hgt:
                cv2.circle(overlay, (u, v), 4, col, -1)
    img = cv2.addWeighted(overlay, 0.75, img, 0.25, 0)
    box = [(WORKSPACE_X[0], WORKSPACE_Y[0]), (WORKSPACE_X[1], WORKSPACE_Y[0]),
           (WORKSPACE_X[1], WORKSPACE_Y[1]), (WORKSPACE_X[0], WORKSPACE_Y[1])]
    pts = np.array([project([x, y, 0.0], K, X) for x, y in box], np.int32)
    cv2.polylines(img, [pts], True, (255, 255, 255), 2)
    legend = [("vertical grasp", colours[0.0]), ("tilted 15 deg", colours[15.0]),
              ("tilted 30 deg", colours[30.0]), ("out of reach", colours[None]),
              ("placement box (scenario check)", (255, 255, 255))]
    for i, (text, col) in enumerate(legend):
        cv2.rectangle(img, (10, 10 + 22 * i), (26, 26 + 22 * i), col, -1)
        cv2.putText(img, text, (34, 24 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.putText(img, f"reach of a target {z * 100:.1f} cm above the table (dots at table height)",
                (10, hgt - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scene.reach", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="measure the reach map (IK over the grid) and write it")
    b.add_argument("--out", default=str(MAP_PATH))
    b.add_argument("--figure", default=None, help="also draw the figure to this PNG")
    b.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    b.add_argument("--known", default=None, help="a version-1 map (min_tilt) whose failures need not be re-measured")
    f = sub.add_parser("figure", help="draw the shipped map over the camera's view")
    f.add_argument("path")
    args = ap.parse_args(argv)
    if args.cmd == "build":
        known = json.loads(Path(args.known).read_text(encoding="utf-8")) if args.known else None
        m = build(workers=max(1, args.workers), known=known)
        write_atomic(args.out, json.dumps(m.to_json(), separators=(",", ":")) + "\n", what="the reach map")
        print(f"wrote {args.out} ({m.meta['built_s']} s)")
        if args.figure:
            draw_figure(m, Path(args.figure))
    else:
        draw_figure(shipped_map(), Path(args.path))
        print(f"wrote {args.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
