"""Occlusion inheritance predicted from one frame (the world model's `objects[].inherited`).

When an occluder A of object B is gone (washed, or held up by a LIFT), the camera sees what A
hid: where B continues behind A, B's new pixels may touch an object C that hid A, and C then
occludes B (docs/world-model.md, "Occlusion inheritance"). `predict(perception, frame)` says,
for every B, A and C of the current frame, how many of B's pixels C would touch once A is
gone - from the frame's masks and depths only (what the robot sees, never the simulator):

1. B's expected silhouette: its kind's solid fitted to its visible points and kept out of the
   free space the depth proves (scene.perception.shape `complete_one`), each convex part of it
   projected through the camera (K, X_WC) and filled (`shape.image_silhouette`). Without a
   fitted solid, a shape prior: an upright frustum standing on the table (the fitted plane),
   as tall as B's top; its rim as wide as B's visible points in the top quarter of its height
   across the line of sight (2nd-98th percentile), its axis one rim radius behind their front;
   its base as wide as the visible bottom quarter (the rim's width when too little of it is
   seen, never wider than the rim); projected and filled (the projection of a convex body is
   the convex hull of its projected points). Only objects whose prediction can be non-empty
   are fitted (the fits are most of the time).
2. The pixels A hides that would show B: A's mask inside B's expected silhouette. When two
   objects behind A both claim a pixel, the nearer one (median depth) gets it.
3. The inherited TOU of C on B: those pixels with an 8-neighbour in C (TOU counts the occluded
   object's pixels that touch the occluder, scene.perception.occlusion), for every C nearer
   the camera than B (median depths): one that hides A, one beside it, or one that A hides
   too (then C's own revealed pixels count as C). Where B's solid is fitted, C must be nearer
   along the contact too (`_nearer`: by `MARGIN`, as occlusion_stats decides it), from the
   depths of C's pixels next to it and of B's solid there (`shape.image_depth`).

Choices: a prediction is made only for occluders measured in this frame (an occluder that is
already gone shows nothing to predict from: after its removal the frame measures C on B
directly); C = B is skipped; counts of 0 are left out. The frustum prior, for objects with no
fitted solid, overstates the silhouette where the object is narrow (the bench measures what
the silhouettes cost: `dishbot bench inheritance`).
"""

from __future__ import annotations

import numpy as np

from scene.perception.cloud import plane_basis

RIM = 32  # points per circle of the projected frustum


