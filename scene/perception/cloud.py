"""The organised point cloud and the table plane.

`organised_cloud` back-projects every pixel (the cloud keeps the image's H x W layout, so
every point keeps its pixel). `fit_table_plane` is a RANSAC over a seeded subsample of the
valid points, restricted to planes whose normal is within `max_tilt` of the world's +z (the
table is horizontal in the world frame; a wall or the dishwasher's side is not a table),
followed by a least-squares refit on all inliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def organised_cloud(depth: np.ndarray, K: np.ndarray, X_WC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame (x right, y down, z forward) points back-projected from `depth` and their
    world-frame image. Returns (p_C, p_W), both (H, W, 3) float64; invalid depth gives NaN."""
    h, w = depth.shape
    z = depth.astype(np.float64)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)
    x = (u[None, :] - cx) * (z / fx)
    y = (v[:, None] - cy) * (z / fy)
    p_C = np.stack([x, y, z], axis=-1)
    R = X_WC[:3, :3]
    t = X_WC[:3, 3]
    p_W = p_C @ R.T + t
    return p_C, p_W


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # unit, world frame, pointing up (+z side)
    offset: float       # normal . p + offset = signed height above the plane
    inliers: int

    def height(self, points: np.ndarray) -> np.ndarray:
        return points @ self.normal + self.offset


def fit_table_plane(points: np.ndarray, rng: np.random.Generator, *, threshold: float,
                    iterations: int, sample: int, max_tilt_deg: float) -> Plane | None:
    """RANSAC for the dominant near-horizontal plane among `points` (N, 3), or None."""
    n = len(points)
    if n < 3:
        return None
    sub = points if n <= sample else points[rng.choice(n, size=sample, replace=False)]
    m = len(sub)
    tri = rng.integers(0, m, size=(iterations, 3))
    p0, p1, p2 = sub[tri[:, 0]], sub[tri[:, 1]], sub[tri[:, 2]]
    normals = np.cross(p1 - p0, p2 - p0)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-12
    normals[ok] /= norms[ok, None]
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    ok &= np.abs(normals[:, 2]) >= cos_tilt
    if not ok.any():
        return None
    normals = normals[ok]
    normals *= np.sign(normals[:, 2])[:, None]
    offsets = -np.einsum("ij,ij->i", normals, p0[ok])
    counts = (np.abs(sub @ normals.T + offsets[None, :]) < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    if counts[best] < 3:
        return None
    normal, offset = normals[best], offsets[best]
    # refine on all inliers (twice: the refit can pick up a few more)
    for _ in range(2):
        inl = np.abs(points @ normal + offset) < threshold
        if inl.sum() < 3:
            break
        q = points[inl]
        if len(q) > 50000:
            q = q[rng.choice(len(q), size=50000, replace=False)]
        c = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c, full_matrices=False)
        nrm = vt[2] * (1.0 if vt[2][2] >= 0 else -1.0)
        if abs(nrm[2]) < cos_tilt:
            break
        normal, offset = nrm, -float(nrm @ c)
    inliers = int((np.abs(points @ normal + offset) < threshold).sum())
    return Plane(normal=np.asarray(normal, dtype=np.float64), offset=float(offset), inliers=inliers)


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors spanning the plane (rows), for 2-D coordinates on the table."""
    a = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return np.stack([e1, e2])
