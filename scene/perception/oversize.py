"""Segments larger than any one object: split them, and never merge into one.

Every object on the table is of a known kind (scene/shapes.py): a cup (upright or lying, with
or without a handle) or one of the toys. None is wider than its kind's solid, so a segment whose
footprint on the table is wider than the widest pose of its kind (the kind told by colour,
scene.perception.shape.classify) holds two objects that Euclidean clustering joined where
they touch: a cup behind another, seen over its rim; a toy pressed against a cup. Its pixels
are clustered again with a tighter threshold (the link distance scaled by each of
`TIGHTER` in turn) until it falls apart into two or more parts; the pixels of the small
pieces that tightening also cuts off go to the nearest part, and touching parts are joined
again while their union still fits one object. When that gives no parts that fit, the
footprint is grouped around 2 or 3 centres (k-means), and a cup segment at its cups' axes
(`_cup_axes`: a row of touching cups from a low camera). The segment is split only when
every part then fits one object of its kind (no wider, and a toy no higher, than that
kind): a segment that does not fall apart so is something no known kind is (a big box, a
wall) and is left as it is.

The width is measured robustly: the extent of the segment's points along the principal axes
of their footprint, between the 2nd and 98th percentiles (a few flying pixels at a depth edge
do not widen it). `fits_one` is the same test for a union of segments (the merge rules ask
it before joining two segments into one object).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from scene import shapes
from scene.perception import kernels

SLACK = 0.012             # m: the sensor's noise and a rim's edge widen a segment this much at most
TIGHTER = (0.6, 0.4, 0.25)  # the link distance's scale factors tried in turn on a too-wide segment
STRIDE = 2                # every 2nd pixel of a segment measures its width
BODY_WIDTH = 2 * shapes.CUP_RADIUS  # m: a cup's widest without its handle (its rim)


@lru_cache(maxsize=None)
def kind_width(kind: str, lying: bool = False, top: float = 0.15) -> tuple[float, float]:
    """(width, height) of `kind` resting on the table (upright, or a cup `lying`): the largest
    distance between two points of its footprint and its top above the table (m), from the
    solids of scene/shapes.py (a cup with a handle, and straws up to `top`, perception's
    height band; a lying cup has no straws)."""
    from scipy.spatial import ConvexHull

    extra = dict(handle=True, straws=not lying) if kind == "cup" else {}
    s = shapes.solid(kind, 0.0, 0.0, 0.0, lying=lying, **extra)
    pts = np.concatenate([q.samples(0.003) @ s.X[:3, :3].T + s.X[:3, 3] for q in s.prims])
    pts = pts[pts[:, 2] <= top]
    h = pts[ConvexHull(pts[:, :2]).vertices, :2]
    body = shapes.solid(kind, 0.0, 0.0, 0.0, lying=lying)
    top_z = max(float((q.samples(0.003) @ body.X[:3, :3].T + body.X[:3, 3])[:, 2].max()) for q in body.prims)
    return float(np.linalg.norm(h[:, None] - h[None], axis=2).max()), top_z


def rank(x: np.ndarray, frac: float, axis: int = 0) -> np.ndarray:
    """The `frac` quantile of `x` along `axis` by nearest rank (np.partition: no sort)."""
    k = int(round(frac * (x.shape[axis] - 1)))
    return np.take(np.partition(x, k, axis=axis), k, axis=axis)


def extent(xy: np.ndarray) -> float:
    """The larger extent of the points `xy` (N, 2) along their principal axes, between their
    2nd and 98th percentiles (by nearest rank)."""
    if len(xy) < 3:
        return 0.0
    c = xy - xy.mean(axis=0)
    # the principal axes of the 2 x 2 scatter in closed form (no BLAS call: its threads cost
    # more than this tiny product)
    sxx, syy, sxy = float(np.dot(c[:, 0], c[:, 0])), float(np.dot(c[:, 1], c[:, 1])), float(np.dot(c[:, 0], c[:, 1]))
    a = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    e0, e1 = np.cos(a), np.sin(a)
    q = np.stack([c[:, 0] * e0 + c[:, 1] * e1, c[:, 1] * e0 - c[:, 0] * e1], axis=1)
    return float((rank(q, 0.98) - rank(q, 0.02)).max())


def limit(kind: str, top: float) -> float:
    """The widest a segment of `kind` whose points reach `top` above the table may be and
    still be one object (m). A cup is wider lying than standing, but a lying cup is lower:
    a cup segment reaching above a lying cup's top is a standing cup's. Unknown kinds: a cup's."""
    kind = kind if kind in ("cup", "block", "duck", "tower") else "cup"
    width, _ = kind_width(kind)
    if kind == "cup":
        lying_width, lying_top = kind_width(kind, lying=True)
        if top <= lying_top + SLACK / 2:
            width = max(width, lying_width)
    return width + SLACK


