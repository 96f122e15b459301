"""Dirt: green pixels by distance to colour prototypes in CIE Lab.

A pixel is green when, among all prototypes (dirt and clean), its nearest is a dirt
prototype and it lies within `dirt_max_distance` of it. Distance weights the lightness L*
by `dirt_lightness_weight`: shading and highlights move L* far more than a* and b*.
The decision is tabulated once per parameter set for every colour quantised to 6 bits per
channel (a 256 kB look-up table), so classifying a frame's pixels is one indexing.
"""

from __future__ import annotations

import cv2
import numpy as np

from scene.perception.params import PerceptionParams

_BITS = 6
GREEN_BITS = _BITS          # bits per channel of the look-up table's index
_LUT_CACHE: dict[tuple, np.ndarray] = {}


def pixels(rgb: np.ndarray, r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """rgb[r, c] (N, 3) of an (H, W, 3) image or a crop of one (rows and columns of a
    contiguous image): by flat index into the image's pixels, several times faster than
    NumPy's two-index gather on a 3-D array (the same pixels)."""
    r, c = np.asarray(r), np.asarray(c)
    s0, s1, s2 = rgb.strides if rgb.ndim == 3 else (0, 0, 0)
    k = rgb.shape[2] if rgb.ndim == 3 else 0
    if rgb.ndim != 3 or r.ndim != 1 or c.ndim != 1 or s2 != rgb.itemsize or s1 != k * s2 or s0 % s1 or s0 < s1 * rgb.shape[1] or not len(r):
        return rgb[r, c]
    row = s0 // s1                      # (pixels from one row's start to the next's)
    h, w = rgb.shape[:2]
    flat = np.lib.stride_tricks.as_strided(rgb, shape=((h - 1) * row + w, k), strides=(s1, s2), writeable=False)
    return np.take(flat, r * row + c, axis=0)


def lab_bytes(rgb_u8: np.ndarray) -> np.ndarray:
    """OpenCV's 8-bit CIE Lab (N, 3) uint8 of uint8 sRGB pixels (N, 3): L* 255/100, a* and b* + 128."""
    # (one image row of N pixels: OpenCV converts an image row by row, and N rows of one pixel
    # cost 5-7 times as much; the same bytes, checked on all 2^24 colours)
    return cv2.cvtColor(np.ascontiguousarray(rgb_u8, np.uint8).reshape(1, -1, 3), cv2.COLOR_RGB2LAB).reshape(-1, 3)


def lab_units(lab_u8: np.ndarray) -> np.ndarray:
    """`lab_bytes`' (N, 3) in real units, float32 (L* 0..100, a*, b* about -128..127)."""
    out = lab_u8.astype(np.float32)
    out[:, 0] *= 100.0 / 255.0
    out[:, 1:] -= 128.0
    return out


def lab(rgb_u8: np.ndarray) -> np.ndarray:
    """CIE Lab in real units (L* 0..100, a*, b* about -128..127) of uint8 sRGB pixels (N, 3)."""
    return lab_units(lab_bytes(rgb_u8))


def classify(rgb_u8: np.ndarray, params: PerceptionParams) -> np.ndarray:
    """Exact (unquantised) decision for (N, 3) uint8 colours: True = dirt."""
    px = lab(rgb_u8)
    wgt = np.array([params.dirt_lightness_weight, 1.0, 1.0], np.float32)

    def dist(protos):
        if len(protos) == 0:
            return np.full(len(px), np.inf, np.float32)
        d = (px[:, None, :] - lab(np.asarray(protos, np.uint8))[None, :, :]) * wgt
        return np.sqrt((d * d).sum(axis=2)).min(axis=1)

    d_dirt = dist(params.dirt_colours)
    return (d_dirt < dist(params.clean_colours)) & (d_dirt <= params.dirt_max_distance)


def _lut(params: PerceptionParams) -> np.ndarray:
    key = (params.dirt_colours, params.clean_colours, params.dirt_max_distance, params.dirt_lightness_weight)
    table = _LUT_CACHE.get(key)
    if table is None:
        q = np.arange(1 << _BITS, dtype=np.int32)
        centre = ((q << (8 - _BITS)) + (1 << (7 - _BITS))).astype(np.uint8)
        r, g, b = np.meshgrid(centre, centre, centre, indexing="ij")
        colours = np.stack([r, g, b], -1).reshape(-1, 3)
        table = classify(colours, params)
        if len(_LUT_CACHE) > 8:
            _LUT_CACHE.clear()
        _LUT_CACHE[key] = table
    return table


def green_table(params: PerceptionParams) -> np.ndarray:
    """The look-up table (2^18 bool, index (r << 12) | (g << 6) | b of the colour's top
    `GREEN_BITS` bits per channel): True where the colour is dirt."""
    return _lut(params)


def green_pixels(rgb_u8: np.ndarray, params: PerceptionParams) -> np.ndarray:
    """(...) bool for (..., 3) uint8 pixels (a list of pixels or an image): True where the
    colour is dirt."""
    q = (np.asarray(rgb_u8, np.uint8) >> (8 - _BITS)).astype(np.int32)
    return _lut(params)[(q[..., 0] << (2 * _BITS)) | (q[..., 1] << _BITS) | q[..., 2]]


def patch_counts(labels: np.ndarray, n: int, green: np.ndarray, measured: np.ndarray, depth: np.ndarray,
                 can_own: np.ndarray, params: PerceptionParams, ring_px: int) -> np.ndarray:
    """Each segment's green pixels (labels 1..n, index 0 unused), with every dirt patch given
    to the object it is on. `green` is the dirt mask, `measured` where the sensor itself
    measured depth (not filled), `depth` the cleaned depth, `can_own[s]` whether segment s may
    carry dirt (a cup: not a toy's colours).

    A segment's own pixels count as they are, except in a patch (a connected set of green
    pixels) that the sensor left partly unmeasured or that no segment holds in part:
    - a patch measured for at least `dirt_unmeasured` of its pixels: its pixels no segment holds
      go to the cup (among the segments its measured pixels or its `ring_px` surroundings
      hold) whose measured surface there is nearest the patch's measured depth, when within
      `dirt_owner_depth` (a strip of a cup cut off its segment by something nearer);
    - a patch measured less than that lies in a gap the sensor did not see into: the projector's
      shadow beside a nearer object (the hole filling then gives its pixels the depth of a
      neighbour) or the strip between two nearer objects. The shadow falls on what lies
      behind the object that casts it, so the patch is on the farthest cup around it, and all
      its pixels count for that one (or for none, when no cup is around it).
    A toy's segment counts no green pixels: green there is a cup's dirt seen past it."""
    counts = np.bincount(labels[green], minlength=n + 1).astype(np.int64)
    if params.dirt_unmeasured <= 0:
        return counts
    sure = green & measured & (labels > 0)
    if (green & ~sure).any():
        _give_patches(counts, labels, n, green, sure, measured, depth, can_own, params, ring_px)
    counts[0] = 0
    counts[~can_own] = 0                # (green on a toy's segment is some cup's dirt seen past it)
    return counts


def _give_patches(counts, labels, n, green, sure, measured, depth, can_own, params, ring_px) -> None:
    """`patch_counts`' moves, in place: each patch the sensor left partly unmeasured or that no
    segment holds in part, given to its owner (the rule in `patch_counts`)."""
    h, w = labels.shape
    npatch, patch, stats, _ = cv2.connectedComponentsWithStats(green.astype(np.uint8), connectivity=8)
    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    for c in range(1, npatch):
        x, y, pw, ph, area = (int(v) for v in stats[c])
        ya, yb, xa, xb = max(0, y - ring_px), min(h, y + ph + ring_px), max(0, x - ring_px), min(w, x + pw + ring_px)
        comp = patch[ya:yb, xa:xb] == c
        lab = labels[ya:yb, xa:xb]
        if np.count_nonzero(comp & sure[ya:yb, xa:xb]) == area:
            continue                    # (the usual patch: measured, on its segments)
        meas = measured[ya:yb, xa:xb]
        z = depth[ya:yb, xa:xb]
        around = cv2.dilate(comp.astype(np.uint8), kernel).astype(bool) & ~comp & meas & (lab > 0)
        held = comp & meas & (lab > 0)
        loose = comp & (lab == 0)
        n_meas = np.count_nonzero(comp & meas)
        if n_meas >= params.dirt_unmeasured * area:
            if not loose.any():
                continue
            near = around | held
            owners = [s for s in np.unique(lab[near]) if can_own[s]]
            if not owners:
                continue
            zc = float(np.median(z[comp & meas]))
            gap = [abs(float(np.median(z[near & (lab == s)])) - zc) for s in owners]
            best = int(np.argmin(gap))
            if gap[best] <= params.dirt_owner_depth:
                counts[owners[best]] += int(np.count_nonzero(loose))
            continue
        counts -= np.bincount(lab[comp], minlength=n + 1)
        owners = [s for s in np.unique(lab[around]) if can_own[s]]
        if owners:                      # (else a cup's that no segment around it is)
            far = [float(np.median(z[around & (lab == s)])) for s in owners]
            counts[owners[int(np.argmax(far))]] += area
