"""Depth clean-up before the point cloud: fill the structured-light sensor's holes, smooth its noise.

A Kinect-like sensor loses depth in bands beside depth edges: its projector, `baseline` to the
right of the IR camera along the image rows, cannot light the background just left of a near
object (the "shadow"), and it gets no return from surfaces seen at grazing angles. Both holes
lie along image rows. `fill_holes` looks at every run of missing pixels of a row, at most
`fill_max_px` long (scaled with the image width), with depth at both ends (z_l left, z_r
right):
- ends on one surface (within `fill_same_rel`): the line between them (a small hole), except
  the pixels the colour camera sees as table (nearer the table's colour than either end's: two
  objects side by side at one depth with the table between), which get the table plane's depth
  or stay empty;
- the left end farther (z_l > z_r): the projector's shadow of the near surface on the right.
  If the left surface continued behind the near one, the shadow on it would be
  f b (1/z_r - 1/z_l) pixels wide. A run no longer than that (+ 2 px for ragged edges) is
  that shadow and is filled with the left end's depth; a longer run must hide something
  farther (the table between two objects) and stays empty, so two objects are not joined
  across it. With the table known (`TableView`: its plane and its colour), the colour
  camera - which sees into the IR shadow - decides instead, pixel by pixel: a pixel whose
  colour (CIE Lab, lightness down-weighted as shading moves it most) is nearer the table's
  than the left end's, and is not dirt-green, is table and gets the table plane's depth
  along its ray; any other pixel belongs to the object on the left and gets its depth. When
  the left end is the table itself, a pixel within `fill_chroma` of the table's colour is
  table; any other is a part of an object the shadow hides: it takes the depth of the
  nearest pixel above or below it that has depth, is not table and matches its colour
  (within 2 `fill_chroma`), or stays empty. So does an object's pixel past a table pixel of
  the run (the left object ended there), and its depth must also lie in the near surface's
  shadow: a pixel j px left of it (depth z_r) is shadowed only from f b / (f b / z_r - j)
  away (`slack_px` slack). So a shadow over a strip of table between two objects does not
  join them, and a shadow over the back object's edge does not cut it short;
- the left end nearer: the grazing silhouette of the left surface, up to 3 px filled with its
  depth - or the right end's shadow on what lies between them: with the table known, a pixel
  the colour camera sees as table (as for a shadow with an object on its left) gets the table
  plane's depth where that is farther than the right end, or stays empty.
Longer runs (nothing behind: the floor, the sky) stay empty. The colour image is complete
(the colour camera sees the background), so a filled pixel keeps its colour for the dirt count.

`smooth` is a 5x5 median on the filled depth: it removes most of the axial noise (the table's
points must lie within a few millimetres of its plane) and the ragged edges that lateral
noise makes, while keeping depth edges sharp. It runs only when the frame is noisy:
`noise_level` estimates the depth noise from second differences along the rows (on a level
table, with the camera not rolled, depth is constant along a row), so an exact frame is left
exactly as it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.perception import kernels
from scene.perception.dirt import green_pixels, lab
from scene.perception.dirt import pixels as _pixels


@dataclass
class TableView:
    """What the hole filling knows of the table: its plane, the camera's rays (world frame,
    scaled per unit depth) and position, and its median chroma (a*, b*) or None."""

    plane: object
    rays: tuple
    t_C: np.ndarray
    chroma: np.ndarray | None

    def depth_along(self, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Camera depth at which the rays of pixels (r, c) meet the table plane (inf if never)."""
        n = np.asarray(self.plane.normal, np.float64)
        num = -(float(n @ self.t_C) + self.plane.offset)
        # compiled: d = n . ray in float64, z = num / d where d < 0 and z > 0, else inf
        return kernels.depth_along(*self.rays, np.asarray(r, np.int64), np.asarray(c, np.int64), n[0], n[1], n[2], num)


