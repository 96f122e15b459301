"""TOT, TOU and who occludes whom, computed from a label image (model.md, "Objects and occlusion").

All functions take a label image `labels` (H, W) int with 0 = no object and 1..n = the
objects, so that the same code measures perception's segments and the ground-truth masks
of the label image (the benchmark compares the two). The occlusion ratio itself is the
planning core's one formula, `planning.model.occlusion_ratio`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the 8-neighbourhood, as (dy, dx)
OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def occlusion_ratio(tot: int, tou: int) -> float:
    """The planning core's formula (imported there, never copied here)."""
    from planning.model import occlusion_ratio as ratio

    return float(ratio(int(tot), int(tou)))


@dataclass
class OcclusionStats:
    """For n objects (indices 0..n-1 stand for labels 1..n):

    - `tot[i]`: pixels of i with fewer than 8 of their 8 neighbours in i (outside the image
      counts as not in i);
    - `touch[i, a]`: pixels of i with at least one 8-neighbour in a;
    - `nearer[i, a]`: a is nearer the camera than i along their shared edge (the median depth
      of a's touching pixels is at least `margin` less than that of i's);
    - `tou[i, a] = touch[i, a] if nearer[i, a] else 0`: TOU of occluder a on i.
    """

    tot: np.ndarray
    touch: np.ndarray
    nearer: np.ndarray
    tou: np.ndarray

    def occluders(self, i: int) -> dict[int, int]:
        return {int(a): int(self.tou[i, a]) for a in np.flatnonzero(self.tou[i] > 0)}

    def ratio(self, i: int) -> float:
        return occlusion_ratio(int(self.tot[i]), int(self.tou[i].sum()))

    def ratios(self) -> np.ndarray:
        """(n,) float64: `ratio(i)` of every object at once (the same formula, elementwise)."""
        from planning.model import occlusion_ratio as ratio

        return np.asarray(ratio(self.tot, self.tou.sum(axis=1)), dtype=np.float64).reshape(-1)


