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

from scene import shapes
from scene.perception.shape import Completion, complete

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


def score_hull(vertices: np.ndarray | None, centroid, own, others: dict, true_centroid=None, parts=()) -> dict:
    """One perceived object's hull `vertices` (M, 3) (None: no obstacle) and `centroid` against
    its true solid `own` (a scene.shapes.Solid) and the other true solids (`others`: name ->
    Solid). `true_centroid` saves computing the solid's centroid again. `parts`: the vertices
    of the obstacle's other convex parts (a cup's straws, scene/grasping.py `obstacle_parts`):
    the obstacle is the union of the hulls."""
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
    extra = [(np.asarray(q, float), hull_planes(q)) for q in parts if len(q) >= 4]
    extra = [(q, pl) for q, pl in extra if pl is not None]
    lo_s, hi_s = own.bounds()
    every = np.vstack([v] + [q for q, _ in extra])
    lo, hi = np.minimum(lo_s, every.min(axis=0)), np.maximum(hi_s, every.max(axis=0))
    axes = [np.arange(lo[k] + GRID_M * 0.5371, hi[k], GRID_M) for k in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    in_h = outside_distance(planes, g) <= 0.0
    miss = outside_distance(planes, surface)
    for q, pl in extra:
        in_h |= outside_distance(pl, g) <= 0.0
        miss = np.minimum(miss, outside_distance(pl, surface))
    in_s = own.inside(g)
    union = int(np.count_nonzero(in_h | in_s))
    out["iou"] = float(np.count_nonzero(in_h & in_s) / union) if union else 0.0
    out["miss_m"] = max(0.0, float(miss.max()))
    out["excess_m"] = max(0.0, max(float(own.sdf(q).max()) for q in [v] + [q for q, _ in extra]))
    overlaps = hull_overlaps(v, others, planes)
    for q, pl in extra:
        for n, d in hull_overlaps(q, others, pl).items():
            overlaps[n] = max(d, overlaps.get(n, 0.0))
    out["overlaps"] = overlaps
    out["hull"] = True
    return out


def hull_overlaps(vertices: np.ndarray, others: dict, planes: np.ndarray | None = None) -> dict:
    """For every solid of `others` (name -> Solid) the hull of `vertices` reaches into, how
    deep (m; the deepest of its surface samples inside the hull)."""
    v = np.asarray(vertices, float)
    planes = hull_planes(v) if planes is None else planes
    if planes is None:
        return {}
    lo_h, hi_h = v.min(axis=0), v.max(axis=0)
    overlaps = {}
    for name, s in others.items():
        lo_o, hi_o = s.bounds()
        if not _boxes_meet(lo_h, hi_h, lo_o, hi_o):
            continue
        d = outside_distance(planes, s.samples(SURFACE_STEP_M))
        if d.min() < 0.0:
            overlaps[name] = float(-d.min())
    return overlaps


# ---- a perceived object's completed shape (scene/perception/shape.py) against the truth


def score_completion(c: Completion, truth: shapes.Solid, others: dict | None = None) -> dict:
    """One completion against the simulator's true solid of its object (tests and benches),
    measured by `score_hull` (which `dishbot bench perception` uses too): `iou` of the extent's convex hull with the true solid,
    `centroid_error_m` (the completed centroid to the true volume centroid) and
    `visible_centroid_error_m` (the mean of the visible points, for comparison), and
    `overlap_m`: name -> how deep the hull reaches into each of `others` (name -> true solid),
    only those it reaches into."""
    true_c = truth.centroid()
    r = score_hull(c.hull if len(c.hull) >= 4 else None, c.centroid, truth, others or {}, true_centroid=true_c)
    return {"kind": c.kind, "fitted": c.fitted, "centroid_error_m": r["centroid_m"],
            "visible_centroid_error_m": float(np.linalg.norm(c.visible_centroid - true_c)),
            "iou": r["iou"], "overlap_m": r["overlaps"]}


def true_solid(kind: str, pose: np.ndarray, *, straws: bool = False, handle: bool = False) -> shapes.Solid:
    """The simulator's solid of an object (truth, for scoring): `kind` as the ground truth
    names it ('cup' or 'toy:<shape>'), at its true pose."""
    return shapes.Solid(shapes.parts(kind.split(":")[-1], straws=straws, handle=handle), np.asarray(pose, float))


def score_frame(frame, perception, truth, label_to_object: dict, completions=None) -> list[dict]:
    """Each perceived object matched to the true object holding most of its pixels (the label
    image) and scored (`score_completion`) against it, the other true objects on the table as the
    overlap's candidates; `truth` is the simulator's ObjectTruth list. Rows carry `name`."""
    comps = complete(frame, perception) if completions is None else completions
    solids = {o.name: true_solid(o.kind, o.pose, straws=o.straws) for o in truth if o.location == "table"}
    rows = []
    for o, c in zip(perception.objects, comps):
        vals, cnt = np.unique(np.asarray(frame.label)[o.mask], return_counts=True)
        names = [label_to_object.get(int(v)) for v in vals]
        cand = [(int(k), n) for k, n in zip(cnt, names) if n in solids]
        if not cand:
            continue
        name = max(cand)[1]
        row = score_completion(c, solids[name], {n: s for n, s in solids.items() if n != name})
        row["name"] = name
        rows.append(row)
    return rows