def fill_holes(depth: np.ndarray, valid: np.ndarray, max_run: int, same_rel: float, fb: float,
               rgb: np.ndarray | None = None, params=None, table: TableView | None = None,
               slack_px: float = 2.0, silhouette_px: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(filled depth, filled mask): `depth` (H, W) float32 with `valid` (H, W) bool; `fb` is the
    focal length (px) times the projector's baseline (m); `rgb`, `params` (PerceptionParams:
    `fill_chroma`, the dirt colours) and `table` let the colour image decide shadow pixels."""
    h, w = depth.shape
    filled = np.zeros((h, w), bool)
    if max_run <= 0 or not valid.any():
        return depth, filled
    # runs of missing pixels along the rows, at most max_run long, with depth at both ends
    row, c0, c1 = kernels.missing_runs(valid, int(max_run))
    n = c1 - c0 + 1
    if len(row) == 0:
        return depth, filled
    lc, rc = c0 - 1, c1 + 1
    zl, zr = depth[row, lc], depth[row, rc]
    same = np.abs(zl - zr) <= np.float32(same_rel) * np.minimum(zl, zr)
    shadow = ~same & (zl > zr)
    silhouette = ~same & (zl < zr) & (n <= silhouette_px)
    colour = table is not None and table.chroma is not None and rgb is not None and params is not None
    if not colour:   # no table colour: fill only runs as long as a shadow on the left surface would be
        shadow &= n <= np.float32(fb) * (1 / zr - 1 / zl) + np.float32(slack_px)
    runs = np.flatnonzero(same | shadow | silhouette)
    if len(runs) == 0:
        return depth, filled
    # expand the runs to their pixels
    k = np.repeat(runs, n[runs])
    offs = np.arange(len(k)) - np.repeat(np.cumsum(n[runs]) - n[runs], n[runs])
    r, c = row[k], c0[k] + offs
    t = (c - lc[k] + 0).astype(np.float32) / (rc[k] - lc[k]).astype(np.float32)
    fill = np.where(same[k], zl[k] + (zr[k] - zl[k]) * t, zl[k])
    ok = np.ones(len(k), bool)
    ends: list[np.ndarray] = []          # each run's left end's colour (`_end_colour`), once

    def end_colour() -> np.ndarray:
        if not ends:
            ends.append(_end_colour(rgb, row[runs], lc[runs]))
        return ends[0]

    if colour:
        rgb_k = _pixels(rgb, r, c)                          # the run pixels' colours, and in Lab: once
        lab_k = lab(rgb_k)
        sp = np.flatnonzero(shadow[k])
        if len(sp):
            ks = k[sp]
            zt = table.depth_along(r[sp], c[sp])
            zt_left_run = table.depth_along(row[runs], lc[runs])
            left_is_table_run = np.abs(zl[runs] - zt_left_run) <= np.float32(same_rel) * zt_left_run
            pos = np.searchsorted(runs, ks)                 # index of each pixel's run in `runs`
            left_is_table = left_is_table_run[pos]
            rgb_sp = rgb_k[sp]
            px = lab_k[sp]                                  # each shadow pixel's colour, once
            end = end_colour()[pos]                         # each run's left end's, once per run
            is_table = _table_like(rgb_sp, px, end, left_is_table, table.chroma, params)
            # beside a table end, the table's colour within `fill_chroma` alone would take a
            # dark scene's shaded grey cup for a dark table (gen-0-093: the strip of a cup
            # behind another, all in the near cup's shadow, was filled as table and its edge
            # against the near cup lost): the pixel is an object's when a pixel above or below
            # it with depth, far enough to lie in the near surface's shadow, is much nearer its
            # colour than the table is (`fill_object_colour`), and takes that pixel's depth
            cand_obj, cand_z = _object_nearer_in_colour(
                depth, valid, is_table & left_is_table, sp, r, c, k, rc, zr, px, rgb, table, params,
                same_rel, fb, slack_px)
            is_table &= ~cand_obj
            use_table = is_table & np.isfinite(zt) & (zt > zr[ks])
            fill[sp] = np.where(use_table, zt, zl[ks])
            fill[sp[cand_obj]] = cand_z[cand_obj]
            # past a table pixel the left end's surface has ended: an object's pixels farther
            # right are another object the shadow hides, found as beside a table end (gen-0-156)
            seen = np.cumsum(use_table)
            first = np.r_[0, np.flatnonzero(ks[1:] != ks[:-1]) + 1]      # each run's first pixel
            before = np.repeat(seen[first] - use_table[first], np.diff(np.r_[first, len(ks)]))
            past_table = seen - before - use_table > 0
            ok[sp] = use_table | (~left_is_table & ~past_table) | cand_obj
        # a hole between two surfaces at one depth is one surface's small hole, unless the
        # colour camera sees the table in it (two objects side by side, the table between):
        # those pixels get the table's depth, or stay empty, and never join the two
        gp = np.flatnonzero(same[k])
        if len(gp):
            kg = k[gp]
            pos = np.searchsorted(runs, kg)
            rgb_gp = rgb_k[gp]
            gx = lab_k[gp]
            wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
            d_table = _distance(gx, np.asarray(table.chroma).reshape(1, 3), wgt)
            d_ends = np.minimum(_distance(gx, end_colour()[pos], wgt),
                                _distance(gx, _start_colour(rgb, row[runs], rc[runs])[pos], wgt))
            gap = (d_table < d_ends) & ~green_pixels(rgb_gp, params)
            if gap.any():
                zt = table.depth_along(r[gp][gap], c[gp][gap])
                far = np.isfinite(zt) & (zt > np.maximum(zl[kg][gap], zr[kg][gap]))
                fill[gp[gap]] = np.where(far, zt, fill[gp[gap]])
                ok[gp[gap]] = far
    if colour:
        # the left end nearer: the left surface's grazing silhouette, or the right end's
        # projector shadow on what lies farther between them (the table beside an object
        # right of a nearer one): the colour decides, as for a shadow with an object on its
        # left; table pixels get the table's depth where it is farther than the right end,
        # or stay empty, so the near object does not grow across the strip to touch the
        # right one (gen-0-058: a toy's TOU 41 px against 17)
        sl = np.flatnonzero(silhouette[k])
        if len(sl):
            ksl = k[sl]
            rgb_sl = rgb_k[sl]
            end = end_colour()[np.searchsorted(runs, ksl)]
            tab = _table_like(rgb_sl, lab_k[sl], end, np.zeros(len(sl), bool), table.chroma, params)
            if tab.any():
                st = sl[tab]
                zt = table.depth_along(r[st], c[st])
                far = np.isfinite(zt) & (zt > zr[k[st]])
                fill[st] = np.where(far, zt, fill[st])
                ok[st] = far
    out = depth.copy()
    out[r[ok], c[ok]] = fill[ok]
    filled[r[ok], c[ok]] = True
    if colour and len(sp) and not ok[sp].all():
        hidden = ~ok[sp]                                    # only shadow pixels can be left out
        # past a table pixel, the projector lights a pixel j px left of the near surface (depth
        # zr) unless it shows something at least fb / (fb / zr - j) away: a nearer depth above
        # or below is another surface, not this pixel's (gen-0-080)
        hs = sp[hidden]
        z_min = _shadow_z_min(rc[k[hs]], c[hs], zr[k[hs]], fb, slack_px)
        z_min = np.where(left_is_table[hidden], np.float32(0), z_min)
        _fill_hidden(out, valid | filled, filled, r[hs], c[hs], rgb, table, params, same_rel, px[hidden], z_min)
    return out, filled


def _end_colour(rgb: np.ndarray, lr: np.ndarray, lc: np.ndarray) -> np.ndarray:
    """The colour (Lab) of a run's left end: the mean of its last two pixels (lr, lc), (lr, lc - 1)."""
    both = lab(_pixels(rgb, np.concatenate([lr, lr]), np.concatenate([lc, np.maximum(lc - 1, 0)])))
    return 0.5 * (both[:len(lr)] + both[len(lr):])


