"""A seeded Kinect v1 model between the renderer and perception.

`KinectSensor(spec, seed).apply(rgb, depth, K, time) -> (rgb, depth)` turns the renderer's
exact colour and depth images into what a Kinect v1 would deliver. Pure NumPy/OpenCV, no
Drake: `DrakeWorld.render()` applies it to every frame (docs/drake-world.md, "Sensor").

Depth (metres along the optical axis; `inf` = no return):
1. **Axial noise** (Nguyen, Izadi and Lovell 2012, "Modeling Kinect Sensor Noise for Improved
   3D Reconstruction and Tracking", 3DIMPVT):
   sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 m,
   theta the angle between the surface normal and the camera ray. The measured sigma includes
   the sensor's disparity quantisation (step 3), so the Gaussian part is
   sqrt(sigma_z^2 - q^2 / 12), q the local quantisation step; the output's spread is sigma_z.
2. **Lateral noise** (same paper): sigma_L = 0.8 + 0.035 theta / (pi/2 - theta) pixels. It
   moves where depth edges fall: each pixel takes the depth of a pixel displaced by a Gaussian
   (sigma_L) offset when that offset crosses a depth discontinuity, so edges are ragged while
   smooth surfaces keep exactly the axial noise of step 1 (Nguyen's sigma_z was measured on
   planes, so it already holds what lateral jitter does on a smooth surface).
3. **Disparity quantisation** (Khoshelham and Elberink 2012, "Accuracy and Resolution of Kinect
   Depth Data for Indoor Mapping Applications", Sensors 12): depth comes from a disparity
   d = f b / z measured in steps of 1/8 pixel, so z is quantised with a step
   q = z^2 * step / (f b): about 1.3 mm at 0.7 m and 2.7 mm at 1 m here (f = 609 px,
   b = 7.5 cm).
4. **No return**: (a) where the IR projector, `baseline_m` to the right of the IR camera
   (+x of the image), cannot light the surface: a pixel is in the projector's shadow when the
   projector's ray to it meets a nearer surface first. Computed per image row (the rows are
   the epipolar lines of the rectified pair) from the projector column u' = u - f b / z of
   every pixel: each surface segment to the right of a depth step covers the projector
   columns [min u', max u'] of its pixels, and the farther pixels to its left whose u' falls
   in that range are in its shadow - a band f b (1/z_near - 1/z_far) pixels wide beside the
   left edge of every near object, none where the depths meet (an object's foot on the
   table); (b) at grazing angles (probability rising linearly from 0 at
   `grazing_start_deg` to 1 at `grazing_end_deg`); (c) outside [min_range_m, max_range_m].

Colour (sRGB uint8): linearised, multiplied by an exposure gain and white-balance gains (drawn
per world, with a small per-frame jitter: auto exposure), given shot and read noise
(variance `shot_noise * I + read_noise^2` in linear intensity I in [0, 1]), clipped and
re-encoded. The light direction varies with the world (scene.variation).

Determinism: the world's draws come from `default_rng([seed, 5])`, a frame's noise from
`default_rng([seed, 6, round(time * 1e6)])`: the same seed and simulated time give the same
bits however often, and in whatever order, frames are rendered.
"""

from __future__ import annotations

import math

import numpy as np

STREAM_WORLD, STREAM_FRAME = 5, 6
_THETA_CAP = math.radians(89.0)       # the angle terms' pole at 90 degrees is capped here


def make_sensor(camera, seed: int):
    """The sensor model a scenario's `camera` asks for, or None for exact images."""
    if camera.noise == "none":
        return None
    return KinectSensor(camera.kinect, seed)


def describe(noise: str, spec=None) -> dict:
    """What sessions (`/meta.sensor`) and calibration results (`provenance.sensor`) record of
    the camera model: `{"model": "none"}`, or `{"model": "kinect", "parameters": {...}}` (the
    KinectSpec fields; default ones when `spec` is None). A session adds its world's draws
    (`exposure`, `white_balance`: KinectSensor.to_json)."""
    if noise == "none":
        return {"model": "none"}
    if spec is None:
        from scene.scenario import KinectSpec

        spec = KinectSpec()
    import dataclasses

    return {"model": "kinect", "parameters": dataclasses.asdict(spec)}


# ----------------------------------------------------------------------------- formulas

