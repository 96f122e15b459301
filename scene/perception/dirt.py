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
    """(N,) bool for (N, 3) uint8 pixels: True where the colour is dirt."""
    if len(rgb_u8) == 0:
        return np.zeros(0, bool)
    q = (np.asarray(rgb_u8, np.uint8) >> (8 - _BITS)).astype(np.int32)
    return _lut(params)[(q[:, 0] << (2 * _BITS)) | (q[:, 1] << _BITS) | q[:, 2]]