def _start_colour(rgb: np.ndarray, rr: np.ndarray, rc: np.ndarray) -> np.ndarray:
    """The colour (Lab) of a run's right end: the mean of its first two pixels (rr, rc), (rr, rc + 1)."""
    both = lab(_pixels(rgb, np.concatenate([rr, rr]), np.concatenate([rc, np.minimum(rc + 1, rgb.shape[1] - 1)])))
    return 0.5 * (both[:len(rr)] + both[len(rr):])


def _fill_hidden(depth: np.ndarray, valid: np.ndarray, filled: np.ndarray, r: np.ndarray, c: np.ndarray,
                 rgb: np.ndarray, table: TableView, params, same_rel: float, px: np.ndarray | None = None,
                 z_min: np.ndarray | None = None) -> None:
    """Shadow pixels (r, c) of an object hidden in the shadow, with the table on their left:
    each takes the depth of the nearest pixel above or below it in its column that has depth,
    is not table and is nearest in colour (weighted Lab, within 2 `fill_chroma`). In place.
    `px`: the pixels' Lab colours when the caller has them; `z_min`: the least depth each
    may take (nearer would not be in the projector's shadow)."""
    if px is None:
        px = lab(_pixels(rgb, r, c))
    best_d, best_z = _hidden_candidates(depth, valid, r, c, rgb, table, params, same_rel, px, z_min)
    got = np.isfinite(best_d)
    depth[r[got], c[got]] = best_z[got]
    filled[r[got], c[got]] = True
    if not got.all():
        rest = ~got
        _fill_from_foot(depth, valid, filled, r[rest], c[rest], table, params, same_rel,
                        None if z_min is None else z_min[rest])