def segment_kind(codes: np.ndarray) -> str:
    """The kind the pixels' colour codes (scene.perception.shape.kind_codes) vote for."""
    from scene.perception.shape import kind_of, votes_of

    return kind_of(votes_of(codes), len(codes))


def fits_one(xy: np.ndarray, kind: str, top: float) -> bool:
    """Whether points `xy` (N, 2) on the table reaching `top` above it can be one object of
    `kind`: no wider than `limit`, and no higher than a toy of that kind (a cup's straws
    reach the top of perception's band, so a cup has no height limit here)."""
    if kind in ("block", "duck", "tower") and top > kind_width(kind)[1] + SLACK:
        return False
    return extent(xy) <= limit(kind, top)


def split_oversized(labels: np.ndarray, n: int, X, Y, Z, z, height, codes: np.ndarray, params,
                    min_px: int) -> tuple[np.ndarray, int]:
    """(labels, n) with every segment wider than one object of its kind split (module
    docstring). `labels` (h, w) 0..n over the crop, X, Y, Z the world coordinates, `z` the depth (inf off the candidates), `height` above the table,
    `codes` the colour kinds (scene.perception.shape.kind_codes) of every STRIDE-th pixel of
    every STRIDE-th row (the others 0).
    A split segment keeps its label for its largest part; new labels follow n."""
    if n == 0:
        return labels, n
    out = labels
    nxt = n
    slices = kernels.find_objects(labels, n)
    for j, sl in enumerate(slices):
        if sl is None:
            continue
        # (the slice from an even row and column: `codes` holds every STRIDE-th pixel's)
        sl = tuple(slice(q.start - q.start % STRIDE, q.stop) for q in sl)
        m = labels[sl] == j + 1
        ys, xs = np.nonzero(m[::STRIDE, ::STRIDE])
        ys, xs = ys * STRIDE, xs * STRIDE
        if len(ys) < 10:
            continue
        xy = np.stack([X[sl][ys, xs], Y[sl][ys, xs]], axis=1).astype(np.float64)
        kind = segment_kind(codes[sl][ys, xs])
        top = float(rank(height[sl][ys, xs], 0.98))
        wide = extent(xy)
        if wide <= limit(kind, top):
            # a standing cup's segment wider than a cup's body: the rest is its handle, or the
            # band of a cup beside it (gen-0-071); a handle never reaches the table
            if kind == "cup" and wide > BODY_WIDTH + SLACK and top > kind_width("cup", lying=True)[1] + SLACK / 2:
                owner = _cup_axes(m, X[sl], Y[sl], height[sl], min_px,
                                  lambda o: _all_fit(o, X[sl], Y[sl], height[sl], codes[sl])
                                  and _on_table(o, height[sl], params.part_min_lift))
                if owner is not None:
                    parts = np.bincount(owner[m])
                    order = np.argsort(-parts, kind="stable")
                    new, nxt = _numbered(order[parts[order] > 0], len(parts), j + 1, nxt)
                    out = _written(out, labels, sl, m, new[owner[m]])
            continue
        owner = _tighter(m, X[sl], Y[sl], Z[sl], z[sl], height[sl], kind, params, min_px)
        if owner is None or not _all_fit(owner, X[sl], Y[sl], height[sl], codes[sl]):
            accept = lambda o: _all_fit(o, X[sl], Y[sl], height[sl], codes[sl])     # noqa: E731
            owner = _footprint_clusters(m, X[sl], Y[sl], min_px, accept)
            if owner is None and kind == "cup":
                owner = _cup_axes(m, X[sl], Y[sl], height[sl], min_px, accept)
            if owner is None:
                continue                # not touching objects: something no known kind is, left whole
        parts = np.bincount(owner[m])
        order = np.argsort(-parts, kind="stable")
        new, nxt = _numbered(order[parts[order] > 0], len(parts), j + 1, nxt)
        out = _written(out, labels, sl, m, new[owner[m]])
    return out, nxt


def _on_table(owner: np.ndarray, height: np.ndarray, lift: float) -> bool:
    """Whether every part of `owner` (part numbers, 0 none) but the largest reaches the table:
    its 2nd-percentile height (nearest rank) is below `lift` (no cup's handle does)."""
    sizes = np.bincount(owner.reshape(-1))
    sizes[0] = 0
    for q in np.flatnonzero(sizes):
        if q != int(np.argmax(sizes)) and rank(height[owner == q], 0.02) >= lift:
            return False
    return True


def _numbered(order, size: int, label: int, nxt: int, rest: int = 0) -> tuple[np.ndarray, int]:
    """(a label for each part number 0..size-1, the last label used): the parts in `order`
    get `label` for the first (the largest) and nxt + 1, nxt + 2, ... for the others; the
    part numbers not in it get `rest`."""
    new = np.full(size, rest, np.int32)
    new[order[0]] = label
    for k, g in enumerate(order[1:], 1):
        new[g] = nxt + k
    return new, nxt + len(order) - 1


