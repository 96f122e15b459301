"""Synthetic RGB-D frames by ray casting: vertical cylinders (cups) and boxes on a table.

For the perception tests and for checking perception without Drake. The frame has the
same fields as the Drake world's `Frame` (rgb, depth in metres with inf for no return,
label ground truth, K, X_WC camera-in-world with x right, y down, z forward, time) plus
`label_to_object`. The label image here is ground truth for tests only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scene.camera import camera_pose, camera_rays, intrinsics  # the Drake camera's model (scene/camera.py)

TABLE_LABEL = 1


@dataclass
class SyntheticFrame:
    rgb: np.ndarray
    depth: np.ndarray
    label: np.ndarray
    K: np.ndarray
    X_WC: np.ndarray
    time: float = 0.0
    label_to_object: dict[int, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Cylinder:
    name: str
    x: float
    y: float
    radius: float = 0.04
    height: float = 0.095
    base: float | None = None          # bottom height; None = standing on the table
    colour: tuple[int, int, int] = (242, 242, 237)
    dirt_towards: float | None = None  # azimuth (rad) of the green patch's centre, None = clean
    dirt_half_angle: float = 0.6
    dirt_band: tuple[float, float] = (0.015, 0.055)


@dataclass(frozen=True)
class Box:
    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    colour: tuple[int, int, int] = (200, 120, 60)


def render(objects, *, width=640, height=480, fov_y_deg=45.0, eye=(-0.25, 0.0, 0.75),
           target=(0.55, 0.0, 0.0), table=((0.0, -0.6), (1.2, 0.6)), table_z=0.0,
           table_colour=(110, 110, 105), floor_z: float | None = None) -> SyntheticFrame:
    """Ray-cast the scene. `table` is the top's (x, y) rectangle at height `table_z`."""
    K = intrinsics(width, height, fov_y_deg)
    X_WC = camera_pose(eye, target)
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    d_C = camera_rays(u, v, K)
    d = d_C.reshape(-1, 3) @ X_WC[:3, :3].T      # t along d = camera-frame depth
    o = X_WC[:3, 3]
    n = len(d)
    best = np.full(n, np.inf)
    label = np.zeros(n, np.int32)
    rgb = np.zeros((n, 3), float)
    light = np.array([0.3, -0.2, 0.93])
    light /= np.linalg.norm(light)
    names = {TABLE_LABEL: "table"}

    def take(t, lab, colour, normal=None):
        nonlocal best
        hit = np.isfinite(t) & (t > 1e-6) & (t < best)
        if not hit.any():
            return hit
        best = np.where(hit, t, best)
        label[hit] = lab
        shade = 1.0 if normal is None else 0.55 + 0.45 * np.clip(np.abs(normal[hit] @ light), 0, 1)
        col = np.asarray(colour, float)
        rgb[hit] = (col[None, :] if col.ndim == 1 else col[hit]) * (shade[:, None] if np.ndim(shade) else shade)
        return hit

    # table top
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (table_z - o[2]) / d[:, 2]
    p = o + t[:, None] * d
    (x0, y0), (x1, y1) = table
    t = np.where((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1), t, np.inf)
    take(t, TABLE_LABEL, table_colour, np.tile([0, 0, 1.0], (n, 1)))
    if floor_z is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (floor_z - o[2]) / d[:, 2]
        names[len(names) + 1] = "floor"
        take(t, len(names), (90, 80, 70), np.tile([0, 0, 1.0], (n, 1)))
    for obj in objects:
        lab = len(names) + 1
        names[lab] = obj.name
        if isinstance(obj, Cylinder):
            _cylinder(obj, o, d, table_z, take, lab)
        else:
            _box(obj, o, d, take, lab)
    depth = best.astype(np.float32).reshape(height, width)
    rgb_img = np.clip(np.round(rgb), 0, 255).astype(np.uint8).reshape(height, width, 3)
    return SyntheticFrame(rgb_img, depth, label.reshape(height, width), K, X_WC, 0.0, names)


def _cylinder(c: Cylinder, o, d, table_z, take, lab):
    z0 = table_z if c.base is None else c.base
    z1 = z0 + c.height
    ox, oy = o[0] - c.x, o[1] - c.y
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (ox * d[:, 0] + oy * d[:, 1])
    cc = ox * ox + oy * oy - c.radius ** 2
    disc = b * b - 4 * a * cc
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2 * a)
    zs = o[2] + t_side * d[:, 2]
    t_side = np.where((disc >= 0) & (zs >= z0) & (zs <= z1), t_side, np.inf)
    p = o + np.nan_to_num(t_side, posinf=0)[:, None] * d
    normal = np.stack([p[:, 0] - c.x, p[:, 1] - c.y, np.zeros(len(d))], -1) / c.radius
    colour = np.tile(np.asarray(c.colour, float), (len(d), 1))
    if c.dirt_towards is not None:
        az = np.arctan2(p[:, 1] - c.y, p[:, 0] - c.x)
        dang = np.abs((az - c.dirt_towards + np.pi) % (2 * np.pi) - np.pi)
        hz = p[:, 2] - z0
        patch = (dang <= c.dirt_half_angle) & (hz >= c.dirt_band[0]) & (hz <= c.dirt_band[1])
        colour[patch] = (30, 170, 40)
    take(t_side, lab, colour, normal)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_top = (z1 - o[2]) / d[:, 2]
    p = o + np.nan_to_num(t_top, nan=0, posinf=0, neginf=0)[:, None] * d
    inside = (p[:, 0] - c.x) ** 2 + (p[:, 1] - c.y) ** 2 <= c.radius ** 2
    take(np.where(inside, t_top, np.inf), lab, tuple(0.8 * np.asarray(c.colour)), np.tile([0, 0, 1.0], (len(d), 1)))


def _box(bx: Box, o, d, take, lab):
    lo, hi = np.asarray(bx.lo, float), np.asarray(bx.hi, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    t = np.where((tmax >= tmin) & (tmax > 0), np.where(tmin > 0, tmin, np.inf), np.inf)
    p = o + np.nan_to_num(t, posinf=0)[:, None] * d
    centre = (lo + hi) / 2
    rel = (p - centre) / ((hi - lo) / 2)
    axis = np.argmax(np.abs(rel), axis=1)
    normal = np.zeros_like(p)
    normal[np.arange(len(p)), axis] = 1.0
    take(t, lab, bx.colour, normal)