def _shadow_z_min(rc_px: np.ndarray, c: np.ndarray, zr: np.ndarray, fb: float, slack_px: float) -> np.ndarray:
    """The least depth a pixel in column `c` can have and still lie in the projector's shadow of
    the near surface whose first column is `rc_px`, at depth `zr`: a pixel j px left of it is
    shadowed only from fb / (fb / zr - j) away (j less `slack_px` of slack); inf when nothing is."""
    j = np.maximum((rc_px - c).astype(np.float32) - np.float32(slack_px), 0)
    inv = np.float32(1) / zr - j / np.float32(fb)
    return np.where(inv > 0, np.float32(1) / np.maximum(inv, np.float32(1e-6)), np.float32(np.inf))


def _object_nearer_in_colour(depth, valid, which, sp, r, c, k, rc, zr, px, rgb, table: TableView, params,
                             same_rel: float, fb: float, slack_px: float):
    """For the shadow pixels `sp` (indices into the run pixels r, c of runs k) selected by
    `which`: (is an object's, its depth), both over `sp`. An object's when the best pixel above
    or below (`_hidden_candidates`, no nearer than the shadow allows) is nearer the pixel's Lab
    colour `px` than `fill_object_colour` times the table's colour is. (On the generated
    scenes, of the pixels it gives an object 51-58 % are the object's at 0.5, a third at 1,
    where it also moved a lying cup's grasp by 2 mm: tests/test_grasp_drake.py.)"""
    obj = np.zeros(len(sp), bool)
    z = np.zeros(len(sp), np.float32)
    q = np.flatnonzero(which) if params.fill_object_colour > 0 else np.zeros(0, np.int64)
    if len(q) == 0:
        return obj, z
    hq = sp[q]
    z_min = _shadow_z_min(rc[k[hq]], c[hq], zr[k[hq]], fb, slack_px)
    best_d, best_z = _hidden_candidates(depth, valid, r[hq], c[hq], rgb, table, params, same_rel, px[q], z_min)
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
    d_table = _distance(px[q], np.asarray(table.chroma, np.float32).reshape(1, 3), wgt)
    hit = np.isfinite(best_d) & (best_d < np.float32(params.fill_object_colour) * d_table)
    obj[q[hit]] = True
    z[q[hit]] = best_z[hit]
    return obj, z