def _written(out: np.ndarray, labels: np.ndarray, sl, m: np.ndarray, values: np.ndarray) -> np.ndarray:
    """`out` (a copy of `labels` made the first time) with the pixels `m` of slice `sl` set to `values`."""
    if out is labels:
        out = labels.copy()
    sub = out[sl]
    sub[m] = values
    return out


def _tighter(m, X, Y, Z, z, height, kind, params, min_px) -> np.ndarray | None:
    """The segment `m`'s parts (an image of part numbers, 0 off `m`) when clustering its
    pixels with a tighter link distance cuts it into two or more parts of `min_px` or more
    (the small pieces go to the nearest part; touching parts joined again while they fit one
    object), or None."""
    import cv2
    import scipy.ndimage as ndi

    for f in TIGHTER:
        grid = kernels.cluster_grid(m, X, Y, Z, np.where(m, z, np.float32(np.inf)),
                                    np.float32(params.cluster_rel * f), np.float32(params.cluster_abs * f))
        count, lab = cv2.connectedComponents(grid, connectivity=4, ltype=cv2.CV_32S)
        lab = lab[::2, ::2]
        sizes = np.bincount(lab.reshape(-1), minlength=count)
        sizes[0] = 0
        big = np.flatnonzero(sizes >= min_px)
        if len(big) >= 2:
            break
    else:
        return None
    keep = np.isin(lab, big)
    _, (iy, ix) = ndi.distance_transform_edt(~keep, return_indices=True)
    owner = np.where(m, lab[iy, ix], 0)
    groups = _regroup(owner, [int(b) for b in big], m, xy_of=lambda mask: _xy(mask, X, Y),
                      top_of=lambda mask: _top(mask, height), kind=kind)
    if len(groups) < 2:
        return None
    lut = np.zeros(count, np.int32)
    for k, g in enumerate(groups, 1):
        lut[g] = k
    return np.where(m, lut[owner], 0)


def _footprint_clusters(m, X, Y, min_px, accept, iterations: int = 12) -> np.ndarray | None:
    """The segment `m`'s parts when the footprint of its points falls into k = 2 or 3 groups
    around k centres (Lloyd's k-means on the table plane, started from the points farthest
    apart): two cups side by side, or a cup and the band of the one behind it that
    tightening does not cut apart. Every pixel goes to its nearest centre; a piece of a part
    cut off from the part's largest piece and smaller than `min_px` goes to the nearest other
    part. The first k whose parts have `min_px` pixels or more each and that `accept`s, or None."""
    import scipy.ndimage as ndi

    ys, xs = np.nonzero(m)
    pts = np.stack([X[ys, xs], Y[ys, xs]], axis=1).astype(np.float64)
    sub = pts[::STRIDE * STRIDE] if len(pts) > 4000 else pts
    for k in (2, 3):
        # deterministic start: the point farthest from the mean, then each next the farthest
        # from the centres chosen so far
        c = [sub[np.argmax(((sub - sub.mean(axis=0)) ** 2).sum(axis=1))]]
        for _ in range(k - 1):
            d = np.min([((sub - q) ** 2).sum(axis=1) for q in c], axis=0)
            c.append(sub[np.argmax(d)])
        c = np.array(c)
        for _ in range(iterations):
            a = np.argmin(((sub[:, None, :] - c[None]) ** 2).sum(axis=2), axis=1)
            c = np.array([sub[a == i].mean(axis=0) if np.any(a == i) else c[i] for i in range(k)])
        a = np.argmin(((pts[:, None, :] - c[None]) ** 2).sum(axis=2), axis=1)
        owner = np.zeros(m.shape, np.int32)
        owner[ys, xs] = a + 1
        # a part's pieces apart from its largest piece: the small ones to the nearest other part
        for i in range(1, k + 1):
            lab, cnt = ndi.label(owner == i)
            if cnt > 1:
                sizes = np.bincount(lab.reshape(-1))
                sizes[0] = 0
                main = int(np.argmax(sizes))
                stray = (lab > 0) & (lab != main) & (sizes[lab] < min_px)
                if stray.any():
                    others = (owner > 0) & (owner != i)
                    if others.any():
                        _, (iy, ix) = ndi.distance_transform_edt(~others, return_indices=True)
                        owner[stray] = owner[iy[stray], ix[stray]]
        sizes = np.bincount(owner[m], minlength=k + 1)[1:]
        if (sizes >= min_px).all() and accept(owner):
            return owner
    return None