def axial_sigma(z, theta, spec) -> np.ndarray:
    """Nguyen et al. 2012: axial standard deviation (m) at depth z (m), incidence angle theta (rad)."""
    z = np.asarray(z, np.float32)
    th = np.minimum(np.asarray(theta, np.float32), np.float32(_THETA_CAP))
    ang = th * th / (np.float32(math.pi / 2) - th) ** 2
    return (np.float32(spec.axial_a) + np.float32(spec.axial_b) * (z - np.float32(spec.axial_z0)) ** 2
            + np.float32(spec.axial_angle) / np.sqrt(np.maximum(z, np.float32(1e-3))) * ang)


def lateral_sigma_px(theta, spec) -> np.ndarray:
    """Nguyen et al. 2012: lateral standard deviation in pixels at incidence angle theta (rad)."""
    th = np.minimum(np.asarray(theta, np.float32), np.float32(math.radians(80.0)))
    return np.float32(spec.lateral_px) + np.float32(spec.lateral_angle) * th / (np.float32(math.pi / 2) - th)


def quantisation_step(z, f: float, spec) -> np.ndarray:
    """Khoshelham and Elberink 2012: the depth step (m) of one disparity step at depth z."""
    z = np.asarray(z, np.float32)
    return z * z * np.float32(spec.disparity_step_px / (f * spec.baseline_m))


def quantise(z: np.ndarray, f: float, spec) -> np.ndarray:
    """Depth rounded to the nearest disparity step (finite values; others pass through)."""
    if spec.disparity_step_px <= 0 or spec.baseline_m <= 0:
        return z
    fb = np.float32(f * spec.baseline_m)
    step = np.float32(spec.disparity_step_px)
    out = z.copy()
    ok = np.isfinite(z) & (z > 0)
    d = np.maximum(np.rint(fb / z[ok] / step), 1.0) * step
    out[ok] = fb / d
    return out


