"""How well an obstacle hull stands for the true object (for the bench and tests: truth only).

Perception hands the grasp checks, for every perceived object, a set of points whose convex
hull is the obstacle (scene/grasping.py `hull_points`); the simulator knows each object's true
solid (scene/shapes.py, placed by its true pose). `score_hull(vertices, centroid, own, others)`
measures one perceived object matched to the true object `own`:

- `iou`: the hull's volume overlap with the true solid (|H & S| / |H | S| on a grid `GRID_M`
  apart over both boxes);
- `centroid_m`, `centroid_xy_m`: the perceived centroid (the grasp's target) against the true
  solid's volume centroid, in 3-D and on the table;
- `miss_m`: how far the true solid's surface reaches outside the hull (its farthest surface
  sample; a lower bound near the hull's edges): more than the grasp checks' clearance and a
  grasp checked against the hull could touch the object;
- `excess_m`: how far the hull reaches beyond its own object into space (its farthest vertex's
  signed distance to the solid);
- `overlaps`: for every other true object the hull reaches into, how deep (m; the deepest of
  that object's surface samples inside the hull): a hull inside another object blocks that
  object's grasps (the issue's "blocked by obj2 ... (-42 mm)").

Without a hull (too few points for an obstacle) the object is all missed: `iou` 0 and
`miss_m` its whole size. NumPy and SciPy only.
"""

from __future__ import annotations

import numpy as np

GRID_M = 0.003          # the IoU's grid
SURFACE_STEP_M = 0.004  # the true solids' surface samples


def hull_planes(vertices: np.ndarray) -> np.ndarray | None:
    """The hull's outward face planes (F, 4): n.p + d <= 0 inside; None when it is flat."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(np.asarray(vertices, float)).equations
    except (QhullError, ValueError):
        return None


def outside_distance(planes: np.ndarray, p: np.ndarray) -> np.ndarray:
    """max over faces of n.p + d for points (N, 3): > 0 outside (a lower bound on the distance
    to the hull), <= 0 inside (minus the exact distance to its boundary)."""
    return np.max(np.asarray(p, float) @ planes[:, :3].T + planes[:, 3], axis=1)


def _boxes_meet(lo_a, hi_a, lo_b, hi_b, margin=0.0) -> bool:
    return bool(np.all(lo_a - margin <= hi_b) and np.all(lo_b - margin <= hi_a))


def score_hull(vertices: np.ndarray | None, centroid, own, others: dict, true_centroid=None) -> dict:
    """One perceived object's hull `vertices` (M, 3) (None: no obstacle) and `centroid` against
    its true solid `own` (a scene.shapes.Solid) and the other true solids (`others`: name ->
    Solid). `true_centroid` saves computing the solid's centroid again."""
    tc = own.centroid() if true_centroid is None else np.asarray(true_centroid, float)
    c = np.asarray(centroid, float)
    out = {"centroid_m": float(np.linalg.norm(c - tc)), "centroid_xy_m": float(np.linalg.norm(c[:2] - tc[:2]))}
    surface = own.samples(SURFACE_STEP_M)
    planes = None if vertices is None or len(vertices) < 4 else hull_planes(vertices)
    if planes is None:
        size = float(np.linalg.norm(surface.max(axis=0) - surface.min(axis=0)))
        out.update(iou=0.0, miss_m=size, excess_m=0.0, overlaps={}, hull=False)
        return out
    v = np.asarray(vertices, float)
    lo_s, hi_s = own.bounds()
    lo_h, hi_h = v.min(axis=0), v.max(axis=0)
    lo, hi = np.minimum(lo_s, lo_h), np.maximum(hi_s, hi_h)
    axes = [np.arange(lo[k] + GRID_M * 0.5371, hi[k], GRID_M) for k in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    in_h = outside_distance(planes, g) <= 0.0
    in_s = own.inside(g)
    union = int(np.count_nonzero(in_h | in_s))
    out["iou"] = float(np.count_nonzero(in_h & in_s) / union) if union else 0.0
    out["miss_m"] = max(0.0, float(outside_distance(planes, surface).max()))
    out["excess_m"] = max(0.0, float(own.sdf(v).max()))
    overlaps = {}
    for name, s in others.items():
        lo_o, hi_o = s.bounds()
        if not _boxes_meet(lo_h, hi_h, lo_o, hi_o):
            continue
        d = outside_distance(planes, s.samples(SURFACE_STEP_M))
        if d.min() < 0.0:
            overlaps[name] = float(-d.min())
    out["overlaps"] = overlaps
    out["hull"] = True
    return out
