"""The camera model: pose, intrinsics, rays (NumPy and one compiled loop, no Drake; docs/drake-world.md).

A pinhole camera in Drake's convention: z along the optical axis, x to the right, y down.
`camera_pose` places it, `intrinsics` gives its K (the one formula for the Drake camera, the
synthetic frames of scene/perception/synthetic.py and the tests), `world_rays` casts every
pixel's ray into the world, `back_project` turns pixels with depth into world points and
`project` world points into pixels.
"""

from __future__ import annotations

import math

import numpy as np

_RAY_CACHE: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def camera_pose(position, target) -> np.ndarray:
    """X_WC (4x4) of a camera at `position` looking at `target`, image x to the right, y down
    (Drake's camera convention: z along the optical axis)."""
    p = np.asarray(position, float)
    f = np.asarray(target, float) - p
    f /= np.linalg.norm(f)
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(f, up)
    if np.linalg.norm(right) < 1e-6:
        right = np.array([0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    X = np.eye(4)
    X[:3, 0], X[:3, 1], X[:3, 2], X[:3, 3] = right, down, f, p
    return X


def intrinsics(width: int, height: int, fov_y_deg: float) -> np.ndarray:
    """K (3x3) of a `width` x `height` pinhole camera with a vertical field of view of
    `fov_y_deg`: square pixels, the principal point at the image centre (pixel centres at
    integer coordinates, as Drake's CameraInfo has them)."""
    f = height / 2 / math.tan(math.radians(fov_y_deg) / 2)
    return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1.0]])


def world_rays(shape: tuple[int, int], K: np.ndarray, X_WC: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three (H, W) float32 images: the world-frame direction d of every pixel's ray, scaled so
    that p_W = t + depth * d (depth is the camera-frame z, as in the depth image). Cached per
    camera (the camera rarely moves)."""
    key = np.asarray(shape, np.int64).tobytes() + np.asarray(K, np.float64).tobytes() + \
        np.asarray(X_WC[:3, :3], np.float64).tobytes()
    rays = _RAY_CACHE.get(key)
    if rays is None:
        from scene.perception import kernels

        # compiled: `camera_rays(u, v, K) @ R.T` (float64, as OpenBLAS computes it) to float32
        h, w = shape
        K = np.asarray(K, np.float64)
        rays = kernels.world_rays(int(h), int(w), float(K[0, 0]), float(K[0, 2]), float(K[1, 1]), float(K[1, 2]),
                                  np.ascontiguousarray(X_WC[:3, :3], np.float64))
        if len(_RAY_CACHE) >= 4:
            _RAY_CACHE.pop(next(iter(_RAY_CACHE)))
        _RAY_CACHE[key] = rays
    return rays


def camera_rays(u: np.ndarray, v: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame directions of the pixels (u, v), with z = 1 (depth units)."""
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)


def back_project(us: np.ndarray, vs: np.ndarray, z: np.ndarray, K: np.ndarray, X_WC: np.ndarray) -> np.ndarray:
    """(N, 3) world points of the pixels (us, vs) at depths z (camera-frame z, metres)."""
    pc = np.stack([(us - K[0, 2]) * z / K[0, 0], (vs - K[1, 2]) * z / K[1, 1], z], axis=1)
    return pc @ X_WC[:3, :3].T + X_WC[:3, 3]


def project(p_W, K: np.ndarray, X_WC: np.ndarray) -> tuple[int, int]:
    """The pixel (u, v), rounded, that the world point `p_W` projects to."""
    pc = (np.asarray(p_W, float) - X_WC[:3, 3]) @ X_WC[:3, :3]
    return int(round(K[0, 0] * pc[0] / pc[2] + K[0, 2])), int(round(K[1, 1] * pc[1] / pc[2] + K[1, 2]))
