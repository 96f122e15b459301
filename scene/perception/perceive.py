"""From one RGB-D frame to objects: the paper's "point cloud into a world model" (section 4).

Pipeline (`perceive`):
1. organised point cloud from depth + K, in the world frame through X_WC;
2. the table: RANSAC plane (horizontal, seeded), its extent the convex hull of its inliers;
3. object points: above the table by [min_height, max_height] and over the table's hull
   (the band's top drops the arm, the hand and an object lifted in the hand);
4. organised Euclidean clustering: 8-connected pixels whose 3-D points are closer than
   `cluster_abs + cluster_rel * depth` are one segment; small segments are dropped, and
   segments wider than `max_object_extent` are dropped with a warning;
5. TOT/TOU/occlusion ratios on the segments' masks (scene.perception.occlusion), the paper's
   merge rule, re-measured after merging;
6. dirt: green pixels of each object (scene.perception.dirt).

Never raises on a bad frame: problems become `Perception.warnings` and fewer objects.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from scene.perception.cloud import Plane, fit_table_plane, plane_basis, world_rays
from scene.perception.dirt import green_pixels
from scene.perception.occlusion import OcclusionStats, merge_groups, occlusion_stats
from scene.perception.params import PerceptionParams


@dataclass
class PerceivedObject:
    """One segmented object. `index` is its position in `Perception.objects`; `occluders`
    maps the index of each object nearer the camera that touches it to the TOU pixel count."""

    index: int
    mask: np.ndarray            # (H, W) bool
    centroid: np.ndarray        # (3,) world frame, mean of the object's points
    perimeter: int              # TOT
    occluders: dict[int, int]   # occluder index -> TOU
    ratio: float                # occlusion ratio with all its occluders present
    green_pixels: int
    observed: str               # "dirty" | "clean"
    pixels: int
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (inclusive) in the image
    depth: float                # median camera depth of its pixels
    height: float               # top of the object above the table (metres)

    def summary(self) -> dict:
        return {
            "index": self.index,
            "centroid": [round(float(c), 4) for c in self.centroid],
            "pixels": self.pixels,
            "perimeter": self.perimeter,
            "occluders": {str(k): v for k, v in self.occluders.items()},
            "ratio": round(self.ratio, 4),
            "green_pixels": self.green_pixels,
            "observed": self.observed,
        }


@dataclass
class Perception:
    objects: list[PerceivedObject]
    warnings: list[str]
    labels: np.ndarray                 # (H, W) int32, 0 = none, i + 1 = objects[i]
    plane: Plane | None
    timings: dict[str, float] = field(default_factory=dict)
    shape: tuple[int, int] = (0, 0)

    def summary(self) -> dict:
        return {
            "objects": [o.summary() for o in self.objects],
            "warnings": list(self.warnings),
            "plane": None if self.plane is None else {
                "normal": [round(float(x), 5) for x in self.plane.normal],
                "offset": round(self.plane.offset, 5), "inliers": self.plane.inliers},
            "timings_s": {k: round(v, 5) for k, v in self.timings.items()},
        }


def _empty(shape, warnings, plane=None, timings=None) -> Perception:
    h, w = shape
    return Perception([], warnings, np.zeros((h, w), np.int32), plane, timings or {}, (h, w))


def _check_frame(frame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Read and sanity-check the frame's arrays; returns (rgb, depth, K, X_WC, warnings) or
    raises ValueError with a one-line reason when the frame cannot be used at all."""
    warnings: list[str] = []
    try:
        depth = np.asarray(frame.depth, dtype=np.float32)
        rgb = np.asarray(frame.rgb)
        K = np.asarray(frame.K, dtype=np.float64)
        X_WC = np.asarray(frame.X_WC, dtype=np.float64)
    except AttributeError as exc:
        raise ValueError(f"not a frame: {exc}") from None
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2 or depth.shape[0] < 3 or depth.shape[1] < 3:
        raise ValueError(f"depth image has shape {depth.shape}, expected (H, W)")
    if rgb.ndim != 3 or rgb.shape[:2] != depth.shape or rgb.shape[2] not in (3, 4):
        raise ValueError(f"colour image has shape {rgb.shape}, expected {depth.shape + (3,)}")
    rgb = rgb[:, :, :3]
    if rgb.dtype != np.uint8:
        rgb = np.clip(rgb, 0, 255).astype(np.uint8)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"bad intrinsics K {K.tolist()}")
    if X_WC.shape != (4, 4) or not np.all(np.isfinite(X_WC)):
        raise ValueError("bad camera pose X_WC")
    R = X_WC[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4):
        raise ValueError("camera pose X_WC is not a rigid transform")
    nan = int(np.isnan(depth).sum())
    if nan:
        warnings.append(f"{nan} depth pixels are NaN (treated as no return)")
    return rgb, depth, K, X_WC, warnings