def _hidden_candidates(depth, valid, r, c, rgb, table: TableView, params, same_rel: float, px: np.ndarray,
                       z_min: np.ndarray | None):
    """(colour distance, depth) of the best pixel for each shadow pixel (r, c) of Lab colour
    `px`: the nearest pixel above or below it in its column that has depth, is not the table,
    lies at `z_min` or farther, and is nearest in colour within 2 `fill_chroma`; (inf, 0) when
    there is none."""
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
    best_d = np.full(len(r), np.inf, np.float32)
    best_z = np.zeros(len(r), np.float32)
    for cand, ok in nearest_valid_rows(valid, r, c, max(1, int(params.fill_max_px))):
        zc = depth[cand, c]
        zt = table.depth_along(cand, c)
        ok &= ~(np.abs(zc - zt) <= np.float32(same_rel) * zt)   # not the table
        if z_min is not None:
            ok &= zc >= z_min                                   # far enough to lie in the shadow
        d = _distance(lab(_pixels(rgb, cand, c)), px, wgt)
        better = ok & (d < best_d) & (d <= np.float32(2 * params.fill_chroma))
        best_d[better], best_z[better] = d[better], zc[better]
    return best_d, best_z


def _fill_from_foot(depth: np.ndarray, valid: np.ndarray, filled: np.ndarray, r: np.ndarray, c: np.ndarray,
                    table: TableView, params, same_rel: float, z_min: np.ndarray | None) -> None:
    """Shadow pixels (r, c) of an object hidden in the shadow that no pixel of its colour above
    or below has depth for (all of its face is in the shadow: a block behind a cup, beside it):
    every object stands on the table, so where the first pixel with depth below one in its
    column (at most `fill_max_px` rows down) is the table, the object's foot is there, and the
    pixel takes the depth of the point of its ray above that foot: as far from the camera,
    along the table, as the foot (a face standing upright). Kept only where that depth lies in
    the projector's shadow (`z_min`) and no higher above the table than `max_height`. In place."""
    below = nearest_valid_rows(valid, r, c, max(1, int(params.fill_max_px)))[1]
    rows, ok = below
    zf = depth[rows, c]
    zt = table.depth_along(rows, c)
    ok = ok & np.isfinite(zt) & (np.abs(zf - zt) <= np.float32(same_rel) * zt)
    if not ok.any():
        return
    r, c, rows, zf = r[ok], c[ok], rows[ok], zf[ok]
    n = np.asarray(table.plane.normal, np.float64)
    rx, ry, rz = table.rays

    def along_table(rr):                    # the rays' length per unit depth, along the table
        ray = np.stack([rx[rr, c], ry[rr, c], rz[rr, c]], axis=1).astype(np.float64)
        return np.linalg.norm(ray - np.outer(ray @ n, n), axis=1), ray

    foot, _ = along_table(rows)
    mine, ray = along_table(r)
    z = zf * foot / np.maximum(mine, 1e-9)
    height = (np.asarray(table.t_C, np.float64) + z[:, None] * ray) @ n + table.plane.offset
    keep = (height > 0) & (height <= params.max_height)
    if z_min is not None:
        keep &= z >= z_min[ok]
    depth[r[keep], c[keep]] = z[keep].astype(depth.dtype)
    filled[r[keep], c[keep]] = True


def nearest_valid_rows(valid: np.ndarray, r: np.ndarray, c: np.ndarray, reach: int):
    """For pixels (r, c) of `valid` (H, W) bool: [(rows, ok) above, (rows, ok) below], the
    nearest row of the same column, at most `reach` rows away and not the pixel's own, where
    `valid` holds (`ok` False: none; its row is then the pixel's neighbour, clipped). A
    compiled search, pixel by pixel (kernels.nearest_rows)."""
    r, c = np.asarray(r, np.int64), np.asarray(c, np.int64)
    above, ok_above, below, ok_below = kernels.nearest_rows(valid, r, c, int(reach))
    return [(above, ok_above), (below, ok_below)]


