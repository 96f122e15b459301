"""Keeping touching objects apart: split a segment whose footprint on the table is two or more
object-sized blobs joined by a narrow neck.

Euclidean clustering joins two cups whose rims come closer than its threshold (about 8 mm),
and Kinect noise only makes that likelier. Seen from above, though, two touching cups are two
discs that meet at a point. So each segment's points are projected onto the table plane on a
grid of `split_grid` metres; the distance transform of that footprint is high at the middle
of each object and low at a neck. The cores - footprint cells at least `split_core` from the
footprint's edge (a cup's rim radius is 4 cm) - are found; when a segment has two or more
cores of at least `split_core_cells` cells, every footprint cell goes to its nearest core
and every pixel to its cell's core. One object gives one core: a cup is a disc, a lying cup a
9.5 x 8 cm rectangle, the toys are compact; a partly hidden object's footprint is smaller
and gives one core or none (a segment with fewer than two cores is left alone). Only pixels
with measured depth draw the footprint (filled holes are guesses); all are assigned.
"""

from __future__ import annotations

import numpy as np

from scene.perception import kernels


def table_coordinates(p_W, basis: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two (h, w) float64 images: every point's coordinates along the table plane's `basis`.
    `p_W` is (h, w, 3) or a tuple of the three (h, w) coordinate images; with `mask` (h, w)
    bool only the masked pixels are computed (the others are 0)."""
    xyz = tuple(p_W[..., k] for k in range(3)) if isinstance(p_W, np.ndarray) else tuple(p_W)
    if mask is None:
        x, y, z = (c.astype(np.float64) for c in xyz)
        return tuple(x * e[0] + y * e[1] + z * e[2] for e in basis)
    x, y, z = (c[mask].astype(np.float64) for c in xyz)
    out = []
    for e in basis:
        img = np.zeros(mask.shape)
        img[mask] = x * e[0] + y * e[1] + z * e[2]
        out.append(img)
    return tuple(out)


def split_touching(labels: np.ndarray, n: int, p_W, basis: np.ndarray, params,
                   measured: np.ndarray | None = None, uv: tuple | None = None,
                   slices: list | None = None, extents: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """(labels, n) with touching objects' segments split; `labels` (h, w) 0..n, `p_W` (h, w, 3)
    or the three coordinate images;
    `measured` (h, w) marks the pixels with measured depth: only they draw the footprint (a
    filled hole's depth is a guess: a shadow filled with its left end's depth is a flat
    curtain that would bridge two touching cups), while every pixel is assigned. `uv`:
    `table_coordinates(p_W, basis)` and `slices` `kernels.find_objects(labels, n)` when
    the caller has them, and `extents` (4, n) each label's minimum and maximum of U and of V
    (kernels.label_extents) to pass over the segments too small to split without gathering
    their pixels. A segment that is split keeps its label and the new ones follow n, so
    when nothing is split (the returned n is the given one) the labels and slices are unchanged."""
    import cv2
    import scipy.ndimage as ndi

    if n == 0:
        return labels, n
    g = float(params.split_grid)
    core_cells = max(1.0, params.split_core / g)
    U, V = uv if uv is not None else table_coordinates(p_W, basis, labels > 0)
    if slices is None:
        slices = kernels.find_objects(labels, n)
    out = labels.copy()
    nxt = n
    for j, sl in enumerate(slices):
        if sl is None:
            continue
        if extents is not None:     # the footprint's shape below from the extremes alone (same bits)
            du = int(np.floor((extents[1, j] - extents[0, j]) / g)) + 5
            dv = int(np.floor((extents[3, j] - extents[2, j]) / g)) + 5
            if max(du, dv) < 5 * core_cells:
                continue
        m = labels[sl] == j + 1
        u, v = U[sl][m], V[sl][m]                           # table-plane coordinates
        iu = np.floor((u - u.min()) / g).astype(np.int32) + 2   # a 2-cell empty margin
        iv = np.floor((v - v.min()) / g).astype(np.int32) + 2
        shape = (int(iu.max()) + 3, int(iv.max()) + 3)
        if max(shape) < 5 * core_cells:                     # too small to hold two objects
            continue
        ij = np.stack([iu, iv], axis=1)
        occ = np.zeros(shape, np.uint8)
        meas = slice(None) if measured is None else measured[sl][m]
        occ[ij[meas, 0], ij[meas, 1]] = 1
        occ = cv2.morphologyEx(occ, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        dist = cv2.distanceTransform(occ, cv2.DIST_L2, 5)
        count, cores = cv2.connectedComponents((dist >= core_cells).astype(np.uint8), connectivity=8)
        if count < 3:
            continue
        sizes = np.bincount(cores.reshape(-1), minlength=count)
        big = np.flatnonzero(sizes[1:] >= params.split_core_cells) + 1
        if len(big) < 2:
            continue
        keep = np.isin(cores, big)
        # every cell to its nearest core cell (Euclidean), then every pixel to its cell's core
        _, (ci, cj) = ndi.distance_transform_edt(~keep, return_indices=True)
        owner = cores[ci, cj]
        part = owner[ij[:, 0], ij[:, 1]]
        new = np.zeros(len(part), np.int32)
        for k, c in enumerate(big):
            new[part == c] = j + 1 if k == 0 else nxt + k
        nxt += len(big) - 1
        sub = out[sl]
        sub[m] = new
    return out, nxt
