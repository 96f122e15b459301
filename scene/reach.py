"""The measured reach map: where the arm can grasp, shipped as data (`scene/reach_map.json`).

For every node of a grid of target points over the table (x, y every 2 cm, three heights) the
map holds which tilts of the grasp family (scene/grasping.py: 0, 15 or 30 degrees from
vertical) have a whole IK chain - pre-grasp, half-way, grasp, lifted and put-back poses -
with solutions, with the same IK, seeds and order as the robot uses before it moves
(`GraspPlanner.chain`, seeded from the home pose). A turn of the hand about its axis is joint
j6 alone, so reach does not depend on the turn. The planner skips a tilt's IK where the map
says it fails at every node around the target (a failing chain costs up to ~40 solves).

Regenerate (about 50 minutes with 2 workers on the shared 2 cores; the map depends on the arm model, the home pose,
the grasp family and the camera position, which sets the centroid bias direction):

    python -m scene.reach build [--workers 2] [--out scene/reach_map.json] [--figure docs/reach-map.png]

`tests/test_reach.py` spot-checks the shipped map against fresh IK. The scenario loader uses
`ReachMap.check(x, y, z)` to refuse objects no candidate can grasp (unless `reachable: false`).
Lookups are conservative: a point counts as reachable only when every grid node around it (the
four corners of its cell, at the two bracketing heights) is.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

MAP_PATH = Path(__file__).resolve().parent / "reach_map.json"
FORMAT = "dishbot-reach-map"
GRID_X = (0.10, 0.86, 0.02)        # start, stop (inclusive), step (m)
GRID_Y = (-0.36, 0.36, 0.02)
HEIGHTS = (0.03, 0.075, 0.12)      # target heights (m): a lying cup's or toy's centroid ... a tall object's
DEFAULT_CAMERA_XY = (0.95, 0.0)


def _axis(spec) -> np.ndarray:
    a, b, s = spec
    return np.round(np.arange(a, b + s / 2, s), 4)


class ReachMap:
    """The reach map: `bits[iz, iy, ix]` has bit k set when tilt `tilts_deg[k]`'s IK chain
    solves at that node; `min_tilt` is the index of the least such tilt, or -1 (unreachable)."""

    def __init__(self, xs, ys, zs, tilts_deg, bits, meta=None):
        self.xs, self.ys, self.zs = (np.asarray(v, float) for v in (xs, ys, zs))
        self.tilts_deg = tuple(float(t) for t in tilts_deg)
        self.bits = np.asarray(bits, dtype=np.int16)
        low = np.full(self.bits.shape, -1, dtype=np.int8)
        for k in reversed(range(len(self.tilts_deg))):
            low[(self.bits >> k) & 1 == 1] = k
        self.min_tilt = low
        self.meta = dict(meta or {})

    # ---- data ---------------------------------------------------------------------------
    def to_json(self) -> dict:
        return {"format": FORMAT, "version": 2, **self.meta,
                "x": self.xs.tolist(), "y": self.ys.tolist(), "z": self.zs.tolist(),
                "tilts_deg": list(self.tilts_deg), "bits": self.bits.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> "ReachMap":
        if d.get("format") != FORMAT:
            raise ValueError(f"not a reach map (format {d.get('format')!r})")
        meta = {k: v for k, v in d.items() if k not in ("format", "version", "x", "y", "z", "tilts_deg", "bits")}
        return cls(d["x"], d["y"], d["z"], d["tilts_deg"], d["bits"], meta)

    # ---- lookups ------------------------------------------------------------------------
    def _bracket(self, axis: np.ndarray, v: float):
        if v < axis[0] - 1e-9 or v > axis[-1] + 1e-9:
            return None
        i = int(np.clip(np.searchsorted(axis, v, side="right") - 1, 0, len(axis) - 1))
        j = min(i + 1, len(axis) - 1)
        if abs(axis[i] - v) < 1e-9:
            j = i
        return (i, j)

    def _cell(self, arr, x, y, z):
        z = float(np.clip(z, self.zs[0], self.zs[-1]))
        bx, by, bz = self._bracket(self.xs, x), self._bracket(self.ys, y), self._bracket(self.zs, z)
        if bx is None or by is None or bz is None:
            return None
        return arr[np.ix_(sorted(set(bz)), sorted(set(by)), sorted(set(bx)))]

    def min_tilt_at(self, x: float, y: float, z: float) -> float | None:
        """The least tilt (degrees) reaching every grid node around (x, y, z) (else the
        largest of the nodes' least tilts); None when some node is unreachable or the point
        is off the grid."""
        cell = self._cell(self.bits, x, y, z)
        if cell is None or (cell == 0).any():
            return None
        for k, tilt in enumerate(self.tilts_deg):
            if ((cell >> k) & 1 == 1).all():
                return tilt
        return self.tilts_deg[int(self._cell(self.min_tilt, x, y, z).max())]

    def reachable(self, x: float, y: float, z: float) -> bool:
        return self.min_tilt_at(x, y, z) is not None

    def tilt_fails_around(self, x: float, y: float, z: float, tilt_deg: float) -> bool:
        """Does `tilt_deg`'s chain fail at every grid node around (x, y, z) (both bracketing
        heights)? Then the planner need not try it there (off the grid: False, try it)."""
        if tilt_deg not in self.tilts_deg:
            return False
        cell = self._cell(self.bits, x, y, z)
        return cell is not None and bool(((cell >> self.tilts_deg.index(tilt_deg)) & 1 == 0).all())

    def radial_bounds(self, x: float, y: float, z: float) -> tuple[float, float] | None:
        """The reachable interval [r_min, r_max] (m from the arm's base) along the azimuth of
        (x, y) at height z, from the map (None: nothing reachable on that ray)."""
        psi = math.atan2(y, x)
        rs = np.arange(0.05, 1.0, 0.005)
        ok = [r for r in rs if self.reachable(r * math.cos(psi), r * math.sin(psi), z)]
        if not ok:
            return None
        return float(min(ok)), float(max(ok))

    def describe(self, x: float, y: float, z: float) -> str:
        """The reachable bound at (x, y, z) in words, for error messages."""
        psi = math.degrees(math.atan2(y, x))
        b = self.radial_bounds(x, y, z)
        r = math.hypot(x, y)
        if b is None:
            return f"nothing is reachable at azimuth {psi:.0f} deg"
        return (f"at azimuth {psi:.0f} deg the arm grasps from r = {b[0]:.2f} to {b[1]:.2f} m from its base "
                f"(this object's grasp target: r = {r:.2f} m)")


@functools.lru_cache(maxsize=1)
def shipped_map() -> ReachMap:
    """The reach map shipped with dishbot (`scene/reach_map.json`)."""
    return ReachMap.from_json(json.loads(MAP_PATH.read_text(encoding="utf-8")))


# ----------------------------------------------------------------------------- building

def make_planner(camera_xy=DEFAULT_CAMERA_XY, use_map: bool = True):
    """A GraspPlanner configured as DrakeWorld's (the same home pose, bias and limits);
    `use_map=False`: without the shipped map's pruning (to build the map)."""
    from scene.diagram import HOME_Q
    from scene.grasping import GraspPlanner
    from scene.world import CENTROID_BIAS, FINGER_OPEN, GRASP_MIN_Z

    home = np.concatenate([HOME_Q, np.full(3, FINGER_OPEN)])
    return GraspPlanner(home, camera_xy, centroid_bias=CENTROID_BIAS, min_z=GRASP_MIN_Z, finger_open=FINGER_OPEN,
                        reach_map=shipped_map() if use_map else None)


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
    from scene.grasping import TILTS_DEG

    iz, iy, z, y, xs, known = args
    planner = _WORKER.get("planner")
    if planner is None:
        planner = _WORKER["planner"] = make_planner(use_map=False)
    out = [node_bits(planner, float(x), float(y), float(z), TILTS_DEG, None if known is None else known[i])
           for i, x in enumerate(xs)]
    planner._chains.clear()
    return iz, iy, out


def build(progress: bool = True, workers: int = 1, known: dict | None = None) -> ReachMap:
    """Measure the map (every node, every tilt), in `workers` processes. `known`: a version-1
    map (JSON, `min_tilt` per node, same grid) whose failures are taken as measured."""
    from scene.grasping import TILTS_DEG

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
    meta = {"camera_xy": list(DEFAULT_CAMERA_XY), "built_s": round(time.perf_counter() - t0, 1),
            "workers": workers, "command": "python -m scene.reach build" + (" --known V1MAP" if known else "")}
    return ReachMap(xs, ys, zs, TILTS_DEG, out, meta)


def draw_figure(m: ReachMap, path: Path, z: float = 0.075) -> None:
    """The map over the camera's view of the empty table: each grid node at table height
    coloured by the least tilt that reaches a target at height `z` there (none: red), with
    the scenario placement box and the region where a cup is fully in view outlined."""
    import cv2

    from scene.diagram import build_diagram
    from scene.scenario import WORKSPACE_X, WORKSPACE_Y, Scenario

    sc = Scenario(name="empty table", objects=[])
    h = build_diagram(sc)
    ctx = h.diagram.CreateDefaultContext()
    cam = h.camera
    rgb = np.array(cam.color_image_output_port().Eval(cam.GetMyContextFromRoot(ctx)).data[:, :, :3], dtype=np.uint8)
    img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    X, K = h.X_WC, h.K
    hgt, wid = img.shape[:2]

    def project(p):
        pc = (np.asarray(p, float) - X[:3, 3]) @ X[:3, :3]
        return int(round(K[0, 0] * pc[0] / pc[2] + K[0, 2])), int(round(K[1, 1] * pc[1] / pc[2] + K[1, 2]))

    colours = {0.0: (60, 200, 60), 15.0: (40, 220, 230), 30.0: (30, 140, 255), None: (60, 60, 220)}
    overlay = img.copy()
    iz = int(np.argmin(np.abs(m.zs - z)))
    for iy, y in enumerate(m.ys):
        for ix, x in enumerate(m.xs):
            k = int(m.min_tilt[iz, iy, ix])
            col = colours[m.tilts_deg[k] if k >= 0 else None]
            u, v = project([x, y, 0.0])
            if 0 <= u < wid and 0 <= v < hgt:
                cv2.circle(overlay, (u, v), 4, col, -1)
    img = cv2.addWeighted(overlay, 0.75, img, 0.25, 0)
    box = [(WORKSPACE_X[0], WORKSPACE_Y[0]), (WORKSPACE_X[1], WORKSPACE_Y[0]),
           (WORKSPACE_X[1], WORKSPACE_Y[1]), (WORKSPACE_X[0], WORKSPACE_Y[1])]
    pts = np.array([project([x, y, 0.0]) for x, y in box], np.int32)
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
        Path(args.out).write_text(json.dumps(m.to_json(), separators=(",", ":")) + "\n", encoding="utf-8")
        print(f"wrote {args.out} ({m.meta['built_s']} s)")
        if args.figure:
            draw_figure(m, Path(args.figure))
    else:
        draw_figure(shipped_map(), Path(args.path))
        print(f"wrote {args.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