def incidence_angle(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W) angle (rad) between each pixel's surface normal and its camera ray, from the
    depth image; each tangent uses the neighbour (left or right, up or down) on the same
    surface (the smaller depth step), so depth edges do not look like grazing surfaces.
    pi/2 where the normal cannot be estimated."""
    h, w = depth.shape
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
    u = ((np.arange(w, dtype=np.float32) - np.float32(K[0, 2])) / np.float32(K[0, 0]))[None, :]
    v = ((np.arange(h, dtype=np.float32) - np.float32(K[1, 2])) / np.float32(K[1, 1]))[:, None]
    # the point is z * (u, v, 1); along a row only u changes, along a column only v
    # tangent along the row: d(z u, z v, z) = (dz u + z du, dz v, dz), with du = 1 / fx
    def pick(d_prev, d_next):
        with np.errstate(invalid="ignore"):
            use_next = np.isnan(d_prev) | (np.abs(d_next) <= np.abs(d_prev))
        return np.where(use_next, d_next, d_prev)

    dzu = np.full((h, w + 1), np.nan, np.float32)
    dzu[:, 1:w] = z[:, 1:] - z[:, :-1]
    dzu = pick(dzu[:, :w], dzu[:, 1:])                 # per pixel: z step to the chosen row neighbour
    dzv = np.full((h + 1, w), np.nan, np.float32)
    dzv[1:h] = z[1:] - z[:-1]
    dzv = pick(dzv[:h], dzv[1:])
    du, dv = np.float32(1 / K[0, 0]), np.float32(1 / K[1, 1])
    # tangents a = (dzu u + z du, dzu v, dzu), b = (dzv u, dzv v + z dv, dzv); n = a x b
    ax, ay, az = dzu * u + z * du, dzu * v, dzu
    bx, by, bz = dzv * u, dzv * v + z * dv, dzv
    nx = ay * bz - az * by
    ny = az * bx - ax * bz
    nz = ax * by - ay * bx
    # the ray is (u, v, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs(nx * u + ny * v + nz) / np.sqrt((nx * nx + ny * ny + nz * nz) * (u * u + v * v + 1))
    theta = np.arccos(np.minimum(cos, np.float32(1.0)))
    return np.where(np.isfinite(theta), theta, np.float32(math.pi / 2)).astype(np.float32)


def _edges(z: np.ndarray, rel: float) -> np.ndarray:
    """(H, W-1) True where pixels (r, c) and (r, c+1) are on one surface (no depth step)."""
    a, b = z[:, :-1], z[:, 1:]
    with np.errstate(invalid="ignore"):
        return np.isfinite(a) & np.isfinite(b) & (np.abs(b - a) <= np.float32(rel) * np.minimum(a, b))


def projector_shadow(depth: np.ndarray, K: np.ndarray, baseline: float, edge_rel: float = 0.02) -> np.ndarray:
    """(H, W) True where the projector (`baseline` m along the image's +x) cannot light the
    surface the camera sees: see the module docstring, step 4(a)."""
    h, w = depth.shape
    z = np.where(np.isfinite(depth) & (depth > 0), depth, np.inf).astype(np.float32)
    valid = np.isfinite(z)
    shadow = np.zeros((h, w), bool)
    if baseline <= 0 or not valid.any():
        return shadow
    fb = np.float32(K[0, 0] * baseline)
    cols = np.arange(w, dtype=np.float32)
    with np.errstate(divide="ignore"):
        up = np.where(valid, cols[None, :] - fb / z, np.inf).astype(np.float32)
    same = _edges(z, edge_rel)
    start = valid.copy()                          # a pixel starts a surface segment of its row
    start[:, 1:] &= ~same
    # segments of valid pixels, in row-major order; the valid pixels of a segment are contiguous
    flat_valid = valid.reshape(-1)
    order = np.flatnonzero(flat_valid)
    seg_start = np.flatnonzero(start.reshape(-1)[order])
    upv = up.reshape(-1)[order]
    zv = z.reshape(-1)[order]
    a = np.minimum.reduceat(upv, seg_start)
    b = np.maximum.reduceat(upv, seg_start)
    zmin = np.minimum.reduceat(zv, seg_start)
    first = order[seg_start]
    r0, c0 = first // w, first % w
    # casters: segments whose left neighbour is farther (a depth step down) or has no return
    left_far = np.zeros(len(first), bool)
    has_left = c0 > 0
    zl = np.where(has_left, z[r0, np.maximum(c0 - 1, 0)], np.float32(0))
    left_far[has_left] = zl[has_left] > zmin[has_left] * np.float32(1 + edge_rel)
    if not left_far.any():
        return shadow
    r0, c0, a, b, zmin = r0[left_far], c0[left_far], a[left_far], b[left_far], zmin[left_far]
    zfar = float(z[valid].max())
    width = int(min(w, math.ceil(float(fb) * (1.0 / float(zmin.min()) - 1.0 / zfar)) + 1))
    if width <= 0:
        return shadow
    k = np.arange(1, width + 1)
    cc = c0[:, None] - k[None, :]                                # (casters, width) columns to the left
    ok = cc >= 0
    cc = np.maximum(cc, 0)
    rr = np.broadcast_to(r0[:, None], cc.shape)
    uq, zq = up[rr, cc], z[rr, cc]
    hit = ok & (uq >= a[:, None]) & (uq <= b[:, None]) & (zq > zmin[:, None] * np.float32(1 + edge_rel / 2))
    shadow[rr[hit], cc[hit]] = True
    return shadow


# ----------------------------------------------------------------------------- colour

_SRGB = np.arange(256, dtype=np.float64) / 255.0
SRGB_TO_LINEAR = np.where(_SRGB <= 0.04045, _SRGB / 12.92, ((_SRGB + 0.055) / 1.055) ** 2.4).astype(np.float32)
_LIN = np.linspace(0.0, 1.0, 4096)
LINEAR_TO_SRGB = np.clip(np.rint(255.0 * np.where(_LIN <= 0.0031308, 12.92 * _LIN,
                                                  1.055 * _LIN ** (1 / 2.4) - 0.055)), 0, 255).astype(np.uint8)


class KinectSensor:
    """The Kinect v1 model of one world (its seed): see the module docstring."""

    def __init__(self, spec, seed: int):
        self.spec = spec
        self.seed = int(seed)
        rng = np.random.default_rng([self.seed, STREAM_WORLD])
        self.exposure = float(rng.uniform(1 - spec.exposure, 1 + spec.exposure))
        wb = rng.uniform(1 - spec.white_balance, 1 + spec.white_balance, 2)
        self.white_balance = np.array([wb[0], 1.0, wb[1]])

    def to_json(self) -> dict:
        return {**describe("kinect", self.spec), "exposure": round(self.exposure, 5),
                "white_balance": [round(float(g), 5) for g in self.white_balance]}

    def frame_rng(self, time: float) -> np.random.Generator:
        return np.random.default_rng([self.seed, STREAM_FRAME, int(round(float(time) * 1e6))])

    def apply(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, time: float):
        rng = self.frame_rng(time)
        return self.colour(rgb, rng), self.depth(depth, K, rng)

    # ---- depth ---------------------------------------------------------------------
    def depth(self, depth: np.ndarray, K: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = self.spec
        h, w = depth.shape
        zc = np.where(np.isfinite(depth) & (depth > 0), depth, np.inf).astype(np.float32)
        valid = np.isfinite(zc)
        f = float(K[0, 0])
        theta = incidence_angle(zc, K)
        zs = np.where(valid, zc, np.float32(1.0))
        sigma = axial_sigma(zs, theta, s)
        q = quantisation_step(zs, f, s)
        gauss = np.sqrt(np.maximum(sigma * sigma - q * q / np.float32(12.0), np.float32(0.0)))
        zn = np.where(valid, zc + gauss * rng.standard_normal((h, w), dtype=np.float32), np.float32(np.inf))
        # no return: the projector's shadow, grazing angles, out of range
        lost = projector_shadow(zc, K, s.baseline_m, s.edge_jump_rel)
        g0, g1 = math.radians(s.grazing_start_deg), math.radians(s.grazing_end_deg)
        steep = np.flatnonzero(theta.reshape(-1) > np.float32(g0))
        p_graze = np.clip((theta.reshape(-1)[steep] - np.float32(g0)) / np.float32(max(g1 - g0, 1e-6)), 0.0, 1.0)
        lost.reshape(-1)[steep[rng.random(len(steep), dtype=np.float32) < p_graze]] = True
        lost |= (zc < s.min_range_m) | (zc > s.max_range_m)
        zn[lost] = np.inf
        # lateral noise: a pixel near a depth edge takes the depth of a pixel displaced by a
        # Gaussian offset when the offset crosses the edge (only there does lateral noise show)
        out = zn
        if s.lateral_px > 0:
            import cv2

            step = np.zeros((h, w), np.uint8)
            same_h = _edges(zc, s.edge_jump_rel) | (~valid[:, :-1] & ~valid[:, 1:])
            same_v = _edges(zc.T, s.edge_jump_rel).T | (~valid[:-1] & ~valid[1:])
            step[:, :-1] |= ~same_h
            step[:, 1:] |= ~same_h
            step[:-1] |= ~same_v
            step[1:] |= ~same_v
            near = np.flatnonzero(cv2.dilate(step, np.ones((9, 9), np.uint8)).reshape(-1))
            if len(near):
                sl = lateral_sigma_px(theta.reshape(-1)[near], s)
                off = rng.standard_normal((2, len(near)), dtype=np.float32) * sl
                r, c = near // w, near % w
                rs = np.clip(r + np.rint(off[1]).astype(np.int64), 0, h - 1)
                cs = np.clip(c + np.rint(off[0]).astype(np.int64), 0, w - 1)
                z0, z1 = zc[r, c], zc[rs, cs]
                with np.errstate(invalid="ignore"):
                    across = (np.isfinite(z1) != np.isfinite(z0)) | (
                        np.abs(z1 - z0) > np.float32(s.edge_jump_rel) * np.minimum(z0, z1))
                out = zn.copy()
                out[r[across], c[across]] = zn[rs[across], cs[across]]
        return quantise(out.astype(np.float32), f, s)

    # ---- colour --------------------------------------------------------------------
    def colour(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = self.spec
        rgb = np.asarray(rgb)[:, :, :3]
        jitter = rng.uniform(-1.0, 1.0, 4)
        gains = (self.exposure * (1 + s.exposure_jitter * jitter[0])
                 * self.white_balance * np.array([1 + s.white_balance_jitter * jitter[1], 1.0,
                                                  1 + s.white_balance_jitter * jitter[2]]))
        # per channel and input value: the linear mean after the gains, and the noise's sd
        mean = SRGB_TO_LINEAR[None, :] * gains.astype(np.float32)[:, None]          # (3, 256)
        sd = np.sqrt(np.float32(s.shot_noise) * mean + np.float32(s.read_noise) ** 2)
        scale = np.float32(4095)
        idx = rgb.astype(np.int32) + np.array([0, 256, 512], np.int32)
        lin = np.take((mean * scale).reshape(-1), idx)
        lin += np.take((sd * scale).reshape(-1), idx) * rng.standard_normal(idx.shape, dtype=np.float32)
        np.clip(lin, 0.0, scale, out=lin)
        lin += np.float32(0.5)
        return np.take(LINEAR_TO_SRGB, lin.astype(np.int32))