def occlusion_stats(labels: np.ndarray, n: int, depth: np.ndarray, margin: float = 0.005,
                    inward_px: int = 0, inward_margin: float = 0.01) -> OcclusionStats:
    """Measure TOT and TOU for the n objects of `labels`.

    With `inward_px` > 0 (a sensor's frame), a touching pair that the edge's depths leave
    undecided (neither side `margin` nearer: the sensor mixes the two depths along the edge)
    is decided `inward_px` pixels into each object, away from the other, where the depths are
    each object's own: a is nearer when its median there is `inward_margin` less than i's.

    A pixel has fewer than 8 of its 8 neighbours in its own object exactly when the minimum or
    the maximum label of its 3x3 neighbourhood (outside the image: 0) differs from its own, so
    the edge comes from one 3x3 erosion and one dilation (OpenCV); the touching counts then look
    at the 8 neighbours of the edge pixels only. Integer labels with float32 depths (perception's)
    are measured in one compiled pass (kernels.occlusion_pairs, the same tables)."""
    labels = np.asarray(labels)
    if labels.ndim == 2 and labels.dtype.kind in "iu" and labels.dtype != np.int32 and labels.size \
            and 0 <= labels.min() and labels.max() < 2 ** 31:
        labels = labels.astype(np.int32)            # (the same labels)
    if labels.ndim == 2 and labels.dtype == np.int32 and isinstance(depth, np.ndarray) \
            and depth.dtype == np.float32 and depth.shape == labels.shape:
        import cv2

        from scene.perception import kernels

        # the edge as below (OpenCV's erosion and dilation), the rest compiled
        top = max(n, int(labels.max()) if labels.size else 0)
        lab = labels.astype(np.uint8 if top < 256 else np.uint16 if top < 65536 else np.float32)
        kernel = np.ones((3, 3), np.uint8)
        lo = cv2.erode(lab, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        hi = cv2.dilate(lab, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        edge = np.flatnonzero((lab > 0) & ((lo != lab) | (hi != lab)))
        tot, touch, med, inner = kernels.occlusion_pairs(labels, edge, int(n), depth, int(max(inward_px, 0)))
        with np.errstate(invalid="ignore"):
            nearer = med.T < med - margin
            if inward_px > 0:
                undecided = ~nearer & ~nearer.T
                nearer |= undecided & (inner.T < inner - inward_margin)
        nearer &= touch > 0
        return OcclusionStats(tot=tot, touch=touch, nearer=nearer, tou=np.where(nearer, touch, 0))
    return occlusion_stats_numpy(labels, n, depth, margin, inward_px, inward_margin)


def occlusion_stats_numpy(labels: np.ndarray, n: int, depth: np.ndarray, margin: float = 0.005,
                          inward_px: int = 0, inward_margin: float = 0.01) -> OcclusionStats:
    """`occlusion_stats` in NumPy and OpenCV (any label and depth types; the compiled pass's reference)."""
    import cv2

    labels = np.asarray(labels)
    # the smallest type OpenCV's erosion takes that holds every label (float32: exact below 2^24)
    top = max(n, int(labels.max()) if labels.size else 0)
    lab = labels.astype(np.uint8 if top < 256 else np.uint16 if top < 65536 else np.float32)
    h, w = lab.shape
    kernel = np.ones((3, 3), np.uint8)
    lo = cv2.erode(lab, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    hi = cv2.dilate(lab, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    edge = (lab > 0) & ((lo != lab) | (hi != lab))
    ey, ex = np.divmod(np.flatnonzero(edge), w)     # (row-major, as np.nonzero; faster)
    own = np.asarray(labels)[ey, ex].astype(np.int64)
    tot = np.bincount(own, minlength=n + 1)[1:n + 1].astype(np.int64)
    touch = np.zeros((n, n), dtype=np.int64)
    nearer = np.zeros((n, n), dtype=bool)
    if len(ey):
        padded = np.zeros((h + 2, w + 2), dtype=np.int32)
        padded[1:-1, 1:-1] = labels
        flat, pw = padded.reshape(-1), w + 2                # the 8 neighbours by flat index
        at = (ey + 1) * pw + (ex + 1)
        nbrs = np.stack([flat.take(at + (dy * pw + dx)) for dy, dx in OFFSETS], axis=1)  # (E, 8)
        k = np.arange(len(ey), dtype=np.int64)
        other = (nbrs > 0) & (nbrs != own[:, None])
        # one entry per (edge pixel, neighbouring object): a pixel counts once per occluder
        if inward_px > 0:
            kk, oo = np.nonzero(other)              # (row-major: each pixel's offsets in order)
            key, first = np.unique(kk * (n + 1) + nbrs[kk, oo], return_index=True)
        else:
            key = np.unique((k[:, None] * (n + 1) + nbrs)[other])
        upix = key // (n + 1)
        unbr = key % (n + 1)
        uown = own[upix]
        np.add.at(touch, (uown - 1, unbr - 1), 1)
        zimg = np.asarray(depth, dtype=np.float64)
        z_edge = z = zimg[ey[upix], ex[upix]]
        if inward_px > 0:
            # the depth `inward_px` pixels into the object, away from the neighbour it touches
            # (the edge pixels themselves hold the sensor's mixed depths)
            off = np.asarray(OFFSETS)[oo[first]]
            yi = ey[upix] - inward_px * off[:, 0]
            xi = ex[upix] - inward_px * off[:, 1]
            inside = (yi >= 0) & (yi < h) & (xi >= 0) & (xi < w)
            yi, xi = np.where(inside, yi, 0), np.where(inside, xi, 0)
            inside &= labels[yi, xi] == uown
            zi = zimg[yi, xi]
            z = np.where(inside & np.isfinite(zi), zi, z)
        med = _pair_medians(uown, unbr, z_edge, n)
        with np.errstate(invalid="ignore"):
            nearer = med.T < med - margin  # nearer[i, a]: a's edge pixels in front of i's
            if inward_px > 0:
                inner = _pair_medians(uown, unbr, z, n)
                undecided = ~nearer & ~nearer.T
                nearer |= undecided & (inner.T < inner - inward_margin)
        nearer &= touch > 0
    tou = np.where(nearer, touch, 0)
    return OcclusionStats(tot=tot, touch=touch, nearer=nearer, tou=tou)


def _pair_medians(uown, unbr, z, n):
    """(n, n): the median of the finite depths z of each (own, neighbour) group (NaN: none)."""
    order = np.lexsort((z, unbr, uown))  # group by (own, nbr), depth ascending inside
    uown, unbr, z = uown[order], unbr[order], z[order]
    pair = (uown - 1) * n + (unbr - 1)
    starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]]) if len(pair) else np.zeros(0, int)
    # each group is sorted by depth with its non-finite depths (inf) last: the median of
    # its finite ones is its middle element, or the mean of the middle two (as np.median)
    group = np.cumsum(np.r_[False, pair[1:] != pair[:-1]]) if len(pair) else np.zeros(0, int)
    nfin = np.bincount(group, weights=np.isfinite(z), minlength=len(starts)).astype(np.int64)
    med = np.full((n, n), np.nan)
    has = nfin > 0
    s, c = starts[has], nfin[has]
    hi = z[s + c // 2]
    lo = z[s + np.maximum(c // 2 - 1, 0)]
    med[uown[s] - 1, unbr[s] - 1] = np.where(c % 2 == 1, hi, (lo + hi) / 2)
    return med


def bridge_gaps(labels: np.ndarray, depth: np.ndarray, passable: np.ndarray,
                radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(labels, depth) with every unlabelled `passable` pixel at most `radius` steps (to a
    4-neighbour) from an object given that object's label and the depth of the pixel it grew
    from (the first of up, down, left, right). A depth sensor leaves a pixel or two between an
    occluder and what it hides without a segment: the shadow's and the silhouette's holes,
    mixed depths at the edge that join neither side. Those pixels are neither object, so the
    hidden object's edge would not touch its occluder there and its TOU would come out short.
    `passable` excludes what the camera sees as table: an object beside another with the
    table visible between stays apart."""
    steps = int(radius)
    if steps <= 0 or not (labels == 0).any():
        return labels, depth
    if labels.dtype == np.int32 and depth.dtype == np.float32 and passable.dtype == bool \
            and labels.ndim == 2 and labels.shape == depth.shape == passable.shape:
        from scene.perception import kernels

        out, z = labels, depth
        for _ in range(steps):                      # (compiled: the same steps)
            out, z = kernels.grow_once(out, z, passable)
        return out, z
    out = labels.copy()
    z = depth.copy()
    for _ in range(steps):
        grown = out.copy()
        gz = z.copy()
        free = (grown == 0) & passable
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            # the neighbour (y + dy, x + dx) of every pixel (y, x), 0 beyond the image
            nb = np.zeros_like(out)
            nz = np.zeros_like(z)
            ys = slice(max(dy, 0), out.shape[0] + min(dy, 0))
            yd = slice(max(-dy, 0), out.shape[0] + min(-dy, 0))
            xs = slice(max(dx, 0), out.shape[1] + min(dx, 0))
            xd = slice(max(-dx, 0), out.shape[1] + min(-dx, 0))
            nb[yd, xd] = out[ys, xs]
            nz[yd, xd] = z[ys, xs]
            take = free & (nb > 0)
            grown[take] = nb[take]
            gz[take] = nz[take]
            free &= ~take
        out, z = grown, gz
    return out, z


def smooth_outlines(labels: np.ndarray, rounds: int = 2) -> np.ndarray:
    """`labels` with every pixel given the label that holds the majority of its 3x3
    neighbourhood, `rounds` times (a 3x3 median of the labels, kept only where it is the
    neighbourhood's least or greatest label, which is the majority wherever two labels meet;
    where three meet the pixel keeps its own). The sensor's lateral noise makes an edge
    ragged by a pixel or so (spurs and notches, one-pixel holes and gaps) and every notch adds
    pixels to the 8-neighbour boundary that TOT counts, and takes some from the TOU along an
    occluder; the outline of what the camera sees is smooth (the clean render's is), so TOT
    and TOU are measured on the outlines smoothed (a sensor's frame only). Labels up to 65535."""
    import cv2

    if rounds <= 0 or labels.size == 0:
        return labels
    lab = labels.astype(np.uint8 if int(labels.max()) < 256 else np.uint16)
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(rounds):
        med = cv2.medianBlur(lab, 3)
        lo = cv2.erode(lab, kernel)
        hi = cv2.dilate(lab, kernel)
        lab = np.where((med == lo) | (med == hi), med, lab)
    return lab.astype(labels.dtype)


def own_pieces(labels: np.ndarray, n: int, z: np.ndarray, free: np.ndarray, free_depth: np.ndarray,
               max_gap: float) -> tuple[np.ndarray, np.ndarray]:
    """(labels, z) with each 8-connected piece of `free` (what the camera sees above the table
    in no segment) given to the segment it touches whose depth along their shared edge is
    nearest to the piece's (the median over the touching 8-neighbour pairs of |piece's depth -
    segment's depth|), when that median is under `max_gap`; its pixels keep their own depth
    (`free_depth`). A straw's part that the size cut dropped is no pixel of its cup's segment
    (its foot inside the cup is no 3-D neighbour of the rim), nor are the mixed depths along an
    edge that join neither side, yet they hide what is behind them: without them the object
    behind lost that TOU. A piece touching no segment, or only segments much farther or
    nearer than it (something else: the arm), is left out. `z` holds the segments' depths."""
    import scipy.ndimage as ndi

    if n == 0:
        return labels, z
    h, w = labels.shape
    # a piece is one surface: a pixel with a 4-neighbour of the pieces more than `max_gap`
    # farther or nearer lies on a depth step between two things (a near pixel's edge against
    # the background seen past it) and belongs to no piece
    free = free.copy()
    fz = np.where(free, free_depth, np.float32(np.nan))
    with np.errstate(invalid="ignore"):
        step = np.zeros((h, w), bool)
        jump = np.abs(fz[:, 1:] - fz[:, :-1]) > max_gap
        step[:, 1:] |= jump
        step[:, :-1] |= jump
        jump = np.abs(fz[1:] - fz[:-1]) > max_gap
        step[1:] |= jump
        step[:-1] |= jump
    free &= ~step
    idx = np.flatnonzero(free)                      # (the pieces are thin: a few thousand pixels)
    if not len(idx):
        return labels, z
    comp, m = ndi.label(free)                       # 4-connected (single-threaded: OpenCV's spins threads)
    m += 1
    piece = comp.reshape(-1)[idx]
    py, px = np.divmod(idx, w)
    # their 8 neighbours by flat index in a padded label image
    padded = np.zeros((h + 2, w + 2), np.int32)
    padded[1:-1, 1:-1] = labels
    pw = w + 2
    at = (py + 1) * pw + (px + 1)
    nb = np.stack([padded.reshape(-1).take(at + (dy * pw + dx)) for dy, dx in OFFSETS], axis=1)   # (P, 8)
    pi, oi = np.nonzero(nb > 0)
    if not len(pi):
        return labels, z
    off = np.asarray(OFFSETS)[oi]
    there = (py[pi] + off[:, 0]) * w + (px[pi] + off[:, 1])
    dz = np.abs(free_depth.reshape(-1)[idx[pi]].astype(np.float64) - z.reshape(-1)[there])
    dz = np.where(np.isfinite(dz), dz, np.inf)
    med = _pair_medians(piece[pi].astype(np.int64), nb[pi, oi].astype(np.int64), dz, max(m - 1, n))
    med = med[:m - 1, :n]                           # (piece, segment)
    med = np.where(np.isfinite(med), med, np.inf)
    best = np.argmin(med, axis=1)
    gap = med[np.arange(m - 1), best]
    owner = np.zeros(m, labels.dtype)
    owner[1:] = np.where(gap < max_gap, best + 1, 0)
    to = owner[piece]
    give = to > 0
    if not give.any():
        return labels, z
    out = labels.copy()
    out.reshape(-1)[idx[give]] = to[give]
    zo = z.copy()
    zo.reshape(-1)[idx[give]] = free_depth.reshape(-1)[idx[give]]
    return out, zo


def overhang(labels: np.ndarray, links: np.ndarray, above: np.ndarray) -> np.ndarray:
    """`labels` with the pixels `above` the height band (a straw's top end rising over the
    object behind its cup) that are linked (`links`: the connected components of the
    clustering run over the segments' pixels and those above) to exactly one segment given
    that segment's label. An object's part above the band is no pixel of its segment (the
    band keeps the arm and a lifted object out), but it hides what lies behind it all the
    same. A component linked to two segments or none (the arm) is left out."""
    grow = above & (labels == 0)
    if not grow.any():
        return labels
    top = int(links.max()) + 1
    reaches = np.zeros(top, bool)                   # the components that hold a pixel above the band
    reaches[links[grow]] = True
    seg = (labels > 0) & reaches[links]
    span = int(labels.max()) + 1
    key = np.unique(links[seg].astype(np.int64) * span + labels[seg])   # (component, segment) pairs
    comp, lab = key // span, key % span
    count = np.bincount(comp, minlength=top)
    owner = np.zeros(top, labels.dtype)
    one = count[comp] == 1
    owner[comp[one]] = lab[one]
    out = labels.copy()
    out[grow] = owner[links[grow]]
    return out


class Groups:
    """Union-find over n segments, the one home of how perception's rules join segments:
    `join(i, k, can_join)` joins the groups of i and k when `can_join` (given the members of
    both) holds, the smaller root kept; `groups()` lists them, each sorted, in order of their
    smallest member."""

    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, x: int) -> int:
        parent = self.parent
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def join(self, i: int, k: int, can_join=None) -> bool:
        ri, rk = self.find(i), self.find(k)
        if ri == rk:
            return False
        if can_join is not None and not can_join([m for m in range(len(self.parent)) if self.find(m) in (ri, rk)]):
            return False
        self.parent[max(ri, rk)] = min(ri, rk)
        return True

    def groups(self) -> list[list[int]]:
        out: dict[int, list[int]] = {}
        for m in range(len(self.parent)):
            out.setdefault(self.find(m), []).append(m)
        return [sorted(g) for _, g in sorted(out.items())]


def merge_groups(stats: OcclusionStats, centroids: np.ndarray, ratio_min: float, distance_max: float,
                 parts: np.ndarray | None = None, can_join=None, close_m: float = 0.0) -> list[list[int]]:
    """The paper's merge rule: segments i and a become one object when the occlusion ratio
    of i by a alone is above `ratio_min` and their centroids are closer than `distance_max`.
    A segment marked in `parts` (it cannot be a whole object: perceive's `_parts`) joins the
    segment it shares the longest border with (in front of it or behind) when their centroids
    are that close too.
    `can_join(members)`, when given, must hold for the union of two groups' members before
    they are joined (perception: the union still fits one object, scene.perception.oversize).
    Returns the groups (union-find), each sorted, in order of their smallest member."""
    groups = Groups(len(stats.tot))

    for i, a in zip(*np.nonzero(stats.tou > 0)):
        if occlusion_ratio(stats.tot[i], stats.tou[i, a]) > ratio_min and \
                np.linalg.norm(centroids[i] - centroids[a]) < distance_max:
            groups.join(int(i), int(a), can_join)
    if close_m > 0:
        # touching segments whose centroids are closer (x, y) than two objects' can be
        for i, a in zip(*np.nonzero(np.triu(stats.touch + stats.touch.T, 1) > 0)):
            if np.linalg.norm(centroids[i][:2] - centroids[a][:2]) < close_m:
                groups.join(int(i), int(a), can_join)
    if parts is not None:
        for i in np.flatnonzero(parts):
            # the segment it shares the longest border with, in front of it or behind (a
            # handle seen beside its mug's body occludes it or is occluded by it)
            row = (stats.touch[i] + stats.touch[:, i]).astype(np.int64)
            near = np.linalg.norm(centroids - centroids[i], axis=1) < distance_max
            row[~near] = 0
            row[i] = 0
            if row.max() > 0:
                groups.join(int(i), int(np.argmax(row)), can_join)
    return groups.groups()
