"""The organised point cloud and the table plane.

`scene.camera.world_rays` gives every pixel's ray, so the organised cloud is `t + depth * ray`:
it keeps the image's H x W layout and every point keeps its pixel. `fit_table_plane` is a RANSAC over
a subsample of the valid points (the caller's, seeded), restricted to planes whose normal is
within `max_tilt` of the world's +z (the table is horizontal in the world frame; a wall or
the dishwasher's side is not a table), followed by a least-squares refit on the inliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.perception import kernels

_FINALISTS = 16          # RANSAC hypotheses scored on all points (see fit_table_plane)


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # unit, world frame, pointing up (+z side)
    offset: float       # normal . p + offset = signed height above the plane
    inliers: int        # among the points it was fitted to (a subsample)

    def height(self, points: np.ndarray) -> np.ndarray:
        n = self.normal
        return points[..., 0] * n[0] + points[..., 1] * n[1] + points[..., 2] * n[2] + self.offset


def fit_table_plane(points: np.ndarray, rng: np.random.Generator, *, threshold: float,
                    iterations: int, max_tilt_deg: float) -> Plane | None:
    """RANSAC for the dominant near-horizontal plane among `points` (N, 3) (the caller passes a
    subsample, a few thousand points), refined by least squares on its inliers, or None."""
    m = len(points)
    if m < 3:
        return None
    tri = rng.integers(0, m, size=(iterations, 3))
    p0, p1, p2 = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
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
    # inlier counts of every hypothesis, in float32 without BLAS (BLAS threads fight for the
    # cores of a busy machine; this is a few million multiply-adds)
    # Every hypothesis is scored on a quarter of the points first; the best `_FINALISTS` are
    # scored on all of them (the least-squares refit below settles the plane either way).
    P = points.astype(np.float32)
    Nf = normals.astype(np.float32)
    Of = offsets.astype(np.float32)

    def inlier_counts(Q, N, O):     # compiled: the same bits as _inlier_counts (the reference)
        return kernels.inlier_counts(Q, N, O, np.float32(threshold))

    if len(P) >= 8 * _FINALISTS and len(Nf) > _FINALISTS:
        rough = inlier_counts(P[::4], Nf, Of)
        finalists = np.sort(np.argsort(-rough, kind="stable")[:_FINALISTS])
    else:
        finalists = np.arange(len(Nf))
    counts = inlier_counts(P, Nf[finalists], Of[finalists])
    best = int(finalists[int(np.argmax(counts))])
    if counts.max() < 3:
        return None
    normal, offset = normals[best], float(offsets[best])
    for _ in range(2):  # least-squares refit on the inliers (the refit can pick up a few more)
        inl = np.abs(points[:, 0] * normal[0] + points[:, 1] * normal[1] + points[:, 2] * normal[2] + offset) < threshold
        if inl.sum() < 3:
            break
        q = points[inl]
        c = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c, full_matrices=False)
        nrm = vt[2] * (1.0 if vt[2][2] >= 0 else -1.0)
        if abs(nrm[2]) < cos_tilt:
            break
        normal, offset = nrm, -float(nrm @ c)
    plane = Plane(normal=np.asarray(normal, dtype=np.float64), offset=float(offset), inliers=0)
    inliers = int((np.abs(plane.height(points)) < threshold).sum())
    return Plane(normal=np.asarray(normal, dtype=np.float64), offset=float(offset), inliers=inliers)


def _inlier_counts(Q: np.ndarray, N: np.ndarray, O: np.ndarray, threshold: float) -> np.ndarray:
    """The NumPy reference of kernels.inlier_counts (tests/test_perception_fastpaths.py): (M,)
    inliers of each plane (N[j], O[j]) among points Q (P, 3), float32: |((x nx + y ny) + z nz)
    + o| < threshold, in place in that order (the same bits as written out), one row per
    hypothesis over contiguous coordinate rows with one scratch buffer."""
    QT = np.ascontiguousarray(Q.T)
    dist = np.multiply.outer(N[:, 0], QT[0])
    tmp = np.empty_like(dist)
    for k in (1, 2):
        np.multiply.outer(N[:, k], QT[k], out=tmp)
        dist += tmp
    dist += O[:, None]
    np.abs(dist, out=dist)
    return np.count_nonzero(np.less(dist, threshold, out=tmp.view(bool)[:, : dist.shape[1]]), axis=1)


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors spanning the plane (rows), for 2-D coordinates on the table."""
    a = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return np.stack([e1, e2])
