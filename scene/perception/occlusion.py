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


def occlusion_stats(labels: np.ndarray, n: int, depth: np.ndarray, margin: float = 0.005) -> OcclusionStats:
    """Measure TOT and TOU for the n objects of `labels` (vectorised over the 8 offsets)."""
    labels = np.asarray(labels)
    h, w = labels.shape
    padded = np.zeros((h + 2, w + 2), dtype=np.int64)
    padded[1:-1, 1:-1] = labels
    lab = padded[1:-1, 1:-1]
    inside = lab > 0
    same = np.zeros((h, w), dtype=np.uint8)
    flat_idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
    pix_list, own_list, nbr_list = [], [], []
    for dy, dx in OFFSETS:
        nb = padded[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx]
        same += (nb == lab) & inside
        touching = inside & (nb > 0) & (nb != lab)
        if touching.any():
            pix_list.append(flat_idx[touching])
            own_list.append(lab[touching])
            nbr_list.append(nb[touching])
    tot = np.bincount(lab[inside & (same < 8)], minlength=n + 1)[1:n + 1].astype(np.int64)
    touch = np.zeros((n, n), dtype=np.int64)
    nearer = np.zeros((n, n), dtype=bool)
    if pix_list:
        pix = np.concatenate(pix_list)
        own = np.concatenate(own_list)
        nbr = np.concatenate(nbr_list)
        # one entry per (pixel, neighbouring object): a pixel counts once per occluder
        key = np.unique(pix * (n + 1) + nbr)
        upix = key // (n + 1)
        unbr = key % (n + 1)
        uown = labels.reshape(-1)[upix]
        np.add.at(touch, (uown - 1, unbr - 1), 1)
        z = np.asarray(depth, dtype=np.float64).reshape(-1)[upix]
        order = np.lexsort((z, unbr, uown))  # group by (own, nbr), depth ascending inside
        uown, unbr, z = uown[order], unbr[order], z[order]
        pair = (uown - 1) * n + (unbr - 1)
        starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
        ends = np.r_[starts[1:], len(pair)]
        med = np.empty((n, n))
        med.fill(np.nan)
        for s, e in zip(starts, ends):
            vals = z[s:e]
            vals = vals[np.isfinite(vals)]
            if len(vals):
                med[uown[s] - 1, unbr[s] - 1] = np.median(vals)
        with np.errstate(invalid="ignore"):
            nearer = med.T < med - margin  # nearer[i, a]: a's edge pixels in front of i's
        nearer &= touch > 0
    tou = np.where(nearer, touch, 0)
    return OcclusionStats(tot=tot, touch=touch, nearer=nearer, tou=tou)


def merge_groups(stats: OcclusionStats, centroids: np.ndarray, ratio_min: float, distance_max: float) -> list[list[int]]:
    """The paper's merge rule: segments i and a become one object when the occlusion ratio
    of i by a alone is above `ratio_min` and their centroids are closer than `distance_max`.
    Returns the groups (union-find), each sorted, in order of their smallest member."""
    n = len(stats.tot)
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i, a in zip(*np.nonzero(stats.tou > 0)):
        if occlusion_ratio(stats.tot[i], stats.tou[i, a]) > ratio_min and \
                np.linalg.norm(centroids[i] - centroids[a]) < distance_max:
            ri, ra = find(int(i)), find(int(a))
            if ri != ra:
                parent[max(ri, ra)] = min(ri, ra)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return [sorted(g) for _, g in sorted(groups.items())]