def _points(obj, depth: np.ndarray, K: np.ndarray, X_WC: np.ndarray) -> np.ndarray:
    """B's visible 3-D points (world), from its mask and the frame's depth."""
    v, u = np.nonzero(obj.mask)
    z = depth[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    u, v, z = u[ok], v[ok], z[ok]
    p_C = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
    return p_C @ X_WC[:3, :3].T + X_WC[:3, 3]


def expected_silhouette(obj, plane, depth, K, X_WC, shape) -> np.ndarray | None:
    """(H, W) bool: where the object would be seen if nothing hid it (the frustum prior), or
    None when it has too few points to fit."""
    import cv2

    pts = _points(obj, depth, K, X_WC)
    if len(pts) < 8:
        return None
    n = np.asarray(plane.normal, np.float64)
    cam = X_WC[:3, 3]
    e = plane_basis(n)
    xy = pts @ e.T                                     # table-plane coordinates
    sight = (np.median(xy, axis=0) - cam @ e.T)
    sight /= max(float(np.linalg.norm(sight)), 1e-9)   # the line of sight, across the table
    across = np.array([-sight[1], sight[0]])
    a, s, hgt = xy @ across, xy @ sight, plane.height(pts)
    top = float(np.percentile(hgt, 98))
    # the rim band (the top quarter) places the axis and its radius; the base band (the
    # bottom quarter, when enough of it is seen) gives the base radius: a frustum
    rim, low = hgt >= 0.75 * top, hgt <= 0.25 * top
    band = rim if rim.sum() >= 8 else np.ones(len(pts), bool)
    lo, hi = np.percentile(a[band], [2, 98])
    r_top = max(0.5 * (hi - lo), 1e-3)
    r_base = r_top
    if low.sum() >= 8:
        blo, bhi = np.percentile(a[low], [2, 98])
        r_base = min(max(0.5 * (bhi - blo), 1e-3), r_top)
    front = float(np.percentile(s[band], 5))
    centre = 0.5 * (lo + hi) * across + (front + r_top) * sight
    t = np.linspace(0.0, 2 * np.pi, RIM, endpoint=False)
    circle = np.cos(t)[:, None] * sight[None, :] + np.sin(t)[:, None] * across[None, :]
    on_plane = lambda ring: (ring @ e) - n * float(plane.height((ring @ e)[:1])[0])  # noqa: E731
    base = on_plane(centre[None, :] + r_base * circle)
    rim3 = on_plane(centre[None, :] + r_top * circle) + n * top
    cyl = np.concatenate([base, rim3])
    p_C = (cyl - X_WC[:3, 3]) @ X_WC[:3, :3]
    if np.any(p_C[:, 2] <= 1e-6):
        return None
    uv = np.stack([K[0, 0] * p_C[:, 0] / p_C[:, 2] + K[0, 2], K[1, 1] * p_C[:, 1] / p_C[:, 2] + K[1, 2]], axis=1)
    hull = cv2.convexHull(np.round(uv).astype(np.int32))
    out = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(out, hull, 1)
    return out.astype(bool)


MARGIN = 0.005   # m: C occludes B along the contact when its edge is this much nearer (occlusion_stats)


def _nearer(o, c, b, touch, span, claimed, fits, depth, K, X_WC) -> bool:
    """Whether C is nearer the camera than B's revealed part along their contact `touch` (in
    the box `span`): the median depth of C's pixels next to it (its visible ones from the
    depth image, its revealed ones from its fitted solid) against the median depth of B's
    fitted solid at the contact, by `MARGIN` (as occlusion_stats decides occlusion)."""
    import cv2
    from scene.perception import shape as shp

    (y0, y1), (x0, x1) = span
    v, u = np.nonzero(touch)
    zb = shp.image_depth(fits[b], K, X_WC, v + y0, u + x0)
    zb = zb[np.isfinite(zb)]
    if not len(zb):
        return True
    h, w = depth.shape
    ya, yb, xa, xb = max(y0 - 1, 0), min(y1 + 1, h), max(x0 - 1, 0), min(x1 + 1, w)
    t = np.zeros((yb - ya, xb - xa), np.uint8)
    t[y0 - ya:y1 - ya, x0 - xa:x1 - xa] = touch
    near = cv2.dilate(t, np.ones((3, 3), np.uint8)).astype(bool)
    seen = near & o.mask[ya:yb, xa:xb]
    zc = depth[ya:yb, xa:xb][seen]
    zc = list(zc[np.isfinite(zc) & (zc > 0)])
    if c in claimed and fits.get(c) is not None:
        rv, ru = np.nonzero(near & claimed[c][ya:yb, xa:xb])
        zr = shp.image_depth(fits[c], K, X_WC, rv + ya, ru + xa)
        zc += list(zr[np.isfinite(zr)])
    if not zc:
        return True
    return float(np.median(zc)) < float(np.median(zb)) - MARGIN


def predict(perception, frame) -> dict[int, dict[int, dict[int, int]]]:
    """{B: {A: {C: TOU}}} over perceived indices: the TOU C would have on B once A is gone."""
    import cv2

    objs = perception.objects
    if not objs or perception.plane is None:
        return {}
    K = np.asarray(frame.K, np.float64)
    X_WC = np.asarray(frame.X_WC, np.float64)
    depth = np.asarray(frame.depth, np.float64)
    if depth.ndim == 3:
        depth = depth[:, :, 0]
    shape = perception.labels.shape
    kernel = np.ones((3, 3), np.uint8)
    behind: dict[int, list[int]] = {}                  # A -> the objects it occludes
    for b, o in enumerate(objs):
        for a in o.occluders:
            behind.setdefault(a, []).append(b)
    silhouettes: dict[int, np.ndarray | None] = {}
    h, w = shape
    fitting = None                                     # what fitting a kind's solid needs (lazily)
    fits: dict = {}                                    # b -> its fitted Completion (None: the frustum)

    def silhouette(b):
        """B's expected silhouette: its kind's fitted solid projected, else the frustum prior."""
        nonlocal fitting
        from scene.perception import shape as shp

        if fitting is None:
            fitting = (shp.FreeSpace(depth, K, X_WC), shp.table_height(perception.plane), X_WC[:2, 3],
                       np.asarray(frame.rgb)[:, :, :3].reshape(-1, 3))
        free, z0, cam_xy, rgb = fitting
        c = shp.complete_one(objs[b].mask, frame, rgb, free, z0, cam_xy)
        sil = shp.image_silhouette(c, K, X_WC, shape)
        fits[b] = c if sil is not None else None
        return sil if sil is not None else expected_silhouette(objs[b], perception.plane, depth, K, X_WC, shape)

    def grown(mask, box):
        """`mask` grown by one pixel (8-neighbours), inside `box` only."""
        (y0, y1), (x0, x1) = box
        ya, xa = max(y0 - 1, 0), max(x0 - 1, 0)
        d = cv2.dilate(mask[ya:min(y1 + 1, h), xa:min(x1 + 1, w)].astype(np.uint8), kernel).astype(bool)
        return d[y0 - ya:y0 - ya + (y1 - y0), x0 - xa:x0 - xa + (x1 - x0)]
    out: dict[int, dict[int, dict[int, int]]] = {}
    for a, bs in sorted(behind.items()):
        free = objs[a].mask.copy()                     # A's pixels not claimed yet
        claimed: dict[int, np.ndarray] = {}            # what A hides of each object behind it
        order = sorted(bs, key=lambda i: (objs[i].depth, i))      # nearest first claims
        ring = cv2.dilate(objs[a].mask.astype(np.uint8), kernel).astype(bool)
        beside = set(np.unique(perception.labels[ring]).tolist()) - {0}     # labels: index + 1
        for k, b in enumerate(order):
            if k == len(order) - 1 and not any(c - 1 not in (a, b) and objs[c - 1].depth < objs[b].depth
                                               for c in beside | {x + 1 for x in bs}):
                continue                               # no C could touch it, nor does its claim matter
            if b not in silhouettes:
                silhouettes[b] = silhouette(b)
            sil = silhouettes[b]
            if sil is None:
                continue
            shown = free & sil
            free &= ~sil
            claimed[b] = shown
            ys, xs = np.nonzero(shown)
            if not len(ys):
                continue
            span = ((int(ys.min()), int(ys.max()) + 1), (int(xs.min()), int(xs.max()) + 1))  # where it counts
            box = tuple(slice(*r) for r in span)
            shown = shown[box]
            for c, o in enumerate(objs):
                if c in (a, b) or not o.depth < objs[b].depth:
                    continue                           # only what is nearer the camera than B
                around = grown(o.mask, span)
                if c in claimed and claimed[c].any():  # C was behind A too: its revealed part
                    around |= grown(claimed[c], span)
                touch = shown & around
                n = int(touch.sum())
                if n > 0 and fits.get(b) is not None and not _nearer(o, c, b, touch, span, claimed, fits, depth, K, X_WC):
                    continue                           # B's revealed edge is not behind C's there
                if n > 0:
                    out.setdefault(b, {}).setdefault(a, {})[c] = n
    return out