def perceive(frame, params: PerceptionParams = PerceptionParams()) -> Perception:
    """Segment the frame into table objects with their occlusion and dirt observations."""
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    shape = tuple(np.shape(getattr(frame, "depth", np.zeros((0, 0))))[:2])
    try:
        rgb, depth, K, X_WC, warnings = _check_frame(frame)
    except ValueError as exc:
        return _empty(shape if len(shape) == 2 else (0, 0), [f"unusable frame: {exc}"])
    h, w = depth.shape
    valid = np.isfinite(depth) & (depth > params.min_depth) & (depth < params.max_depth)
    vi = np.flatnonzero(valid)
    nvalid = len(vi)
    if nvalid < 0.01 * h * w:
        return _empty((h, w), warnings + [f"the camera sees (almost) nothing: {nvalid} of {h * w} pixels have depth"])
    rays = world_rays((h, w), K, X_WC)
    t_C = X_WC[:3, 3]
    z_flat = depth.reshape(-1)
    pts = rays[vi] * z_flat[vi, None].astype(np.float64) + t_C        # world points of valid pixels
    timings["cloud"] = time.perf_counter() - t0

    # ---- the table -------------------------------------------------------------------
    rng = np.random.default_rng(params.seed)
    stride = max(1, nvalid // params.plane_sample)
    sub = pts[::stride]
    plane = fit_table_plane(sub, rng, threshold=params.plane_threshold, iterations=params.plane_iterations,
                            max_tilt_deg=params.plane_max_tilt_deg)
    timings["plane"] = time.perf_counter() - t0
    if plane is None or plane.inliers < params.plane_min_inliers * len(sub):
        return _empty((h, w), warnings + ["no table found: no horizontal plane under the camera"], None, timings)
    hgt = plane.height(pts)
    basis = plane_basis(plane.normal)
    on_plane = np.abs(hgt[::stride]) < params.plane_threshold
    inside_table = _hull_test(sub[on_plane] @ basis.T, params.table_margin)
    (x0, y0), (x1, y1) = params.workspace_min, params.workspace_max
    ok = (hgt > params.min_height) & (hgt < params.max_height)
    ok &= (pts[:, 0] >= x0) & (pts[:, 0] <= x1) & (pts[:, 1] >= y0) & (pts[:, 1] <= y1)
    ci = np.flatnonzero(ok)
    ci = ci[inside_table(pts[ci] @ basis.T)]
    timings["table"] = time.perf_counter() - t0
    if len(ci) == 0:
        warnings.append("no objects on the table")
        return _empty((h, w), warnings, plane, timings)

    # ---- crop to the candidates' bounding box (1 pixel margin) ---------------------------
    cand_flat = vi[ci]
    cy, cx = np.divmod(cand_flat, w)
    ya, yb = max(0, int(cy.min()) - 1), min(h, int(cy.max()) + 2)
    xa, xb = max(0, int(cx.min()) - 1), min(w, int(cx.max()) + 2)
    ch, cw = yb - ya, xb - xa
    cand = np.zeros((ch, cw), bool)
    cand[cy - ya, cx - xa] = True
    p_W = np.full((ch, cw, 3), np.nan)
    p_W[cy - ya, cx - xa] = pts[ci]
    z = np.full((ch, cw), np.inf)
    z[cy - ya, cx - xa] = z_flat[cand_flat]
    height = np.full((ch, cw), np.nan)
    height[cy - ya, cx - xa] = hgt[ci]

    # ---- organised Euclidean clustering ----------------------------------------------
    seg, nseg = _cluster(cand, p_W, z, params)
    timings["cluster"] = time.perf_counter() - t0
    min_px = params.scaled_pixels(params.min_cluster_pixels, h, w)
    counts = np.bincount(seg.reshape(-1), minlength=nseg + 1)
    keep = np.flatnonzero(counts[1:] >= min_px) + 1
    flat_pts = p_W.reshape(-1, 3)
    lut = np.zeros(nseg + 1, np.int32)
    lut[keep] = np.arange(1, len(keep) + 1)
    labels = lut[seg]
    n = len(keep)
    # one huge object: a segment wider than any graspable object is dropped with a warning
    if n:
        m = labels.reshape(-1) > 0
        lab = labels.reshape(-1)[m]
        uvm = flat_pts[m] @ basis.T
        lo = np.full((n + 1, 2), np.inf)
        hi = np.full((n + 1, 2), -np.inf)
        np.minimum.at(lo, lab, uvm)
        np.maximum.at(hi, lab, uvm)
        ext = (hi - lo)[1:].max(axis=1)
        too_big = np.flatnonzero(ext > params.max_object_extent) + 1
        if len(too_big):
            for s in too_big:
                warnings.append(f"dropped a segment {ext[s - 1]:.2f} m wide (wider than "
                                f"{params.max_object_extent} m: not a graspable object)")
            kept = np.setdiff1d(np.arange(1, n + 1), too_big)
            lut2 = np.zeros(n + 1, np.int32)
            lut2[kept] = np.arange(1, len(kept) + 1)
            labels = lut2[labels]
            n = len(kept)
    if n == 0:
        warnings.append("no objects on the table")
        return _empty((h, w), warnings, plane, timings)

    # ---- occlusion and the merge rule ------------------------------------------------
    while True:
        centroids = _centroids(labels, n, flat_pts)
        stats = occlusion_stats(labels, n, z, params.occlusion_margin)
        groups = merge_groups(stats, centroids, params.merge_ratio, params.merge_distance)
        if len(groups) == n:
            break
        lut = np.zeros(n + 1, np.int32)
        for j, g in enumerate(groups, 1):
            lut[np.asarray(g) + 1] = j
        labels = lut[labels]
        n = len(groups)
    timings["occlusion"] = time.perf_counter() - t0

    # ---- dirt --------------------------------------------------------------------------
    inside = labels > 0
    green = np.zeros((ch, cw), bool)
    green[inside] = green_pixels(rgb[ya:yb, xa:xb][inside], params)
    green_counts = np.bincount(labels[green], minlength=n + 1)[1:]
    dirty_min = params.scaled_pixels(params.dirty_pixels, h, w)
    timings["dirt"] = time.perf_counter() - t0

    full = np.zeros((h, w), np.int32)
    full[ya:yb, xa:xb] = labels
    objects = _objects(full, (ya, xa), labels, n, stats, centroids, green_counts, dirty_min, z, height)
    timings["total"] = time.perf_counter() - t0
    return Perception(objects, warnings, full, plane, timings, (h, w))


def _hull_test(uv: np.ndarray, margin: float):
    """A vectorised point-in-convex-hull test for 2-D points (the table's extent)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(uv) > 20000:
        uv = uv[:: len(uv) // 20000 + 1]
    try:
        eq = ConvexHull(uv).equations  # a x + b y + c <= 0 inside, (a, b) unit
    except (QhullError, ValueError):
        return lambda q: np.zeros(len(q), bool)
    return lambda q: (q @ eq[:, :2].T + eq[:, 2]).max(axis=1) <= margin


def _cluster(cand: np.ndarray, p_W: np.ndarray, z: np.ndarray, params: PerceptionParams):
    """Connected components of the organised grid: 8-neighbours both candidates and closer in
    3-D than the depth-dependent threshold are joined."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h, w = cand.shape
    idx = np.full((h, w), -1, np.int64)
    nc = int(cand.sum())
    idx[cand] = np.arange(nc)
    rows, cols = [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ys = slice(0, h - dy)
        yd = slice(dy, h)
        xs = slice(max(0, -dx), w - max(0, dx))
        xd = slice(max(0, dx), w - max(0, -dx))
        both = cand[ys, xs] & cand[yd, xd]
        if not both.any():
            continue
        pa = p_W[ys, xs][both]
        pb = p_W[yd, xd][both]
        za = z[ys, xs][both]
        thr = params.cluster_abs + params.cluster_rel * za
        close = np.einsum("ij,ij->i", pa - pb, pa - pb) < thr * thr
        rows.append(idx[ys, xs][both][close])
        cols.append(idx[yd, xd][both][close])
    if rows:
        r = np.concatenate(rows)
        c = np.concatenate(cols)
    else:
        r = c = np.zeros(0, np.int64)
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(nc, nc))
    nseg, comp = connected_components(graph, directed=False)
    seg = np.zeros((h, w), np.int64)
    seg[cand] = comp + 1
    return seg, nseg


def _centroids(labels: np.ndarray, n: int, flat_pts: np.ndarray) -> np.ndarray:
    lab = labels.reshape(-1)
    m = lab > 0
    sums = np.zeros((n + 1, 3))
    np.add.at(sums, lab[m], flat_pts[m])
    cnt = np.bincount(lab[m], minlength=n + 1)[:, None]
    return (sums / np.maximum(cnt, 1))[1:]


def _objects(full, origin, labels, n, stats: OcclusionStats, centroids, green_counts, dirty_min, z,
             height) -> list[PerceivedObject]:
    import scipy.ndimage as ndi

    out = []
    ya, xa = origin
    slices = ndi.find_objects(labels, max_label=n)
    counts = np.bincount(labels.reshape(-1), minlength=n + 1)
    for i in range(n):
        sl = slices[i]
        sub = labels[sl] == i + 1
        gy, gx = slice(sl[0].start + ya, sl[0].stop + ya), slice(sl[1].start + xa, sl[1].stop + xa)
        mask = np.zeros(full.shape, bool)
        mask[gy, gx] = sub
        out.append(PerceivedObject(
            index=i,
            mask=mask,
            centroid=centroids[i].copy(),
            perimeter=int(stats.tot[i]),
            occluders=stats.occluders(i),
            ratio=stats.ratio(i),
            green_pixels=int(green_counts[i]),
            observed="dirty" if green_counts[i] >= dirty_min else "clean",
            pixels=int(counts[i + 1]),
            bbox=(gx.start, gy.start, gx.stop - 1, gy.stop - 1),
            depth=float(np.median(z[sl][sub])),
            height=float(np.max(height[sl][sub])),
        ))
    return out
