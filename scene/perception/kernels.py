"""Perception's full-image passes compiled with numba: one loop over the pixels where NumPy
made a dozen passes (each a 640 x 480 temporary). Every kernel does the same IEEE float32
operations in the same order as the NumPy it replaces (no fastmath, so no fused multiply-add
and no reassociation; `world_rays`' fused multiply-adds are explicit, those of the OpenBLAS
product it replaces): the results are bit for bit those of the NumPy code, which
tests/test_perception_fastpaths.py keeps as the reference and compares against on real
noisy frames and random inputs.

Set-up cost: the first call of any kernel in a process compiles all of them for their one
signature each, or, once compiled, loads them from numba's cache next to this file
(`cache=True`, `__pycache__`): measured here on 17 Dec 2026 at load average 4-5, about 30 s
to compile (once per fresh checkout, or after this file changed; 34 s with the kernels added
on 24 Dec, load 3) and about 1 s to load (1.9 s then).
`dishbot bench perception` times a process's first frame apart (`first_frame_s`), which is
where either falls; tests/conftest.py loads them once before the tests.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

# Every kernel is compiled for one signature, its array arguments typed as read-only arrays of
# any layout ('A'): C-contiguous arrays, views (the crop) and read-only frames all convert to
# it, so no input ever triggers a second compilation in the middle of a run, and an argument
# of another dtype is a TypeError rather than a silent new specialisation.
f4, f8, i8 = types.float32, types.float64, types.int64
A1f4, A2f4 = (types.Array(f4, d, "A", readonly=True) for d in (1, 2))
A1f8, A2f8 = (types.Array(f8, d, "A", readonly=True) for d in (1, 2))
A1i4, A2i4 = (types.Array(types.int32, d, "A", readonly=True) for d in (1, 2))
A1i8 = types.Array(i8, 1, "A", readonly=True)
A1b1, A2b1 = (types.Array(types.boolean, d, "A", readonly=True) for d in (1, 2))
A3u1 = types.Array(types.uint8, 3, "A", readonly=True)


_KERNELS: list["_Kernel"] = []


class _Kernel:
    """A kernel compiled (or loaded from numba's on-disk cache, `cache=True`) for its one
    signature when any kernel is first called: importing perception costs nothing, and the
    first frame of a process loads all of them at once (about a second from the cache here;
    compiling, in a fresh checkout, half a minute), so no later frame pays for it."""

    def __init__(self, fn, signature):
        self.fn, self.signature, self.compiled = fn, signature, None
        self.__doc__, self.__name__ = fn.__doc__, fn.__name__
        _KERNELS.append(self)

    def __call__(self, *args):
        if self.compiled is None:
            load()
        return self.compiled(*args)


def load() -> None:
    """Compile (or load from the cache) every kernel now."""
    for k in _KERNELS:
        if k.compiled is None:
            k.compiled = njit([k.signature], cache=True, nogil=True)(k.fn)


def _kernel(*signature):
    return lambda fn: _Kernel(fn, signature)


@intrinsic
def _fma(typingctx, a, b, c):
    """a b + c rounded once (LLVM's fma: the CPU's fused multiply-add), float64."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)
    return sig, codegen


@_kernel(i8, i8, f8, f8, f8, f8, A2f8)
def world_rays(h, w, fx, cx, fy, cy, R):
    """scene.camera.world_rays' three (h, w) float32 images: the camera-frame direction
    d_C = ((u - cx) / fx, (v - cy) / fy, 1) of every pixel turned into the world frame, d_W = R
    d_C, in float64 and then rounded to float32. The NumPy it replaces, `camera_rays(u, v, K) @
    R.T`, is OpenBLAS's dgemm, whose kernel accumulates the three products with fused
    multiply-adds: fma(d_2, R[j, 2], fma(d_1, R[j, 1], d_0 R[j, 0])); so is this (the same
    float64 bits, measured on the 223 cameras of the generated and built-in bench frames)."""
    rx = np.empty((h, w), np.float32)
    ry = np.empty((h, w), np.float32)
    rz = np.empty((h, w), np.float32)
    for i in range(h):
        b = (i - cy) / fy
        for j in range(w):
            a = (j - cx) / fx
            rx[i, j] = np.float32(_fma(1.0, R[0, 2], _fma(b, R[0, 1], a * R[0, 0])))
            ry[i, j] = np.float32(_fma(1.0, R[1, 2], _fma(b, R[1, 1], a * R[1, 0])))
            rz[i, j] = np.float32(_fma(1.0, R[2, 2], _fma(b, R[2, 1], a * R[2, 0])))
    return rx, ry, rz


@_kernel(A2f4, A2b1, A2f4, A2f4, A2f4, f4, f4, f4, f4, f4, f4, f4, f4, f4, f4, f4, f4, f4)
def cloud_heights(depth, valid, rx, ry, rz, t0, t1, t2, nx, ny, nz, off, hmin, hmax, x0, x1, y0, y1):
    """The world point of every pixel (X, Y, Z = t + depth * ray), its height above the plane
    (((nx X + ny Y) + nz Z) + off) and the candidate mask: valid, min < height < max and
    inside the workspace rectangle [x0, x1] x [y0, y1]; plus the candidates' bounding rows
    and columns (rmin, rmax, cmin, cmax; rmin = -1 when there is none). All float32."""
    h, w = depth.shape
    X = np.empty((h, w), np.float32)
    Y = np.empty((h, w), np.float32)
    Z = np.empty((h, w), np.float32)
    hgt = np.empty((h, w), np.float32)
    ok = np.empty((h, w), np.bool_)
    rmin, rmax, cmin, cmax = -1, -1, w, -1
    for i in range(h):
        row_any = False
        for j in range(w):
            d = depth[i, j]
            x = t0 + d * rx[i, j]
            y = t1 + d * ry[i, j]
            z = t2 + d * rz[i, j]
            g = nx * x
            g += ny * y
            g += nz * z
            g += off
            X[i, j] = x
            Y[i, j] = y
            Z[i, j] = z
            hgt[i, j] = g
            o = valid[i, j] and g > hmin and g < hmax and x >= x0 and x <= x1 and y >= y0 and y <= y1
            ok[i, j] = o
            if o:
                row_any = True
                if j < cmin:
                    cmin = j
                if j > cmax:
                    cmax = j
        if row_any:
            if rmin < 0:
                rmin = i
            rmax = i
    return X, Y, Z, hgt, ok, rmin, rmax, cmin, cmax


@_kernel(A2b1, A2f4, A2f4, A2f4, A2f4, f4, f4)
def cluster_grid(cand, X, Y, Z, z, rel, absolute):
    """The clustering graph on the doubled grid (uint8, (2h - 1) x (2w - 1)): candidate pixels
    on the even cells, and between two 4-neighbouring candidates a join where their squared
    3-D distance ((dx^2 + dy^2) + dz^2) is below (rel z + abs)^2 of the left (upper) one."""
    h, w = cand.shape
    grid = np.zeros((2 * h - 1, 2 * w - 1), np.uint8)
    for i in range(h):
        for j in range(w):
            if not cand[i, j]:
                continue
            grid[2 * i, 2 * j] = 1
            t = z[i, j] * rel
            t += absolute
            t2 = t * t
            if j + 1 < w and cand[i, j + 1]:
                dx = X[i, j] - X[i, j + 1]
                dy = Y[i, j] - Y[i, j + 1]
                dz = Z[i, j] - Z[i, j + 1]
                s = dx * dx
                s += dy * dy
                s += dz * dz
                if s < t2:
                    grid[2 * i, 2 * j + 1] = 1
            if i + 1 < h and cand[i + 1, j]:
                dx = X[i, j] - X[i + 1, j]
                dy = Y[i, j] - Y[i + 1, j]
                dz = Z[i, j] - Z[i + 1, j]
                s = dx * dx
                s += dy * dy
                s += dz * dz
                if s < t2:
                    grid[2 * i + 1, 2 * j] = 1
    return grid


@_kernel(A2i4, i8, A2f4, A2f4, A2f4)
def label_sums(labels, n, X, Y, Z):
    """Per label 0..n: the pixel count and the float64 sums of X, Y, Z over its pixels, added
    in raster order (as np.bincount with weights does)."""
    cnt = np.zeros(n + 1, np.int64)
    sums = np.zeros((3, n + 1), np.float64)
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            lb = labels[i, j]
            if lb > 0:
                cnt[lb] += 1
                sums[0, lb] += np.float64(X[i, j])
                sums[1, lb] += np.float64(Y[i, j])
                sums[2, lb] += np.float64(Z[i, j])
    return cnt, sums


@_kernel(A2i4, A1i4, A2f4, A2f4, A2f4, A1f8, A1f8)
def relabel_plane_coords(seg, lut, X, Y, Z, e0, e1):
    """labels = lut[seg] (int32), and on the labelled pixels (labels > 0) the two float64
    coordinates along the table plane's basis rows e0, e1: ((x e_x + y e_y) + z e_z) with
    x, y, z the float32 world coordinates as float64 (0 elsewhere), as
    split.table_coordinates computes them on a mask."""
    h, w = seg.shape
    labels = np.empty((h, w), np.int32)
    u = np.zeros((h, w), np.float64)
    v = np.zeros((h, w), np.float64)
    for i in range(h):
        for j in range(w):
            lb = lut[seg[i, j]]
            labels[i, j] = lb
            if lb > 0:
                x = np.float64(X[i, j])
                y = np.float64(Y[i, j])
                z = np.float64(Z[i, j])
                u[i, j] = x * e0[0] + y * e0[1] + z * e0[2]
                v[i, j] = x * e1[0] + y * e1[1] + z * e1[2]
    return labels, u, v


@_kernel(A2i4, i8, A2f4, A2f4)
def object_depths(labels, n, z, height):
    """Per label 1..n (index i - 1): pixel count, median of z over its pixels (as np.median of
    a float32 array: the middle value, or for an even count the float32 mean of the two
    middle values) and the maximum of `height`."""
    cnt = np.zeros(n + 1, np.int64)
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            cnt[labels[i, j]] += 1
    start = np.zeros(n + 2, np.int64)
    for k in range(1, n + 1):
        start[k + 1] = start[k] + cnt[k]
    vals = np.empty(start[n + 1], np.float32)
    fill = start.copy()
    hmax = np.full(n, -np.inf, np.float32)
    for i in range(h):
        for j in range(w):
            lb = labels[i, j]
            if lb > 0:
                vals[fill[lb]] = z[i, j]
                fill[lb] += 1
                if height[i, j] > hmax[lb - 1]:
                    hmax[lb - 1] = height[i, j]
    med = np.full(n, np.nan, np.float32)
    for k in range(1, n + 1):
        m = cnt[k]
        if m == 0:
            continue
        g = vals[start[k]:start[k + 1]]
        half = m // 2
        p = np.partition(g, half)
        if m % 2 == 1:
            med[k - 1] = p[half]
        else:
            a = p[0]
            for q in range(1, half):
                if p[q] > a:
                    a = p[q]
            med[k - 1] = (a + p[half]) / np.float32(2.0)
    return cnt[1:], med, hmax


@_kernel(A2i4, i8)
def label_boxes(labels, n):
    """(n, 4) int64: per label 1..n (row i - 1) its first row, last row + 1, first column and
    last column + 1 (all -1 for a label without pixels): scipy.ndimage.find_objects'."""
    box = np.full((n, 4), -1, np.int64)
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            lb = labels[i, j] - 1
            if lb >= 0 and lb < n:
                if box[lb, 0] < 0:
                    box[lb, 0] = i
                    box[lb, 2] = j
                    box[lb, 3] = j + 1
                else:
                    if j < box[lb, 2]:
                        box[lb, 2] = j
                    if j + 1 > box[lb, 3]:
                        box[lb, 3] = j + 1
                box[lb, 1] = i + 1
    return box


def find_objects(labels: np.ndarray, n: int) -> list:
    """scipy.ndimage.find_objects(labels, max_label=n), the same list (per label 1..n its
    bounding (row, column) slices, or None), from one compiled pass over int32 labels."""
    if labels.dtype != np.int32 or labels.ndim != 2:
        import scipy.ndimage as ndi

        return ndi.find_objects(labels, max_label=n)
    if n < 1:                           # (as scipy: every label then)
        n = int(labels.max()) if labels.size else 0
    return [None if r0 < 0 else (slice(int(r0), int(r1)), slice(int(c0), int(c1)))
            for r0, r1, c0, c1 in label_boxes(labels, int(n)).tolist()]


@_kernel(A2i4, A2f4, A2b1)
def grow_once(labels, z, passable):
    """occlusion.bridge_gaps' one step: every pixel without a label that is `passable` takes
    the label and the depth of the first of its 4-neighbours up, down, left, right (in the
    image) that has one; (labels, depths) copies."""
    h, w = labels.shape
    out = labels.copy()
    oz = z.copy()
    for i in range(h):
        for j in range(w):
            if labels[i, j] != 0 or not passable[i, j]:
                continue
            if i > 0 and labels[i - 1, j] > 0:
                out[i, j] = labels[i - 1, j]
                oz[i, j] = z[i - 1, j]
            elif i + 1 < h and labels[i + 1, j] > 0:
                out[i, j] = labels[i + 1, j]
                oz[i, j] = z[i + 1, j]
            elif j > 0 and labels[i, j - 1] > 0:
                out[i, j] = labels[i, j - 1]
                oz[i, j] = z[i, j - 1]
            elif j + 1 < w and labels[i, j + 1] > 0:
                out[i, j] = labels[i, j + 1]
                oz[i, j] = z[i, j + 1]
    return out, oz


_DY = np.array([-1, -1, -1, 0, 0, 1, 1, 1], np.int64)      # occlusion.OFFSETS, in its order
_DX = np.array([-1, 0, 1, -1, 1, -1, 0, 1], np.int64)


@_kernel(A2i4, A1i8, i8, A2f4, i8)
def occlusion_pairs(labels, edge, n, depth, inward_px):
    """occlusion.occlusion_stats' tables for labels 1..n (index i - 1) from its edge pixels
    (`edge`: their flat indices, the pixels with an 8-neighbour of another label, outside the
    image counting as 0): TOT (n,), touch (n, n) (the pixels of i with an 8-neighbour of label
    a, each pixel once per a), and per touching pair (i, a) the median of the finite depths
    (as float64) of i's pixels touching a (n, n; NaN: none): the middle of the group's depths
    sorted ascending, or the mean of the middle two. With `inward_px` > 0 also the medians
    `inward_px` pixels into i away from a, along the first of the 8 offsets that reaches a (the
    edge pixel's own depth where that pixel is outside the image, not of label i or not
    finite); NaN otherwise. Labels above n are skipped."""
    h, w = labels.shape
    tot = np.zeros(n, np.int64)
    touch = np.zeros((n, n), np.int64)
    m = len(edge)
    # each edge pixel's distinct neighbouring labels (at most 8) and the first offset to each
    nbs = np.zeros((m, 8), np.int64)
    nqs = np.zeros((m, 8), np.int64)
    cnts = np.zeros(m, np.int64)
    for e in range(m):
        i = edge[e] // w
        j = edge[e] % w
        lb = labels[i, j]
        if lb <= 0 or lb > n:
            continue
        tot[lb - 1] += 1
        cnt = 0
        for q in range(8):
            y = i + _DY[q]
            x = j + _DX[q]
            if y < 0 or y >= h or x < 0 or x >= w:
                continue
            a = labels[y, x]
            if a != lb and a > 0 and a <= n:
                dup = False
                for t in range(cnt):
                    if nbs[e, t] == a:
                        dup = True
                        break
                if not dup:
                    nbs[e, cnt] = a
                    nqs[e, cnt] = q
                    cnt += 1
                    touch[lb - 1, a - 1] += 1
        cnts[e] = cnt
    start = np.zeros(n * n + 1, np.int64)
    for p in range(n * n):
        start[p + 1] = start[p] + touch[p // n, p % n]
    fill = start[:-1].copy()
    ze = np.empty(start[n * n], np.float64)
    zi = np.empty(start[n * n], np.float64)
    for e in range(m):
        if cnts[e] == 0:
            continue
        i = edge[e] // w
        j = edge[e] % w
        lb = labels[i, j]
        z0 = np.float64(depth[i, j])
        for t in range(cnts[e]):
            p = (lb - 1) * n + (nbs[e, t] - 1)
            k = fill[p]
            fill[p] += 1
            ze[k] = z0
            zz = z0
            if inward_px > 0:
                y = i - inward_px * _DY[nqs[e, t]]
                x = j - inward_px * _DX[nqs[e, t]]
                if y >= 0 and y < h and x >= 0 and x < w and labels[y, x] == lb:
                    d = np.float64(depth[y, x])
                    if np.isfinite(d):
                        zz = d
            zi[k] = zz
    med = np.full((n, n), np.nan)
    inner = np.full((n, n), np.nan)
    for p in range(n * n):
        s0, s1 = start[p], start[p + 1]
        if s1 == s0:
            continue
        for which in range(2 if inward_px > 0 else 1):
            g = np.sort(ze[s0:s1] if which == 0 else zi[s0:s1])   # (non-finite depths last: inf, NaN)
            c = 0
            for v in g:
                if np.isfinite(v):
                    c += 1
            if c == 0:
                continue
            hi = g[c // 2]
            md = hi if c % 2 == 1 else (g[max(c // 2 - 1, 0)] + hi) / 2
            if which == 0:
                med[p // n, p % n] = md
            else:
                inner[p // n, p % n] = md
    return tot, touch, med, inner


@_kernel(A2i4, i8, A2f8, A2f8)
def label_extents(labels, n, u, v):
    """(4, n) float64: per label 1..n (column i - 1) the minimum and maximum of u and of v over
    its pixels (umin, umax, vmin, vmax; +inf / -inf for a label without pixels)."""
    ext = np.empty((4, n), np.float64)
    ext[0, :] = np.inf
    ext[1, :] = -np.inf
    ext[2, :] = np.inf
    ext[3, :] = -np.inf
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            lb = labels[i, j] - 1
            if lb >= 0:
                a = u[i, j]
                b = v[i, j]
                if a < ext[0, lb]:
                    ext[0, lb] = a
                if a > ext[1, lb]:
                    ext[1, lb] = a
                if b < ext[2, lb]:
                    ext[2, lb] = b
                if b > ext[3, lb]:
                    ext[3, lb] = b
    return ext


@_kernel(A2f4, A2f4, A2f4, A1i8, A1i8, f8, f8, f8, f8)
def depth_along(rx, ry, rz, r, c, n0, n1, n2, num):
    """Camera depth (float32) where the rays of pixels (r, c) meet the plane n . p + offset = 0
    (`num` = -(n . t + offset), float64): num / d with d = ((n0 rx + n1 ry) + n2 rz) in float64,
    inf where d >= 0 or the depth is not positive (depthfilter.TableView.depth_along)."""
    out = np.empty(len(r), np.float32)
    for k in range(len(r)):
        i, j = r[k], c[k]
        d = n0 * np.float64(rx[i, j])
        d += n1 * np.float64(ry[i, j])
        d += n2 * np.float64(rz[i, j])
        out[k] = np.inf
        if d < 0:
            z = num / d
            if z > 0:
                out[k] = np.float32(z)
    return out


@_kernel(A2b1, A1i8, A1i8, i8)
def nearest_rows(valid, r, c, reach):
    """depthfilter.nearest_valid_rows pixel by pixel: for each (r, c) the nearest row above
    (below) in its column, at most `reach` rows away, where `valid` holds, and whether there
    is one (when not, the row is the pixel's neighbour, clipped to the image)."""
    h = valid.shape[0]
    m = len(r)
    above = np.empty(m, np.int64)
    below = np.empty(m, np.int64)
    ok_above = np.zeros(m, np.bool_)
    ok_below = np.zeros(m, np.bool_)
    for k in range(m):
        ri, ci = r[k], c[k]
        above[k] = max(ri - 1, 0)
        for s in range(1, reach + 1):
            rr = ri - s
            if rr < 0:
                break
            if valid[rr, ci]:
                above[k] = rr
                ok_above[k] = True
                break
        below[k] = min(ri + 1, h - 1)
        for s in range(1, reach + 1):
            rr = ri + s
            if rr >= h:
                break
            if valid[rr, ci]:
                below[k] = rr
                ok_below[k] = True
                break
    return above, ok_above, below, ok_below


@_kernel(A2f4, A2f4, A1f4)
def weighted_distance(px, ref, wgt):
    """np.linalg.norm((px - ref) * wgt, axis=1) for float32 px (N, 3), ref (N, 3) and wgt (3,):
    the square root of ((x0^2 + x1^2) + x2^2) in float32 (ref (1, 3): the same row for all)."""
    m = px.shape[0]
    one = ref.shape[0] == 1
    out = np.empty(m, np.float32)
    for k in range(m):
        q = 0 if one else k
        a = (px[k, 0] - ref[q, 0]) * wgt[0]
        b = (px[k, 1] - ref[q, 1]) * wgt[1]
        e = (px[k, 2] - ref[q, 2]) * wgt[2]
        s = a * a
        s += b * b
        s += e * e
        out[k] = np.sqrt(s)
    return out


@_kernel(A2f4, A2f4, A1f4, f4)
def inlier_counts(Q, N, O, threshold):
    """(M,) int64: for each plane (N[j], O[j]) how many points Q (P, 3) lie within `threshold`
    of it, |((nx x + ny y) + nz z) + o| < threshold, all float32 (cloud._inlier_counts)."""
    m = N.shape[0]
    p = Q.shape[0]
    out = np.zeros(m, np.int64)
    for j in range(m):
        a, b, c, o = N[j, 0], N[j, 1], N[j, 2], O[j]
        k = 0
        for i in range(p):
            d = a * Q[i, 0]
            d += b * Q[i, 1]
            d += c * Q[i, 2]
            d += o
            if abs(d) < threshold:
                k += 1
        out[j] = k
    return out


@_kernel(A2f4, A2b1, i8, f4)
def second_differences(depth, valid, step, limit):
    """Along every `step`-th row, |a - 2 b + c| (float32) of each run of three valid pixels
    (a, b, c): (how many there are, those below `limit`) (depthfilter.noise_level)."""
    h, w = depth.shape
    out = np.empty(((h + step - 1) // step) * max(w - 2, 0), np.float32)
    total = 0
    k = 0
    two = np.float32(2.0)
    for i in range(0, h, step):
        for j in range(w - 2):
            if valid[i, j] and valid[i, j + 1] and valid[i, j + 2]:
                total += 1
                t = depth[i, j] - two * depth[i, j + 1]
                t += depth[i, j + 2]
                t = abs(t)
                if t < limit:
                    out[k] = t
                    k += 1
    return total, out[:k]


@_kernel(A2b1, i8)
def missing_runs(valid, max_run):
    """The runs of missing (not `valid`) pixels along the rows that have a pixel on both sides
    (they touch neither image border) and are at most `max_run` long, in raster order:
    (row, first column, last column), int64 (depthfilter.fill_holes)."""
    h, w = valid.shape
    n = 0
    for i in range(h):                      # count the runs' starts first: one allocation
        prev = True
        for j in range(w):
            v = valid[i, j]
            if prev and not v and j > 0:
                n += 1
            prev = v
    row = np.empty(n, np.int64)
    c0 = np.empty(n, np.int64)
    c1 = np.empty(n, np.int64)
    k = 0
    for i in range(h):
        s = -1
        for j in range(w):
            if not valid[i, j]:
                if s < 0:
                    s = j
            elif s >= 0:
                if s > 0 and j - s <= max_run:
                    row[k] = i
                    c0[k] = s
                    c1[k] = j - 1
                    k += 1
                s = -1
    return row[:k], c0[:k], c1[:k]
