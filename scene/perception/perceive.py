"""From one RGB-D frame to objects: the paper's "point cloud into a world model" (section 4).

Pipeline (`perceive`):
1. organised point cloud from depth + K, in the world frame through X_WC;
2. the table: RANSAC plane (horizontal, seeded); its extent is the convex hull of its inliers;
   then the depth clean-up (scene.perception.depthfilter): the sensor's shadow and grazing
   holes filled (the colour image and the table decide what lies in a shadow), and, when
   the frame is noisy, a 5x5 median;
3. object points: between `min_height` and `max_height` above the table, inside the workspace
   rectangle (the band's top drops the arm, the hand and an object lifted in the hand);
4. organised Euclidean clustering: 4-connected pixels whose 3-D points are closer than
   `cluster_abs + cluster_rel * depth` are one segment. Small segments are dropped; a segment
   whose footprint on the table is two object-sized blobs joined by a neck is split
   (touching objects, scene.perception.split); segments whose centroid is off the table are
   dropped. Segments wider than `max_object_extent` are dropped with a warning. After the
   merge rule, a dropped piece cut off by a thin nearer object (a straw) is given back to the
   segment it was cut from (`_attach_small`);
5. TOT/TOU/occlusion ratios on the segments' masks (scene.perception.occlusion), then the
   paper's merge rule, re-measured after merging;
6. dirt: green pixels of each object (scene.perception.dirt).

Never raises on a bad frame: problems become `Perception.warnings` and fewer objects;
`Perception.usable` is False when the frame could not be analysed at all.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from scene.camera import world_rays
from scene.perception import kernels
from scene.perception.cloud import Plane, fit_table_plane, plane_basis
from scene.perception.depthfilter import TableView, fill_holes, noise_level, smooth
from scene.perception.dirt import green_pixels, patch_counts, pixels
from scene.perception.occlusion import (OcclusionStats, bridge_gaps, merge_groups, occlusion_stats, overhang,
                                        own_pieces, smooth_outlines)
from scene.perception.params import PerceptionParams
from scene.perception.oversize import (SLACK, STRIDE, Footprints, bridged_groups, extent, fits_one, fragment_groups, limit,
                                      part_groups, segment_kind, split_by_colour, split_oversized)
from scene.perception.shape import KINDS, kind_codes
from scene.perception.split import split_touching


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
    timings: dict[str, float] = field(default_factory=dict)  # seconds from the start to the end of each stage
    shape: tuple[int, int] = (0, 0)
    usable: bool = True                # False: the frame could not be analysed (no depth, no table, ...)
    depth: np.ndarray | None = None    # (H, W) the cleaned depth the masks were cut from (0: none)

    def summary(self) -> dict:
        return {
            "usable": self.usable,
            "objects": [o.summary() for o in self.objects],
            "warnings": list(self.warnings),
            "plane": None if self.plane is None else {
                "normal": [round(float(x), 5) for x in self.plane.normal],
                "offset": round(self.plane.offset, 5), "inliers": self.plane.inliers},
            "timings_s": {k: round(v, 5) for k, v in self.timings.items()},
        }


def _empty(shape, warnings, plane=None, timings=None, usable=True) -> Perception:
    h, w = shape
    return Perception([], warnings, np.zeros((h, w), np.int32), plane, timings or {}, (h, w), usable)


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
    nan = int(np.count_nonzero(np.isnan(depth)))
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
        return _empty(shape if len(shape) == 2 else (0, 0), [f"unusable frame: {exc}"], usable=False)
    h, w = depth.shape
    # (NaN and +-inf fail one of the comparisons: no isfinite pass needed)
    valid = depth > params.min_depth
    valid &= depth < params.max_depth
    nvalid = int(np.count_nonzero(valid))
    if nvalid < 0.01 * h * w:
        return _empty((h, w), warnings + [f"the camera sees (almost) nothing: {nvalid} of {h * w} pixels have depth"],
                      usable=False)
    vi = np.flatnonzero(valid)
    depth = np.where(valid, depth, np.float32(0.0))
    rx, ry, rz = world_rays((h, w), K, X_WC)
    t_C = X_WC[:3, 3].astype(np.float32)
    timings["cloud"] = time.perf_counter() - t0

    # ---- the table: on a subsample of the cloud ------------------------------------------
    rng = np.random.default_rng(params.seed)
    stride = max(1, nvalid // params.plane_sample)
    si = vi[::stride]
    zs = depth.reshape(-1)[si]
    sub = np.stack([t_C[k] + zs * ray.reshape(-1)[si] for k, ray in enumerate((rx, ry, rz))],
                   axis=1).astype(np.float64)
    plane = _table_plane(sub, rng, params)
    timings["plane"] = time.perf_counter() - t0
    if plane is None or plane.inliers < params.plane_min_inliers * len(sub):
        return _empty((h, w), warnings + ["no table found: no horizontal plane under the camera"], None, timings,
                      usable=False)

    # ---- depth clean-up: the sensor's shadow and grazing holes, its noise ----------------
    table = TableView(plane, (rx, ry, rz), t_C, _table_chroma(rgb, sub, si, plane, params))
    depth, filled = fill_holes(depth, valid, int(round(params.fill_max_px * w / 640)), params.fill_same_rel,
                               float(K[0, 0]) * params.sensor_baseline, rgb, params, table)
    changed = bool(filled.any())
    valid = valid | filled
    noisy = noise_level(depth, valid) > params.smooth_min_noise     # (a sensor's frame, not an exact one)
    if params.smooth_ksize > 1 and noisy:
        depth = smooth(depth, valid, params.smooth_ksize)
        changed = True
    # (no re-zeroing needed: the pixels left invalid were zeroed above, and neither the hole
    # filling nor the median writes a pixel it does not also mark valid)
    nx, ny, nz = (np.float32(c) for c in plane.normal)
    f32 = np.float32
    (x0, y0), (x1, y1) = params.workspace_min, params.workspace_max
    # one compiled pass (scene.perception.kernels): the world point of every pixel, its height
    # above the table ((nx X + ny Y) + nz Z) + offset, the candidates (valid, in the height
    # band, inside the workspace) and their bounding rows and columns; float32, the NumPy
    # operations' order
    X, Y, Z, hgt, ok, r0, r1, c0, c1 = kernels.cloud_heights(
        depth, valid, rx, ry, rz, t_C[0], t_C[1], t_C[2], nx, ny, nz, f32(plane.offset),
        f32(params.min_height), f32(params.max_height), f32(x0), f32(x1), f32(y0), f32(y1))
    timings["filter"] = time.perf_counter() - t0
    basis = plane_basis(plane.normal)
    on_plane = np.abs(plane.height(sub)) < params.plane_threshold
    inside_table = _hull_test(sub[on_plane] @ basis.T, params.table_margin)
    timings["table"] = time.perf_counter() - t0
    if r0 < 0:
        warnings.append("no objects on the table")
        return _empty((h, w), warnings, plane, timings)

    # ---- crop to the candidates' bounding box (1 pixel margin) ---------------------------
    ya, yb = max(0, int(r0) - 1), min(h, int(r1) + 2)
    xa, xb = max(0, int(c0) - 1), min(w, int(c1) + 2)
    crop = (slice(ya, yb), slice(xa, xb))
    cand = ok[crop]
    Xc, Yc, Zc = X[crop], Y[crop], Z[crop]
    z = np.where(cand, depth[crop], np.float32(np.inf))
    height = hgt[crop]
    p_W = (Xc, Yc, Zc)

    # ---- organised Euclidean clustering ----------------------------------------------
    seg, nseg = _cluster(cand, Xc, Yc, Zc, z, params)
    timings["cluster"] = time.perf_counter() - t0
    min_px = params.scaled_pixels(params.min_cluster_pixels, h, w)
    counts = np.bincount(seg.reshape(-1), minlength=nseg + 1)
    keep = np.flatnonzero(counts[1:] >= min_px) + 1
    lut = np.zeros(nseg + 1, np.int32)
    lut[keep] = np.arange(1, len(keep) + 1)
    n = len(keep)
    # labels = lut[seg], and the table-plane coordinates of the segments' pixels (only those
    # are ever read): split.table_coordinates(p_W, basis, labels > 0), compiled
    labels, u, v = kernels.relabel_plane_coords(seg, lut, Xc, Yc, Zc, basis[0], basis[1])
    uv = (u, v)
    slices = kernels.find_objects(labels, n) if n else None
    n_seg = n
    extents = kernels.label_extents(labels, n, u, v)        # each segment's (u, v) bounding box
    labels, n = split_touching(labels, n, p_W, basis, params, ~filled[crop], uv, slices, extents)  # touching apart
    # segments whose centroid is not over the table (its convex hull) are not table objects;
    # a segment wider than any graspable object (one huge object) is dropped with a warning
    centroids = None
    if n and n != n_seg:                # a segment was split: the labels changed
        slices = kernels.find_objects(labels, n)
        extents = kernels.label_extents(labels, n, u, v)
    if n:
        ext = np.maximum(extents[1] - extents[0], extents[3] - extents[2])   # max of np.ptp of u, of v
        cen = _centroids(labels, n, p_W)
        on_table = inside_table(cen @ basis.T)
        drop = ~on_table | (ext > params.max_object_extent)
        for s in np.flatnonzero(on_table & (ext > params.max_object_extent)):
            warnings.append(f"dropped a segment {ext[s]:.2f} m wide (wider than "
                            f"{params.max_object_extent} m: not a graspable object)")
        if drop.any():
            kept = np.flatnonzero(~drop) + 1
            lut2 = np.zeros(n + 1, np.int32)
            lut2[kept] = np.arange(1, len(kept) + 1)
            labels = lut2[labels]
            n = len(kept)
            cen = cen[kept - 1]           # the kept segments are unchanged: their centroids too
            slices = [slices[k - 1] for k in kept]
        centroids = cen
    if n == 0:
        warnings.append("no objects on the table")
        return _empty((h, w), warnings, plane, timings)

    # segments wider than any one object of their kind: two touching objects (oversize.py)
    # the kind by colour (shape.kind_codes) of every STRIDE-th pixel of every STRIDE-th row of the segments
    codes = np.zeros(cand.shape, np.int8)
    on = labels[::STRIDE, ::STRIDE] > 0
    codes[::STRIDE, ::STRIDE][on] = kind_codes(rgb[crop][::STRIDE, ::STRIDE][on])
    labels, n_split = split_oversized(labels, n, Xc, Yc, Zc, z, height, codes, params, min_px)
    labels, n_split = split_by_colour(labels, n_split, codes, rgb[crop], z, float(K[0, 0]), min_px)
    if n_split != n:
        n = n_split
        centroids = slices = None
    timings["segments"] = time.perf_counter() - t0
    # ---- occlusion and the merge rule ------------------------------------------------
    while True:
        if centroids is None:
            centroids = _centroids(labels, n, p_W)
        stats = occlusion_stats(labels, n, z, params.occlusion_margin)
        feet = []                       # (built when a join is first asked about: most frames have none)

        def can_join(members, labels=labels, n=n):
            if not feet:
                feet.append(Footprints(labels, n, Xc, Yc, height, codes))
            return feet[0].fits(members)

        groups = merge_groups(stats, centroids, params.merge_ratio, params.merge_distance, can_join=can_join,
                              close_m=params.close_join_m)
        groups = part_groups(groups, stats, centroids, _parts(labels, n, u, v, height, params),
                             params.merge_distance, can_join)
        if params.toy_bridge_px > 0:    # a toy's segments the colour camera sees connected
            if not feet:
                feet.append(Footprints(labels, n, Xc, Yc, height, codes))
            groups = bridged_groups(groups, labels, feet[0],
                                    lambda labels=labels: _toy_coloured(labels, rgb[crop], valid[crop] & ~filled[crop], height, params),
                                    int(round(params.toy_bridge_px * w / 640)), stats, z, params.occlusion_margin)
        if len(groups) == n:
            break
        labels, n = _joined(labels, n, groups)
        centroids = slices = None
    # the pieces under the size cut of one toy's colour that together make a toy no segment
    # holds (a block's sliver behind a cup cut into pieces by the sensor's noise) are one
    made = None                         # (the pixels of the segments _toy_pieces made)
    if params.toy_piece_pixels > 0:
        tp = _toy_pieces(labels, seg, counts, min_px, Xc, Yc, height,
                         valid[crop] & (height < np.float32(params.min_height)), rgb[crop], codes,
                         params.scaled_pixels(params.toy_piece_pixels, h, w))
        if tp is not None:
            labels, n, made = tp
            centroids = slices = None
    # the pieces under the minimum size cut off a segment by something nearer (an object cut
    # into slivers by straws in front of it) are that segment's
    if params.attach_max_gap > 0:
        for _ in range(params.attach_rounds):     # (a piece next to a piece given in the round before)
            att = _attach_small(labels, seg, counts, min_px, Xc, Yc, Zc, depth[crop], height, params, (h, w),
                                codes, rgb[crop])
            if att is None:
                break
            labels = att
            centroids = slices = None
    # the objects' TOT and TOU: on the segments grown across the sensor's gaps between them
    # (a noisy frame's: an exact one has none), never into what the camera sees as table
    # (occlusion.bridge_gaps), and over their parts above the band; then the pieces of
    # one object that a nearer one cuts in two are joined (oversize.fragment_groups)
    passable = ~(valid[crop] & (height < np.float32(params.min_height)))
    links, above, za = _overhang_links(cand, valid[crop], height, Xc, Yc, Zc, depth[crop], params)
    # what the camera sees above the table, no higher than an object's part can be, that no
    # segment holds: pieces given to the segment they continue (occlusion.own_pieces)
    pieces = valid[crop] & (height >= np.float32(params.min_height)) & (height < np.float32(params.overhang_max_height))
    while True:                         # (each pass joins at least two segments, or ends)
        grown = overhang(labels, links, above) if above is not None else labels
        zg = np.where(grown != labels, za, z) if above is not None else z
        if params.piece_max_gap > 0:
            grown, zg = own_pieces(grown, n, zg, pieces & (grown == 0), depth[crop], params.piece_max_gap)
        bridged, bz = bridge_gaps(grown, zg, passable, params.gap_bridge_px if noisy else 0)
        if noisy:                       # the sensor's ragged outlines smoothed (occlusion.smooth_outlines)
            bridged = smooth_outlines(bridged, params.outline_rounds)
        stats = occlusion_stats(bridged, n, bz, params.occlusion_margin, params.edge_inward_px if noisy else 0,
                                params.edge_inward_margin)
        if not params.join_fragments:
            break
        # the occluders: the segments, and the pieces of what is nearer but no segment (a
        # straw's top above the band that the clustering links to no segment; not the arm)
        tou = np.hstack([stats.tou, _unsegmented_tou(labels, n, np.where(labels > 0, z, depth[crop]), valid[crop],
                                                     height, params,
                                                     params.edge_inward_px if noisy else 0)])
        shared = (tou > 0).sum(axis=0) >= 2              # an occluder of two segments or more
        if not shared.any():
            break
        tight = None
        if made is not None:
            tight = np.zeros(n, bool)
            tight[np.unique(labels[made & (labels > 0)]) - 1] = True
        groups = fragment_groups(tou, Footprints(labels, n, Xc, Yc, height, codes, tight))
        if len(groups) == n:
            break
        labels, n = _joined(labels, n, groups)
        centroids = slices = None
    # a contact across a strip of table the depth closed (under its lateral resolution) is none
    if noisy and table.chroma is not None and params.contact_table_chroma > 0:
        stats = contacts_seen_in_colour(stats, bridged, n, rgb[crop], table.chroma, params)
    if centroids is None:
        centroids = _centroids(labels, n, p_W)
    timings["occlusion"] = time.perf_counter() - t0

    # ---- dirt --------------------------------------------------------------------------
    # each object's green pixels, every patch counted for the object it is on (dirt.patch_counts)
    sub = labels[::STRIDE, ::STRIDE]
    can_own = np.ones(n + 1, bool)      # (a toy carries no dirt: its colours say so)
    for s in np.unique(sub[(sub > 0) & (codes[::STRIDE, ::STRIDE] > 0)]):
        can_own[s] = segment_kind(codes[::STRIDE, ::STRIDE][sub == s]) in ("cup", "unknown")
    green_counts = patch_counts(labels, n, green_pixels(rgb[crop], params), valid[crop] & ~filled[crop], depth[crop],
                                can_own, params, max(1, int(round(3 * w / 640))))[1:]
    dirty_min = params.scaled_pixels(params.dirty_pixels, h, w)
    timings["dirt"] = time.perf_counter() - t0

    full = np.zeros((h, w), np.int32)
    full[ya:yb, xa:xb] = labels
    objects = _objects(full, (ya, xa), labels, n, stats, centroids, green_counts, dirty_min, z, height, slices)
    timings["total"] = time.perf_counter() - t0
    return Perception(objects, warnings, full, plane, timings, (h, w), depth=depth)


def _table_chroma(rgb: np.ndarray, sub: np.ndarray, si: np.ndarray, plane: Plane, params: PerceptionParams):
    """Median CIE Lab colour of the table's pixels (the plane's inliers among the subsample)."""
    from scene.perception.dirt import lab

    on = np.abs(plane.height(sub)) < params.plane_threshold
    if on.sum() < 50:
        return None
    px = lab(rgb.reshape(-1, 3)[si[on]])
    return np.median(px, axis=0)


def _table_plane(sub: np.ndarray, rng: np.random.Generator, params: PerceptionParams) -> Plane | None:
    """The table: the dominant horizontal plane, unless that plane is the top of something
    standing on a lower horizontal plane (a big box): a plane with enough support below it,
    and less than `max_height` below, is the table instead. A lower plane farther down (the
    floor seen past the table's edge) does not replace the table."""
    def fit(points):
        return fit_table_plane(points, rng, threshold=params.plane_threshold,
                               iterations=params.plane_iterations, max_tilt_deg=params.plane_max_tilt_deg)

    plane = fit(sub)
    for _ in range(2):
        if plane is None:
            return None
        below = sub[plane.height(sub) < -3 * params.plane_threshold]
        if len(below) < params.plane_min_inliers * len(sub):
            return plane
        lower = fit(below)
        if lower is None or lower.inliers < params.plane_min_inliers * len(sub):
            return plane
        top = sub[np.abs(plane.height(sub)) < params.plane_threshold].mean(axis=0)
        if lower.height(top[None, :])[0] >= params.max_height:
            return plane
        plane = Plane(lower.normal, lower.offset, int((np.abs(lower.height(sub)) < params.plane_threshold).sum()))
    return plane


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


def _cluster(cand: np.ndarray, X: np.ndarray, Y: np.ndarray, Z: np.ndarray, z: np.ndarray,
             params: PerceptionParams):
    """Organised Euclidean clustering (as PCL's organised cluster extraction): 4-neighbours
    that are both candidates and closer in 3-D than `cluster_abs + cluster_rel * depth` are
    joined. The graph is laid out on a grid of twice the resolution (pixels on even cells,
    the joins between them on the odd cells in between: `kernels.cluster_grid`) so that
    OpenCV's connected components label it in one pass."""
    import cv2

    grid = kernels.cluster_grid(cand, X, Y, Z, z, np.float32(params.cluster_rel), np.float32(params.cluster_abs))
    count, lab = cv2.connectedComponents(grid, connectivity=4, ltype=cv2.CV_32S)
    return lab[::2, ::2], count - 1


def _joined(labels: np.ndarray, n: int, groups: list[list[int]]) -> tuple[np.ndarray, int]:
    """The labels with each group of segments (indices 0..n-1) one label, in the groups' order."""
    lut = np.zeros(n + 1, np.int32)
    for j, g in enumerate(groups, 1):
        lut[np.asarray(g) + 1] = j
    return lut[labels], len(groups)


def contacts_seen_in_colour(stats: OcclusionStats, labels: np.ndarray, n: int, rgb: np.ndarray,
                            table_lab: np.ndarray, params: PerceptionParams) -> OcclusionStats:
    """`stats` without the contacts that the colour image shows are none: two segments touch
    only if they still touch once their outline pixels of the table's colour (CIE Lab,
    lightness weighted by `dirt_lightness_weight`, within `contact_table_chroma`) are taken
    out. Two objects 1-3 px apart in the image have a strip of table between them that the
    depth sensor cannot resolve (its lateral noise moves edges by about a pixel, the 5x5
    median closes the rest, and the masks are grown across its gaps), so their masks touch;
    the colour camera sees the strip. TOT, and the TOU of the pairs that still touch, are
    unchanged."""
    import cv2

    from scene.perception.dirt import lab

    if n == 0 or not (stats.touch > 0).any():
        return stats
    lab16 = labels.astype(np.uint16)
    kernel = np.ones((3, 3), np.uint8)
    edge = (labels > 0) & ((cv2.erode(lab16, kernel) != lab16) | (cv2.dilate(lab16, kernel) != lab16))
    ys, xs = np.nonzero(edge)
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
    d = np.linalg.norm((lab(pixels(rgb, ys, xs)) - np.asarray(table_lab, np.float32).reshape(1, 3)) * wgt, axis=1)
    table_like = d <= np.float32(params.contact_table_chroma)
    if not table_like.any():
        return stats
    peeled = labels.copy()
    peeled[ys[table_like], xs[table_like]] = 0
    keep = occlusion_stats(peeled, n, np.zeros(labels.shape, np.float32)).touch > 0
    if keep[stats.touch > 0].all():
        return stats
    nearer = stats.nearer & keep
    return OcclusionStats(tot=stats.tot, touch=np.where(keep, stats.touch, 0), nearer=nearer,
                          tou=np.where(nearer, stats.tou, 0))


def _unsegmented_tou(labels, n, depth, valid, height, params, inward_px: int = 0) -> np.ndarray:
    """(n, m): the TOU on each of the n segments of `labels` (not grown across the gaps: a
    grown edge takes the depth of what it grew into) of each of the m connected pieces of what
    the camera sees above the table that is no segment (depth, at least `min_height` up, label
    0), where that piece is nearer (`occlusion.occlusion_stats`). For joining the
    pieces of one object that such a thing cuts in two (gen-1-001: a cup cut by the straw of a
    cup in front of it, the straw's top above the band and in no segment); not the arm."""
    import cv2

    free = (valid & (height >= np.float32(params.min_height)) & (labels == 0)).astype(np.uint8)
    m, comp = cv2.connectedComponents(free, connectivity=8)
    if m <= 1:
        return np.zeros((n, 0), np.int64)
    # only pieces no higher than an object's part can be (a straw's top, `overhang_max_height`):
    # the arm reaches higher, and it lies in front of several objects at once (in clutter-10's
    # lifted frame it joined a piece of one cup to its neighbour)
    high = np.zeros(m, bool)
    high[comp[(free > 0) & (height >= np.float32(params.overhang_max_height))]] = True
    keep = np.flatnonzero(~high & (np.arange(m) > 0))
    if not len(keep):
        return np.zeros((n, 0), np.int64)
    lut = np.zeros(m, np.int32)                     # (int32 as the labels: the compiled occlusion_stats)
    lut[keep] = np.arange(1, len(keep) + 1)
    comp = lut[comp]
    m = len(keep) + 1
    ext = np.where(comp > 0, comp + np.int32(n), labels)
    return occlusion_stats(ext, n + m - 1, depth, params.occlusion_margin, inward_px,
                           params.edge_inward_margin).tou[:n, n:]


def _overhang_links(cand, valid, height, X, Y, Z, depth, params):
    """(links, above, depth) for `occlusion.overhang`: the pixels of the crop above the height
    band (up to `overhang_max_height`), and the connected components of the clustering over
    them and the candidates; (None, None, None) when no pixel is above the band."""
    import cv2

    above = valid & (height >= np.float32(params.max_height)) & (height < np.float32(params.overhang_max_height))
    if not above.any():
        return None, None, None
    both = cand | above
    za = np.where(both, depth, np.float32(np.inf))
    grid = kernels.cluster_grid(both, X, Y, Z, za, np.float32(params.cluster_rel), np.float32(params.cluster_abs))
    _, lab = cv2.connectedComponents(grid, connectivity=4, ltype=cv2.CV_32S)
    return lab[::2, ::2], above, za


def _parts(labels: np.ndarray, n: int, u: np.ndarray, v: np.ndarray, height: np.ndarray, params) -> np.ndarray:
    """Segments that cannot be whole objects: every object stands on the table, so a segment
    whose footprint fits in `part_max_extent` and whose lowest point is more than
    `part_min_lift` above the table is a part of one seen apart from the rest (a mug's handle
    behind its body, a straw)."""
    out = np.zeros(n, bool)
    if n == 0:
        return out
    ext = kernels.label_extents(labels, n, u, v)
    size = np.maximum(ext[1] - ext[0], ext[3] - ext[2])
    # the footprint measured as oversize.extent does (2nd to 98th percentile along its
    # principal axes): a few flying pixels at a handle's edge widen its bounding box past the
    # limit (generated scenes: a handle 3.1-3.6 cm by its box, 2.1-3.1 cm so)
    small = np.flatnonzero(size < 2 * params.part_max_extent)
    if len(small) == 0:
        return out
    slices = kernels.find_objects(labels, n)
    for s in small:
        sl = slices[s]
        m = labels[sl] == s + 1
        if height[sl][m].min() > params.part_min_lift:
            out[s] = extent(np.stack([u[sl][m], v[sl][m]], axis=1).astype(np.float64)) < params.part_max_extent
    return out


def _attach_small(labels, seg, counts, min_px, X, Y, Z, depth, height, params, labels_shape, codes, rgb):
    """The labels with each cluster the size cut dropped (`seg`'s clusters of fewer than
    `min_px` but at least `attach_min_pixels`) given to the segment it was cut from by
    something nearer: sampled along 8 directions up to `attach_reach_px` (at 640 px wide) from
    its pixels, the segment with most pixels within `attach_max_gap` in 3-D of them that lie
    beyond a pixel at least `attach_behind` nearer the camera than the piece; never to a
    segment of another kind's colour, nor when the two together are wider than that kind
    (`oversize.limit` without its slack for the sensor). `labels_shape` is the full frame's
    (h, w), `codes` the kind codes of every STRIDE-th pixel (`shape.kind_codes`). None when
    no piece is given."""
    small = (counts < min_px) & (counts >= params.scaled_pixels(params.attach_min_pixels, *labels_shape))
    small[0] = False
    if not small.any():
        return None
    pix = small[seg] & (labels == 0)
    ys, xs = np.nonzero(pix)
    if len(ys) == 0:
        return None
    h, w = labels.shape
    reach = max(1, int(round(params.attach_reach_px * labels_shape[1] / 640)))
    steps = np.arange(1, reach + 1)
    dirs = np.array([(0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)])
    off = (dirs[:, None, :] * steps[None, :, None]).reshape(-1, 2)          # (8 reach, 2)
    yy = np.clip(ys[:, None] + off[None, :, 0], 0, h - 1)
    xx = np.clip(xs[:, None] + off[None, :, 1], 0, w - 1)
    lab = labels[yy, xx]
    hit = lab > 0
    if params.attach_behind:
        # only across something nearer: a sample counts when a pixel between it and the
        # piece is at least `attach_behind` nearer the camera than the piece (a straw in front)
        zp = depth[ys, xs]
        zz = depth[yy, xx].reshape(len(ys), 8, reach)
        nearer = (zz > 0) & (zz < (zp - np.float32(params.attach_behind))[:, None, None])
        cum = np.maximum.accumulate(nearer, axis=2)
        hit &= np.concatenate([np.zeros((len(ys), 8, 1), bool), cum[..., :-1]], axis=2).reshape(hit.shape)
    if not hit.any():
        return None
    pi, oi = np.nonzero(hit)
    ty, tx = yy[pi, oi], xx[pi, oi]
    sy, sx = ys[pi], xs[pi]
    d2 = (X[ty, tx] - X[sy, sx]) ** 2 + (Y[ty, tx] - Y[sy, sx]) ** 2 + (Z[ty, tx] - Z[sy, sx]) ** 2
    near = d2 < np.float32(params.attach_max_gap ** 2)
    if not near.any():
        return None
    cl = seg[sy[near], sx[near]].astype(np.int64)
    lb = lab[pi[near], oi[near]].astype(np.int64)
    # of one kind: no piece of one kind's colour goes to a segment of another's (a red block's
    # sliver is no blue block's), by the most common kind colour of each (`shape.kind_codes`)
    nk = len(KINDS) + 1
    nl = int(labels.max()) + 1
    sk = np.bincount((labels[::STRIDE, ::STRIDE].astype(np.int64) * nk + codes[::STRIDE, ::STRIDE]).ravel(),
                     minlength=nl * nk).reshape(nl, nk)
    seg_kind = np.argmax(sk[:, 1:], axis=1) + 1
    seg_kind[sk[:, 1:].max(axis=1) * 4 < sk.sum(axis=1)] = 0               # (a quarter votes, or no kind)
    pk = np.bincount(seg[ys, xs].astype(np.int64) * nk + kind_codes(pixels(rgb, ys, xs)), minlength=len(counts) * nk)
    pk = pk.reshape(len(counts), nk)
    piece_kind = np.argmax(pk[:, 1:], axis=1) + 1
    piece_kind[pk[:, 1:].max(axis=1) * 4 < pk.sum(axis=1)] = 0
    same = (piece_kind[cl] == 0) | (seg_kind[lb] == 0) | (piece_kind[cl] == seg_kind[lb])
    cl, lb = cl[same], lb[same]
    if len(cl) == 0:
        return None
    key = cl * (int(labels.max()) + 1) + lb
    uk, votes = np.unique(key, return_counts=True)
    order = np.lexsort((-votes, uk // (int(labels.max()) + 1)))            # per cluster, most votes first
    uk = uk[order]
    cls = uk // (int(labels.max()) + 1)
    first = np.ones(len(uk), bool)
    first[1:] = cls[1:] != cls[:-1]
    to = np.zeros(len(counts), np.int32)
    to[cls[first]] = (uk[first] % (int(labels.max()) + 1)).astype(np.int32)
    # and the segment with the piece still fits one object of its kind (oversize.fits_one: two
    # blocks side by side, one seen whole and the other as a sliver, stay apart)
    for c in np.flatnonzero(to):
        t = to[c]
        sm = labels[::STRIDE, ::STRIDE] == t
        pm = pix & (seg == c)
        xy = np.concatenate([np.stack([X[::STRIDE, ::STRIDE][sm], Y[::STRIDE, ::STRIDE][sm]], axis=1),
                             np.stack([X[pm], Y[pm]], axis=1)]).astype(np.float64)
        k = int(seg_kind[t]) or int(piece_kind[c])
        top = float(np.percentile(np.concatenate([height[::STRIDE, ::STRIDE][sm], height[pm]]), 98))
        kind = KINDS[k - 1] if k else "unknown"
        # (no slack for the sensor here: the union must fit the kind's own width)
        if not fits_one(xy, kind, top) or extent(xy) > limit(kind, top) - SLACK:
            to[c] = 0
    give = pix & (to[seg] > 0)
    if not give.any():
        return None
    out = labels.copy()
    out[give] = to[seg[give]]
    return out


TOY_PIECE_GAP = 4       # px: a toy's pieces are joined across pixels of its colour this near them


def _toy_coloured(labels: np.ndarray, rgb: np.ndarray, measured: np.ndarray, height: np.ndarray,
                  params: PerceptionParams) -> np.ndarray:
    """(H, W) bool: the pixels in no segment, that the sensor's depth (`measured`: not filled
    by the clean-up, which may have given a shadowed toy's pixels the table's depth) does not
    prove table, whose colour
    is a toy's: saturated (Lab chroma from `shape.CHROMA_NEUTRAL`: no cup's white or grey, not
    the table's) and not one a cup's pixels vote with (`shape.kind_codes`: its dirt's green, a
    straw's blue). Saturated hues no kind votes for count: the tower's orange middle is one."""
    from scene.perception.dirt import lab
    from scene.perception.shape import CHROMA_NEUTRAL

    free = (labels == 0) & ~(measured & (height < np.float32(params.min_height)))
    out = np.zeros(labels.shape, bool)
    px = rgb[free]
    c = lab(px)
    out[free] = (np.hypot(c[:, 1], c[:, 2]) >= CHROMA_NEUTRAL) & (kind_codes(px) != 1 + KINDS.index("cup"))
    return out


def _toy_pieces(labels, seg, counts, min_px, X, Y, height, table, rgb, codes, min_total):
    """(labels, n, made) with each group of clusters the size cut dropped that is one toy no
    segment holds made a segment of its own (`made`: their pixels), or None. A cluster is a
    toy's piece when most of its pixels have that toy's colour (`shape.kind_codes`: the
    block's red, the duck's yellow, the tower's purple); a toy's pieces that touch in the image
    (8-neighbours across a pixel's gap, or across unsegmented pixels of its colour that the
    depth does not prove table) are one group; a group is a toy when it holds `min_total`
    pixels or more, fits one object of its kind (`oversize.fits_one`: no wider than the kind,
    no higher than its top: a red straw's piece above a cup's rim is no block) and touches no
    segment of its kind (within 2 px: then it is that object's piece). `codes` (the kind
    codes of every STRIDE-th pixel) gets the new segments' codes."""
    import cv2

    small = counts < min_px
    small[0] = False
    ys, xs = np.nonzero((labels == 0) & (seg > 0))      # (the clusters' pixels in no segment)
    cl = seg[ys, xs]
    keep = small[cl]
    ys, xs, cl = ys[keep], xs[keep], cl[keep].astype(np.int64)
    if len(ys) < min_total:
        return None
    nk = len(KINDS) + 1
    kc = kind_codes(pixels(rgb, ys, xs)).astype(np.int64)
    pk = np.bincount(cl * nk + kc, minlength=len(counts) * nk).reshape(len(counts), nk)
    piece_kind = np.argmax(pk[:, 1:], axis=1) + 1
    piece_kind[pk[:, 1:].max(axis=1) * 2 < pk.sum(axis=1)] = 0           # (most of its pixels)
    piece_kind[piece_kind < 2] = 0                                       # (toys only: not a cup's white)
    pk_of = piece_kind[cl]
    if np.count_nonzero(pk_of) < min_total:
        return None
    pkind = np.zeros(labels.shape, np.int8)
    pkind[ys, xs] = pk_of
    n = int(labels.max())
    out = None
    kernel = np.ones((3, 3), np.uint8)
    near = np.ones((2 * TOY_PIECE_GAP + 1, 2 * TOY_PIECE_GAP + 1), np.uint8)
    H, W = labels.shape
    pad = TOY_PIECE_GAP + 3
    for k in np.unique(pk_of[pk_of > 0]):
        kind = KINDS[k - 1]
        on = pk_of == k
        if np.count_nonzero(on) < min_total:
            continue
        # (in the window of its pieces; its corner on the STRIDE grid of `codes`)
        y0 = max(0, int(ys[on].min()) - pad) // STRIDE * STRIDE
        x0 = max(0, int(xs[on].min()) - pad) // STRIDE * STRIDE
        win = (slice(y0, min(H, int(ys[on].max()) + pad + 1)), slice(x0, min(W, int(xs[on].max()) + pad + 1)))
        m = pkind[win] == k
        lw = labels[win]
        # (joined across the pixels of its colour between them that the depth does not prove
        # table: no depth, or unsegmented; those up to TOY_PIECE_GAP px from the pieces)
        conn = m.copy()
        sub = (cv2.dilate(m.astype(np.uint8), near) > 0) & (lw == 0) & ~table[win] & ~m
        if sub.any():
            conn[sub] = kind_codes(rgb[win][sub]) == k
        count, lab = cv2.connectedComponents(cv2.dilate(conn.astype(np.uint8), kernel), connectivity=8)
        lab = np.where(m, lab, 0)
        sizes = np.bincount(lab.ravel(), minlength=count)
        for g in np.flatnonzero(sizes[1:] >= min_total) + 1:
            gm = lab == g
            xy = np.stack([X[win][gm], Y[win][gm]], axis=1).astype(np.float64)
            top = float(np.percentile(height[win][gm], 98))
            if not fits_one(xy, kind, top):
                continue
            # beside a segment of its kind (within 2 px) it is that object's piece (a toy's face in
            # the projector's shadow beside the rest of it), not another toy
            ring = cv2.dilate(gm.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & (lw > 0)
            if any(segment_kind(codes[::STRIDE, ::STRIDE][(labels == t)[::STRIDE, ::STRIDE]]) == kind
                   for t in np.unique(lw[ring])):
                continue
            if out is None:
                out = labels.copy()
            n += 1
            out[win][gm] = n
            gs = gm[::STRIDE, ::STRIDE]             # (its colour codes, as every segment's: the kind)
            codes[win][::STRIDE, ::STRIDE][gs] = kind_codes(rgb[win][::STRIDE, ::STRIDE][gs])
    return None if out is None else (out, n, out > labels.max())


def _centroids(labels: np.ndarray, n: int, p_W) -> np.ndarray:
    """Mean world point of each label 1..n; `p_W` is (H, W, 3) or the three (H, W) coordinate images."""
    xyz = tuple(p_W[..., k] for k in range(3)) if isinstance(p_W, np.ndarray) else p_W
    cnt, sums = kernels.label_sums(labels, n, *xyz)     # float64 sums in raster order, as np.bincount
    cnt = np.maximum(cnt, 1)
    return np.stack([sums[k] / cnt for k in range(3)], axis=1)[1:]


def _objects(full, origin, labels, n, stats: OcclusionStats, centroids, green_counts, dirty_min, z,
             height, slices=None) -> list[PerceivedObject]:
    out = []
    ya, xa = origin
    if slices is None:                  # (the caller's, when the labels did not change since)
        slices = kernels.find_objects(labels, n)
    ratios = stats.ratios()
    pixels, depths, heights = kernels.object_depths(labels, n, z, height)   # np.median, np.max per label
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
            ratio=float(ratios[i]),
            green_pixels=int(green_counts[i]),
            observed="dirty" if green_counts[i] >= dirty_min else "clean",
            pixels=int(pixels[i]),
            bbox=(gx.start, gy.start, gx.stop - 1, gy.stop - 1),
            depth=float(depths[i]),
            height=float(heights[i]),
        ))
    return out