def _distance(px: np.ndarray, ref: np.ndarray, wgt: np.ndarray) -> np.ndarray:
    """np.linalg.norm((px - ref) * wgt, axis=1) (ref (N, 3) or one row (1, 3)): compiled when
    all are float32, as perception's colours are; NumPy otherwise."""
    if px.dtype == ref.dtype == wgt.dtype == np.float32:
        return kernels.weighted_distance(px, ref, wgt)
    return np.linalg.norm((px - ref) * wgt, axis=1)


def _table_like(rgb_px: np.ndarray, px: np.ndarray, end: np.ndarray, left_is_table: np.ndarray,
                table_lab: np.ndarray, params) -> np.ndarray:
    """Which shadow pixels show the table: not dirt-green, and in CIE Lab (lightness weighted
    by `dirt_lightness_weight`: shading moves it most) nearer the table's colour than the
    left end's colour `end` when that end is an object, or within `fill_chroma` of the
    table's colour when it is the table. `rgb_px` (N, 3) uint8 are the pixels' colours and
    `px` the same in Lab."""
    if len(px) == 0:
        return np.zeros(0, bool)
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)
    d_table = _distance(px, np.asarray(table_lab).reshape(1, 3), wgt)
    d_end = _distance(px, end, wgt)
    near_table = np.where(left_is_table, d_table <= np.float32(params.fill_chroma), d_table < d_end)
    if params.fill_table_saturation > 0:
        # beside a cup's white or grey, a colour far more saturated than the table's is a toy's,
        # never the table's: a red block's face is nearer the table's beige than a white cup's
        # is, by that distance (gen-1-179); beside a toy's own colour the distance decides
        near_table &= left_is_table | ~_vivid_beside_plain(px, end, table_lab, params)
    return near_table & ~green_pixels(rgb_px, params)


def _vivid_beside_plain(px: np.ndarray, end: np.ndarray, table_lab: np.ndarray, params) -> np.ndarray:
    """Which pixels (Lab, N x 3) are far more saturated than the table (by
    `fill_table_saturation` of chroma) while their run's left end `end` is not (a cup's white
    or grey): a toy's colour beside a cup, neither the table nor the cup's surface."""
    limit = np.float32(float(np.hypot(table_lab[1], table_lab[2])) + params.fill_table_saturation)
    return (np.hypot(px[:, 1], px[:, 2]) > limit) & (np.hypot(end[:, 1], end[:, 2]) <= limit)


def smooth(depth: np.ndarray, valid: np.ndarray, ksize: int = 5) -> np.ndarray:
    """Median of the valid depths around each valid pixel (invalid pixels stay invalid and do
    not pull the median: they count as far away, so an object's edge next to a hole keeps its
    depth and the hole does not grow)."""
    import cv2

    if ksize <= 1:
        return depth
    z = np.where(valid, depth, np.float32(1e4)).astype(np.float32, copy=False)
    m = cv2.medianBlur(z, ksize)
    # next to missing pixels the median is pulled far: keep the raw depth there
    raw = m > np.float32(1e3)                   # (NaN-free: m is a median of finite values)
    raw |= ~valid
    np.copyto(m, depth, where=raw)              # in place: np.where(valid & (m <= 1e3), m, depth)
    return m


def noise_level(depth: np.ndarray, valid: np.ndarray) -> float:
    """A robust estimate (m) of the depth noise: the median absolute second difference along
    the rows, over runs of three valid pixels on one surface, scaled to a standard deviation
    (for independent noise sigma the second difference has sd sqrt(6) sigma)."""
    # every 8th row is plenty; second differences of 0.02 m or more are depth edges, not noise
    total, d2 = kernels.second_differences(depth, valid, 8, np.float32(0.02))
    if total < 50 or len(d2) == 0:
        return 0.0
    d2.sort()                              # np.median's value from the sorted array (same bits)
    k = len(d2) // 2
    med = d2[k] if len(d2) % 2 else np.mean(d2[k - 1:k + 1])
    return float(1.4826 * med / np.sqrt(6.0))