AXIS_BIN = 0.004          # m: the grid of the cups' axis votes on the table
AXIS_TOL = 0.006          # m: a wall point this near its cup's wall (its radius at its height) is that cup's
AXIS_INSIDE = 0.1         # no more than this fraction of the wall points inside one of the cups found
AXIS_ABOVE = 0.2          # no more than this fraction of the points above a cup's top (straws)
AXIS_POINTS = 1500        # at most about this many of a segment's points vote
AXIS_MAX = 8              # at most this many cups in one segment
AXIS_APART = 2 * shapes.CUP_RADIUS - AXIS_TOL  # m: two upright cups' axes are at least a rim's diameter apart (less the tolerance)
WALL_TOP = 0.088          # m: points below this are a cup's wall (above: its flat top, 9.5 cm, and straws)


def _cup_axes(m, X, Y, height, min_px, accept) -> np.ndarray | None:
    """The segment `m`'s parts when its points fall on two or more upright cups (a row of
    cups seen from a low camera, each touching the next at its rim, that no tighter link
    distance cuts and no two or three footprint groups fit). A point of a cup's wall lies at
    the frustum's radius at its height from the cup's axis (scene/shapes.py: 3.3 cm at the
    foot, 4 cm at the rim), a point of its flat top (9.5 cm) within the rim's radius: each
    point votes for the axes on that circle around it, or in that disc (a Hough transform on
    the table plane, `AXIS_BIN` grid). The axis with most votes is taken, the points it
    explains (within `AXIS_TOL` of its wall, or of its top) are removed, and so on while an
    axis explains `min_px` pixels' worth of points, no two axes nearer than `AXIS_APART`.
    Every pixel goes to the axis it is nearest to be on. No row of cups (None): more than
    `AXIS_ABOVE` of the points above a cup's top (something taller than a cup), an axis's flat
    top not at a cup's height, more than `AXIS_INSIDE` of the wall points inside one of the
    cups found (a flat top lower than a cup's), or a part that does not fit one object
    (`accept`)."""
    import scipy.ndimage as ndi

    from scene.shapes import CUP_BOTTOM_RADIUS, CUP_HEIGHT, CUP_RADIUS

    def radius(hh):
        return CUP_BOTTOM_RADIUS + (CUP_RADIUS - CUP_BOTTOM_RADIUS) * np.clip(hh / CUP_HEIGHT, 0.0, 1.0)

    def off_cup(p, hh, axes):
        """(N, k) how far each point is from being on the cup of each axis (m)."""
        dist = np.linalg.norm(p[:, None, :] - axes[None], axis=2)
        top = (hh >= WALL_TOP)[:, None]
        return np.where(top, np.maximum(dist - CUP_RADIUS, 0.0), np.abs(dist - radius(hh)[:, None]))

    sub = m.copy()
    sub[1::STRIDE] = False
    sub[:, 1::STRIDE] = False
    ys, xs = np.nonzero(sub)
    hh = height[ys, xs].astype(np.float64)
    keep = hh < CUP_HEIGHT + AXIS_TOL              # (a straw's points above the top: no vote)
    if np.count_nonzero(~keep) > AXIS_ABOVE * len(keep):
        return None                     # (more than straws rise above a cup's top: something taller)
    hh = hh[keep]
    pts = np.stack([X[ys, xs], Y[ys, xs]], axis=1).astype(np.float64)[keep]
    step = max(1, -(-len(pts) // AXIS_POINTS))      # (at most about AXIS_POINTS points vote)
    pts, hh = pts[::step], hh[::step]
    need = min_px / (STRIDE * STRIDE * step)
    if len(pts) < 2 * need:
        return None
    lo = pts.min(axis=0) - CUP_RADIUS - AXIS_BIN
    nb = np.ceil((pts.max(axis=0) + CUP_RADIUS + AXIS_BIN - lo) / AXIS_BIN).astype(int)

    def circle(k):
        a = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)
        return np.stack([np.cos(a), np.sin(a)], axis=1)

    ring = circle(48)                   # (a 4 cm circle's votes about 5 mm apart: the 3 x 3 filter joins them)
    disc = np.concatenate([np.zeros((1, 2))] + [f * CUP_RADIUS * circle(k) for f, k in
                                                ((0.25, 6), (0.5, 12), (0.75, 18), (1.0, 24))])
    wall = hh < WALL_TOP
    votes = []
    for which, offs in ((wall, radius(hh[wall])[:, None, None] * ring[None]),
                        (~wall, np.broadcast_to(disc[None], (int(np.count_nonzero(~wall)),) + disc.shape))):
        idx = np.flatnonzero(which)
        q = pts[idx][:, None, :] + offs
        cell = (np.floor((q[..., 0] - lo[0]) / AXIS_BIN).astype(np.int64) * nb[1]
                + np.floor((q[..., 1] - lo[1]) / AXIS_BIN).astype(np.int64))
        votes.append(np.unique(idx[:, None] * (nb[0] * nb[1]) + cell))          # one vote per point and bin
    votes = np.concatenate(votes)
    voter, cell = votes // (nb[0] * nb[1]), votes % (nb[0] * nb[1])
    gx, gy = np.meshgrid(lo[0] + (np.arange(nb[0]) + 0.5) * AXIS_BIN, lo[1] + (np.arange(nb[1]) + 0.5) * AXIS_BIN,
                         indexing="ij")
    left = np.ones(len(pts), bool)
    axes = []
    while len(axes) < AXIS_MAX:
        acc = np.bincount(cell[left[voter]], minlength=nb[0] * nb[1]).reshape(nb).astype(np.float64)
        acc = ndi.uniform_filter(acc, 3, mode="constant")
        for c in axes:                  # two upright cups' rims do not overlap: axes 8 cm apart
            acc[np.hypot(gx - c[0], gy - c[1]) < AXIS_APART] = 0.0
        b = int(np.argmax(acc))
        c = lo + (np.array([b // nb[1], b % nb[1]]) + 0.5) * AXIS_BIN
        near = left & (off_cup(pts, hh, c[None])[:, 0] < AXIS_TOL)
        if np.count_nonzero(near) < need:
            break
        top = near & (hh >= WALL_TOP)
        if np.count_nonzero(top) >= need and abs(float(np.median(hh[top])) - CUP_HEIGHT) > AXIS_TOL / 2:
            return None                 # (a flat top, but not at a cup's height: no cup's)
        axes.append(c)
        left &= ~near
    if len(axes) < 2:
        return None
    axes = np.array(axes)
    # a point seen inside a cup's solid is none of these cups' (a flat top lower than a cup's)
    inside = np.linalg.norm(pts[wall][:, None, :] - axes[None], axis=2) < radius(hh[wall])[:, None] - AXIS_TOL
    if np.count_nonzero(inside.any(axis=1)) > AXIS_INSIDE * max(1, np.count_nonzero(wall)):
        return None
    ys, xs = np.nonzero(m)
    p = np.stack([X[ys, xs], Y[ys, xs]], axis=1).astype(np.float64)
    off = off_cup(p, height[ys, xs].astype(np.float64), axes)
    off += 1e-3 * np.linalg.norm(p[:, None, :] - axes[None], axis=2)      # (ties: the nearest axis)
    owner = np.zeros(m.shape, np.int32)
    owner[ys, xs] = np.argmin(off, axis=1) + 1
    sizes = np.bincount(owner[m], minlength=len(axes) + 1)[1:]
    if (sizes >= min_px).all() and accept(owner):
        return owner
    return None


def _all_fit(owner: np.ndarray, X, Y, height, codes) -> bool:
    """Whether every part of `owner` fits one object of its kind."""
    return all(_fits(owner == k, X, Y, height, codes) for k in np.unique(owner[owner > 0]))


def _fits(mask: np.ndarray, X, Y, height, codes) -> bool:
    ys, xs = np.nonzero(mask[::STRIDE, ::STRIDE])
    ys, xs = ys * STRIDE, xs * STRIDE
    return fits_one(np.stack([X[ys, xs], Y[ys, xs]], axis=1).astype(np.float64), segment_kind(codes[ys, xs]),
                    _top(mask, height))


def _xy(mask: np.ndarray, X, Y) -> np.ndarray:
    ys, xs = np.nonzero(mask[::STRIDE, ::STRIDE])
    ys, xs = ys * STRIDE, xs * STRIDE
    return np.stack([X[ys, xs], Y[ys, xs]], axis=1).astype(np.float64)


def _top(mask: np.ndarray, height) -> float:
    h = height[mask]
    return float(rank(h, 0.98)) if len(h) else 0.0


def _regroup(owner: np.ndarray, parts: list[int], m: np.ndarray, xy_of, top_of, kind: str) -> list[list[int]]:
    """The parts of a tightened segment joined again as long as the union still fits one
    object: the two parts that share the longest border first. Returns groups of part labels."""
    import cv2

    groups = [[p] for p in parts]

    def border(a: list[int], b: list[int]) -> int:
        ma = np.isin(owner, a).astype(np.uint8)
        mb = np.isin(owner, b)
        return int(np.count_nonzero(cv2.dilate(ma, np.ones((3, 3), np.uint8)).astype(bool) & mb))

    while len(groups) > 1:
        best = None
        for i in range(len(groups)):
            for k in range(i + 1, len(groups)):
                b = border(groups[i], groups[k])
                if b and (best is None or b > best[0]):
                    union = np.isin(owner, groups[i] + groups[k]) & m
                    if fits_one(xy_of(union), kind, top_of(union)):
                        best = (b, i, k)
        if best is None:
            break
        _, i, k = best
        groups[i] = groups[i] + groups[k]
        del groups[k]
    return groups


class Footprints:
    """Each segment's footprint points, top and colour votes (every `STRIDE`-th pixel), to ask
    whether a union of segments still fits one object (`fits`)."""

    tight = None

    def __init__(self, labels: np.ndarray, n: int, X, Y, height, codes: np.ndarray, tight=None):
        from scene.perception.shape import votes_of

        # the segments (n,) bool made of pieces under the size cut (perceive._toy_pieces): a
        # union with one must fit its kind's own width, with no slack for the sensor (as a
        # sliver given to a segment, perceive._attach_small: two blocks side by side, one seen
        # as a sliver, stay apart)
        self.tight = tight

        sub = labels[::STRIDE, ::STRIDE]
        ys, xs = np.nonzero(sub)
        lab = sub[ys, xs]
        ys, xs = ys * STRIDE, xs * STRIDE
        order = np.argsort(lab, kind="stable")
        lab, ys, xs = lab[order], ys[order], xs[order]
        cuts = np.searchsorted(lab, np.arange(1, n + 2))
        # (every image gathered once, in the segments' order; each segment's a slice of it)
        xs_, ys_, hs, cs = X[ys, xs], Y[ys, xs], height[ys, xs], codes[ys, xs]
        self.xy, self.top, self.low, self.votes, self.count = [], [], [], [], []
        for k in range(n):
            a, b = cuts[k], cuts[k + 1]
            self.xy.append(np.stack([xs_[a:b], ys_[a:b]], axis=1).astype(np.float64))
            self.top.append(float(rank(hs[a:b], 0.98)) if b > a else 0.0)
            self.low.append(float(rank(hs[a:b], 0.02)) if b > a else 0.0)
            self.votes.append(votes_of(cs[a:b]))
            self.count.append(int(b - a))

    def kind(self, members) -> str:
        """The kind the members' pixels vote for together (shape.classify's rule)."""
        from scene.perception.shape import kind_of

        votes: dict[str, int] = {}
        for k in members:
            for key, v in self.votes[k].items():
                votes[key] = votes.get(key, 0) + v
        return kind_of(votes, sum(self.count[k] for k in members))

    def member_kind(self, k: int) -> str:
        """Segment k's own kind: its colour's (`kind`), but "unknown" for a toy's colour on a
        segment whose lowest point is above that toy's top: no part of the toy is up there
        (a red straw's top end seen apart from its cup is no block)."""
        kind = self.kind([k])
        if kind in ("block", "duck", "tower") and self.low[k] > kind_width(kind)[1] + SLACK:
            return "unknown"
        return kind

    def fits(self, members) -> bool:
        """Whether the members together can be one object: of one kind each (unknown aside,
        `member_kind`), and no wider than that kind (`fits_one`)."""
        if len({self.member_kind(k) for k in members} - {"unknown"}) > 1:
            return False
        xy = np.concatenate([self.xy[k] for k in members])
        kind, top = self.kind(members), max(self.top[k] for k in members)
        if not fits_one(xy, kind, top):
            return False
        tight = self.tight is not None and bool(self.tight[list(members)].any())
        return not tight or extent(xy) <= limit(kind, top) - SLACK


def fragment_groups(tou: np.ndarray, feet: Footprints) -> list[list[int]]:
    """Pieces of one object that a nearer object cuts in two (a cup behind a straw, a toy
    behind a narrower one): two segments of one kind that the same nearer occluder occludes
    (TOU > 0 on both, `tou[i, a]`: occluder a on i; the columns past the segments' own are
    nearer things that are no segment) are joined when their union still fits one object of
    that kind. Pairs are tried nearest first (by their footprints' mean points). Returns the
    groups (each sorted, in order of their smallest member)."""
    from scene.perception.occlusion import Groups

    n = len(feet.xy)
    groups = Groups(n)
    kinds = [feet.member_kind(k) for k in range(n)]
    means = [xy.mean(axis=0) if len(xy) else np.zeros(2) for xy in feet.xy]
    pairs = set()
    for a in range(tou.shape[1]):
        cut = np.flatnonzero(tou[:, a] > 0)
        for x in range(len(cut)):
            for y in range(x + 1, len(cut)):
                i, k = int(cut[x]), int(cut[y])
                # of one kind, or one of them of no kind's colour (a cup's piece in shadow):
                # the union's colour then decides the kind it must fit
                if kinds[i] == kinds[k] != "unknown" or (kinds[i] == "unknown") != (kinds[k] == "unknown"):
                    pairs.add((i, k))
    for i, k in sorted(pairs, key=lambda p: (float(np.linalg.norm(means[p[0]] - means[p[1]])), p)):
        groups.join(i, k, feet.fits)
    return groups.groups()


def part_groups(groups: list[list[int]], stats, centroids: np.ndarray, parts: np.ndarray, distance_max: float,
                can_join) -> list[list[int]]:
    """`groups` (occlusion.merge_groups') with each segment marked in `parts` (it cannot be a
    whole object: perceive's `_parts`, a mug's handle or a straw's top seen apart) joined to
    the segment it shares the longest border with, in front of it or behind, whose centroid is
    closer than `distance_max` and with which `can_join` holds; when it does not hold with the
    longest border's segment (a handle also borders the toy seen through its loop) the next
    longest is tried, and after the bordering ones the others within `distance_max`, nearest
    centroid first (a straw's top seen apart, all around it pixels of no segment). Returns the
    groups, each sorted, in order of their smallest member."""
    from scene.perception.occlusion import Groups

    n = len(stats.tot)
    out = Groups(n)
    for g in groups:
        for k in g[1:]:
            out.join(g[0], k)
    for i in np.flatnonzero(parts):
        row = (stats.touch[i] + stats.touch[:, i]).astype(np.int64)
        dist = np.linalg.norm(centroids - centroids[i], axis=1)
        row[dist >= distance_max] = 0
        row[i] = 0
        bordering = [int(a) for a in np.argsort(-row, kind="stable") if row[a] > 0]
        # then the segments it does not border, nearest first: a straw's top end seen apart
        # above its cup's rim, with no pixel of the cup beside it (gen-1-121, gen-1-124)
        near = [int(a) for a in np.argsort(dist, kind="stable") if a != i and row[a] <= 0 and dist[a] < distance_max]
        for a in bordering + near:
            if out.find(a) == out.find(int(i)) or out.join(int(i), a, can_join):
                break
    return out.groups()


def bridged_groups(groups: list[list[int]], labels: np.ndarray, feet: Footprints, bridge, reach_px: int,
                   stats, z: np.ndarray, margin: float) -> list[list[int]]:
    """`groups` with the pieces of a toy behind a nearer object, in that object's projector
    shadow, joined: such a toy has depth only in places and is seen as two segments (a tower's
    top over a cup's rim, a piece of its foot beside the cup) with pixels of no segment and
    no depth between the foot and the cup, which only the colour camera sees as the toy's.
    So the foot does not touch the cup, and the rule for pieces behind one occluder
    (`fragment_groups`) does not join them. Here each toy segment is extended by the pixels of
    `bridge()` ((H, W) bool: in no segment, of a toy's colour, not proven table by the depth)
    connected to it, no farther than `reach_px`; two segments of one toy kind
    (`feet.member_kind`) that both lie behind one segment (it occludes one, `stats.tou[i, a] >
    0`, or one's extension touches it and its median depth (`z`) is `margin` less) are joined,
    nearest first, when their union still fits one object of that kind (`feet.fits`). Toy
    colour alone between two segments joins nothing: a block's front and top faces seen at a
    grazing angle are two segments that one completion carries (shape.py's `same_as`), and
    the grasp aims at the face that carries it. Segments that touch each other are left to
    the other rules. `bridge` is called only when two segments that do not touch share a toy
    kind and fit one object."""
    import cv2

    from scene.perception.occlusion import Groups

    n = len(feet.xy)
    kinds = [feet.member_kind(k) for k in range(n)]
    toy = [k for k in range(n) if kinds[k] in shapes.TOY_SHAPES]
    # (only pairs whose union fits one object can be joined: most frames have none)
    fitting = [(i, k) for x, i in enumerate(toy) for k in toy[x + 1:] if kinds[i] == kinds[k]
               and stats.touch[i, k] == 0 and stats.touch[k, i] == 0 and feet.fits([i, k])]
    toy = sorted({m for p in fitting for m in p})
    if not toy:
        return groups
    out = Groups(n)
    for g in groups:
        for k in g[1:]:
            out.join(g[0], k)
    is_toy = np.zeros(n + 1, bool)
    is_toy[np.asarray(toy) + 1] = True
    seg = is_toy[labels]
    # (the pixels no farther than reach_px from a toy segment: one distance transform)
    near = cv2.distanceTransform((~seg).astype(np.uint8), cv2.DIST_L2, 3) <= reach_px
    ext = seg | (near & bridge())
    count, comp = cv2.connectedComponents(ext.astype(np.uint8), connectivity=8)
    # each toy segment's components (its pixels' (label, component) pairs, in one pass)
    pair = np.unique(labels[seg].astype(np.int64) * count + comp[seg])
    where = {k: set() for k in toy}
    for lab_c in pair:
        where[int(lab_c // count) - 1].add(int(lab_c % count))
    # the segments each component's pixels in no segment touch (8-neighbours: the greatest and
    # the least component label around every pixel, as two components never touch)
    free = np.where(ext & (labels == 0), comp, 0).astype(np.uint16)
    ring = np.ones((3, 3), np.uint8)
    hi = cv2.dilate(free, ring)
    lo = np.iinfo(np.uint16).max - cv2.dilate(np.where(free > 0, np.iinfo(np.uint16).max - free, 0).astype(np.uint16), ring)
    other = (labels > 0) & ~seg
    touched: dict[int, set] = {}
    for c_img in (hi, lo):
        hit = other & (c_img > 0) & (c_img < np.iinfo(np.uint16).max)
        for lab_c in np.unique(c_img[hit].astype(np.int64) * (n + 1) + labels[hit]):
            touched.setdefault(int(lab_c // (n + 1)), set()).add(int(lab_c % (n + 1)) - 1)
    z = np.asarray(z, np.float32)
    depth = kernels.object_depths(np.asarray(labels, np.int32), n, z, z)[1]   # each segment's median depth (compiled)
    behind = {}
    for k in toy:
        ahead = {a for c in where[k] for a in touched.get(c, ()) if depth[a] < depth[k] - margin}
        behind[k] = ahead | set(np.flatnonzero(stats.tou[k, :n] > 0).tolist())
    means = [xy.mean(axis=0) if len(xy) else np.zeros(2) for xy in feet.xy]
    pairs = [(i, k) for i, k in fitting if behind[i] & behind[k]]
    for i, k in sorted(pairs, key=lambda p: (float(np.linalg.norm(means[p[0]] - means[p[1]])), p)):
        out.join(i, k, feet.fits)
    return out.groups()


BLOB_RADIUS = 0.008      # m: a colour blob at least this thick (a toy's face; a straw's 3.5 mm radius is not)


def split_by_colour(labels: np.ndarray, n: int, codes: np.ndarray, rgb: np.ndarray, z: np.ndarray, fx: float,
                    min_px: int) -> tuple[np.ndarray, int]:
    """(labels, n) with every segment that holds two kinds' colours split between them: a toy
    (yellow duck, red block, purple tower) pressed against a cup (white and grey) at one depth
    is one segment to the clustering, but no object has both colours. Each kind's pixels
    (scene.perception.shape.kind_codes of `rgb`; `codes` holds them for every STRIDE-th pixel
    of every STRIDE-th row, which tells the segments worth looking at) that form a blob of at least `min_px` pixels and at
    least `BLOB_RADIUS` thick at its depth (`z`, the camera's focal length `fx` in pixels: a
    red straw's thin line is no blob and stays its cup's) seed one segment per kind; every pixel goes to
    the nearest seed, and a seed left with fewer than `min_px` pixels to the largest. New
    labels follow n."""
    import cv2
    import scipy.ndimage as ndi

    from scene.perception.shape import KINDS, kind_codes

    if n == 0:
        return labels, n
    out = labels
    nxt = n
    # fewer than two kinds with a blob's worth of pixels among the sampled ones: nothing to split
    sub = labels[::STRIDE, ::STRIDE]
    nk = len(KINDS) + 1                 # (the (label, code) pairs counted: np.add.at's counts, by bincount)
    counts = np.bincount(sub.reshape(-1).astype(np.int64) * nk + codes[::STRIDE, ::STRIDE].reshape(-1),
                         minlength=(n + 1) * nk).reshape(n + 1, nk)
    worth = np.count_nonzero(counts[1:, 1:] * STRIDE * STRIDE >= min_px, axis=1) >= 2
    for j, sl in enumerate(kernels.find_objects(labels, n)):
        if sl is None or not worth[j]:
            continue
        m = labels[sl] == j + 1
        if np.count_nonzero(m) < 2 * min_px:
            continue
        cs = np.zeros(m.shape, np.int8)
        cs[m] = kind_codes(rgb[sl][m])
        zs = z[sl]
        seeds = np.zeros(m.shape, np.int32)
        nseed = 0
        for kind in ("duck", "block", "tower", "cup"):
            img = (cs == 1 + KINDS.index(kind)).astype(np.uint8)
            if np.count_nonzero(img) < min_px:
                continue
            count, comp = cv2.connectedComponents(img, connectivity=8)
            dist = cv2.distanceTransform(img, cv2.DIST_L2, 5)
            blob = np.zeros(m.shape, bool)
            for c in range(1, count):
                cm = comp == c
                if np.count_nonzero(cm) < min_px:
                    continue
                zc = zs[cm]
                zc = zc[np.isfinite(zc)]
                if len(zc) and float(dist[cm].max()) * float(np.median(zc)) / fx >= BLOB_RADIUS:
                    blob |= cm
            if blob.any():                  # one seed per kind: all its blobs
                nseed += 1
                seeds[blob] = nseed
        if nseed < 2:
            continue
        _, (iy, ix) = ndi.distance_transform_edt(seeds == 0, return_indices=True)
        owner = np.where(m, seeds[iy, ix], 0)
        sizes = np.bincount(owner[m], minlength=nseed + 1)
        keep = sorted((b for b in range(1, nseed + 1) if sizes[b] >= min_px), key=lambda b: -sizes[b])
        if len(keep) < 2:
            continue
        # (a seed too small to stand alone: the largest's)
        new, nxt = _numbered(np.asarray(keep), nseed + 1, j + 1, nxt, rest=j + 1)
        out = _written(out, labels, sl, m, new[owner[m]])
    return out, nxt
