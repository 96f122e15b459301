"""The optimised routines of perception against straightforward references (same results:
equal bits, or equal integers), on random inputs. Speed itself is measured by
`dishbot bench perception`, never here."""

import dataclasses

import numpy as np
import pytest

from scene.perception.cloud import fit_table_plane
from scene.perception.depthfilter import nearest_valid_rows
from scene.perception.occlusion import OFFSETS, occlusion_stats
from scene.perception.perceive import _centroids
from scene.perception.split import table_coordinates


def _nearest_reference(valid, r, c, reach):
    """Pixel by pixel: the first row with `valid` above (below), at most `reach` rows away."""
    h = valid.shape[0]
    out = []
    for step in (-1, 1):
        rows, ok = [], []
        for ri, ci in zip(r, c):
            found = None
            for k in range(1, reach + 1):
                rr = ri + step * k
                if 0 <= rr < h and valid[rr, ci]:
                    found = rr
                    break
            ok.append(found is not None)
            rows.append(found if found is not None else min(max(ri + step, 0), h - 1))
        out.append((np.array(rows), np.array(ok, bool)))
    return out


@pytest.mark.parametrize("density", [0.05, 0.3, 0.9])
def test_nearest_valid_rows_equals_a_pixel_by_pixel_search(density):
    rng = np.random.default_rng(int(density * 100))
    h, w = 60, 40
    valid = rng.random((h, w)) < density
    r = np.r_[0, h - 1, rng.integers(0, h, 200)]      # the first and last rows included
    c = np.r_[3, 5, rng.integers(0, w, 200)]
    for reach in (1, 4, 64):
        got = nearest_valid_rows(valid, r, c, reach)
        ref = _nearest_reference(valid, r, c, reach)
        for (rows, ok), (rows_ref, ok_ref) in zip(got, ref):
            assert np.array_equal(ok, ok_ref)
            assert np.array_equal(rows, rows_ref)


def test_nearest_valid_rows_of_no_pixels_is_empty():
    valid = np.ones((5, 5), bool)
    (a, oka), (b, okb) = nearest_valid_rows(valid, np.zeros(0, int), np.zeros(0, int), 3)
    assert len(a) == len(b) == len(oka) == len(okb) == 0


def test_table_coordinates_on_a_mask_equal_the_full_computation_there():
    rng = np.random.default_rng(1)
    xyz = tuple(rng.normal(size=(30, 50)).astype(np.float32) for _ in range(3))
    basis = np.array([[0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    mask = rng.random((30, 50)) < 0.4
    full = table_coordinates(np.stack(xyz, axis=-1), basis)
    part = table_coordinates(xyz, basis, mask)
    for f, p in zip(full, part):
        assert np.array_equal(f[mask], p[mask])        # bit for bit
        assert not p[~mask].any()


def test_centroids_from_coordinate_images_equal_those_from_the_stacked_cloud():
    rng = np.random.default_rng(2)
    xyz = tuple(rng.normal(size=(20, 30)).astype(np.float32) for _ in range(3))
    labels = rng.integers(0, 4, size=(20, 30)).astype(np.int32)
    assert np.array_equal(_centroids(labels, 3, xyz), _centroids(labels, 3, np.stack(xyz, axis=-1)))
    mean1 = np.mean([p[labels == 1] for p in xyz], axis=1)
    assert np.allclose(_centroids(labels, 3, xyz)[0], mean1, atol=1e-6)


def _tot_touch_reference(labels, n):
    """TOT and touching counts by looping over every pixel and its 8 neighbours."""
    h, w = labels.shape
    tot = np.zeros(n, int)
    touch = np.zeros((n, n), int)
    for y in range(h):
        for x in range(w):
            i = labels[y, x]
            if i == 0:
                continue
            nbrs = [labels[y + dy, x + dx] if 0 <= y + dy < h and 0 <= x + dx < w else 0 for dy, dx in OFFSETS]
            if any(v != i for v in nbrs):
                tot[i - 1] += 1
            for a in set(nbrs) - {0, i}:
                touch[i - 1, a - 1] += 1
    return tot, touch


@pytest.mark.parametrize("n", [3, 300])          # uint8 labels, and uint16 above 255
def test_occlusion_stats_equal_a_pixel_loop(n):
    rng = np.random.default_rng(n)
    h, w = 40, 60
    labels = np.zeros((h, w), np.int32)
    for i in range(1, n + 1):                      # random blocks, later ones over earlier ones
        y, x = rng.integers(0, h - 2), rng.integers(0, w - 2)
        labels[y:y + rng.integers(2, 12), x:x + rng.integers(2, 12)] = i
    st = occlusion_stats(labels, n, rng.random((h, w)))
    tot, touch = _tot_touch_reference(labels, n)
    assert np.array_equal(st.tot, tot)
    assert np.array_equal(st.touch, touch)


def test_ransac_finds_the_plane_among_outliers():
    rng = np.random.default_rng(3)
    table = np.c_[rng.uniform(0, 1, (3000, 2)), 0.75 + rng.normal(0, 0.001, 3000)]
    clutter = rng.uniform([0, 0, 0.76], [1, 1, 0.9], (1000, 3))
    plane = fit_table_plane(np.r_[table, clutter], np.random.default_rng(0), threshold=0.006,
                            iterations=256, max_tilt_deg=20)
    assert plane is not None and plane.normal[2] > 0.999
    assert abs(plane.offset + 0.75) < 0.002
    assert 2900 <= plane.inliers <= 3100


def _nearer_reference(labels, n, depth, margin):
    """nearer[i, a] by np.median over each pair's touching pixels (finite depths only)."""
    h, w = labels.shape
    pix = {}
    for y in range(h):
        for x in range(w):
            i = labels[y, x]
            if i == 0:
                continue
            nbrs = {labels[y + dy, x + dx] for dy, dx in OFFSETS if 0 <= y + dy < h and 0 <= x + dx < w}
            for a in nbrs - {0, i}:
                pix.setdefault((i - 1, a - 1), []).append(float(depth[y, x]))
    med = np.full((n, n), np.nan)
    for (i, a), vals in pix.items():
        vals = np.array(vals)[np.isfinite(vals)]
        if len(vals):
            med[i, a] = np.median(vals)
    with np.errstate(invalid="ignore"):
        return (med.T < med - margin) & ~np.isnan(med) & ~np.isnan(med.T), med


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_occlusion_nearer_equals_per_pair_medians(seed):
    """The vectorised per-pair medians (odd and even counts, ties, infinite depths) decide
    `nearer` as np.median over each pair's pixels does."""
    rng = np.random.default_rng(seed)
    h, w, n = 30, 40, 12
    labels = np.zeros((h, w), np.int32)
    for i in range(1, n + 1):
        y, x = rng.integers(0, h - 2), rng.integers(0, w - 2)
        labels[y:y + rng.integers(2, 10), x:x + rng.integers(2, 10)] = i
    depth = np.round(rng.uniform(0.5, 1.5, (h, w)), 2)     # ties
    depth[rng.random((h, w)) < 0.1] = np.inf
    st = occlusion_stats(labels, n, depth, margin=0.01)
    nearer, _ = _nearer_reference(labels, n, depth, 0.01)
    assert np.array_equal(st.nearer, nearer & (st.touch > 0))
    assert np.array_equal(st.tou, np.where(st.nearer, st.touch, 0))


def test_occlusion_ratios_equal_the_one_at_a_time_ratio():
    rng = np.random.default_rng(5)
    labels = np.zeros((40, 60), np.int32)
    for i in range(1, 9):
        y, x = rng.integers(0, 38), rng.integers(0, 58)
        labels[y:y + rng.integers(2, 14), x:x + rng.integers(2, 14)] = i
    st = occlusion_stats(labels, 8, rng.random((40, 60)))
    assert st.ratios().tobytes() == np.array([st.ratio(i) for i in range(8)]).tobytes()


def test_table_depth_along_rays_equals_the_two_dimensional_indexing():
    from scene.perception.cloud import Plane
    from scene.perception.depthfilter import TableView

    rng = np.random.default_rng(7)
    h, w = 20, 30
    rays = tuple(rng.normal(size=(h, w)).astype(np.float32) for _ in range(3))
    plane = Plane(np.array([0.05, -0.02, 0.9985]) / np.linalg.norm([0.05, -0.02, 0.9985]), -0.75, 0)
    tv = TableView(plane, rays, np.array([0.1, 0.2, 1.6], np.float32), None)
    r, c = rng.integers(0, h, 300), rng.integers(0, w, 300)
    n = plane.normal
    d = n[0] * rays[0][r, c] + n[1] * rays[1][r, c] + n[2] * rays[2][r, c]
    num = -(float(n @ tv.t_C) + plane.offset)
    with np.errstate(divide="ignore", invalid="ignore"):
        ref = np.where((d < 0) & (num / d > 0), num / d, np.inf).astype(np.float32)
    assert tv.depth_along(r, c).tobytes() == ref.tobytes()


def test_ransac_scores_equal_the_written_out_formula():
    """The in-place scoring counts exactly what the written-out float32 formula counts."""
    from scene.perception.cloud import _inlier_counts

    rng = np.random.default_rng(11)
    P = np.r_[np.c_[rng.uniform(0, 1, (2000, 2)), 0.75 + rng.normal(0, 0.004, 2000)],
              rng.uniform([0, 0, 0.7], [1, 1, 0.9], (800, 3))].astype(np.float32)
    N = rng.normal([0, 0, 1], 0.05, (200, 3))
    N = (N / np.linalg.norm(N, axis=1)[:, None]).astype(np.float32)
    O = (-0.75 + rng.normal(0, 0.003, 200)).astype(np.float32)
    ref = np.count_nonzero(np.abs(P[:, 0:1] * N[None, :, 0] + P[:, 1:2] * N[None, :, 1]
                                  + P[:, 2:3] * N[None, :, 2] + O[None, :]) < 0.006, axis=0)
    got = _inlier_counts(P, N, O, 0.006)
    assert np.array_equal(got, ref) and ref.min() > 0 and ref.max() < len(P)


def test_split_touching_with_the_callers_slices_equals_its_own():
    """Two touching discs (split) and a lone one (not): passing the caller's find_objects
    slices gives the same labels, and an unsplit segment comes back unchanged."""
    import scipy.ndimage as ndi

    from scene.perception.params import PerceptionParams
    from scene.perception.split import split_touching

    h, w, px = 120, 200, 0.002                     # a top view: 2 mm per pixel
    yy, xx = np.mgrid[0:h, 0:w]
    X, Y = (xx * px).astype(np.float32), (yy * px).astype(np.float32)
    Z = np.full((h, w), 0.8, np.float32)
    pair = ((xx - 40) ** 2 + (yy - 60) ** 2 <= 20 ** 2) | ((xx - 79) ** 2 + (yy - 60) ** 2 <= 20 ** 2)
    lone = (xx - 150) ** 2 + (yy - 60) ** 2 <= 20 ** 2
    labels = np.zeros((h, w), np.int32)
    labels[pair], labels[lone] = 1, 2
    basis = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    params = PerceptionParams()
    own = split_touching(labels, 2, (X, Y, Z), basis, params)
    given = split_touching(labels, 2, (X, Y, Z), basis, params, slices=ndi.find_objects(labels, max_label=2))
    assert own[1] == given[1] == 3
    assert np.array_equal(own[0], given[0])
    alone = labels * (labels == 2) // 2
    out, n = split_touching(alone, 1, (X, Y, Z), basis, params, slices=ndi.find_objects(alone, max_label=1))
    assert n == 1 and np.array_equal(out, alone)


# ---- the compiled kernels (scene/perception/kernels.py) against the NumPy they replaced -----
# Each kernel's inputs are recorded while perception runs on noisy frames (ray-cast scenes
# through the Kinect model: shadows, grazing holes, quantised noisy depth), and its output is
# compared bit for bit with the NumPy code it replaced, run on the same inputs.

def _noisy_frames():
    from scene.perception.synthetic import Box, Cylinder, render
    from scene.scenario import KinectSpec
    from scene.sensor import KinectSensor

    cam = dict(eye=(1.0, 0.0, 0.55), target=(0.6, 0.0, 0.0), fov_y_deg=43.0)
    scenes = [
        [Cylinder("front", 0.62, 0.0), Cylinder("back", 0.51, 0.02, dirt_towards=0.0),
         Cylinder("side", 0.50, -0.22, dirt_towards=0.0), Cylinder("hidden", 0.45, 0.20, dirt_towards=np.pi)],
        [Cylinder("a", 0.55, -0.04), Cylinder("b", 0.55, 0.0405, dirt_towards=0.0),       # touching
         Box("box", (0.40, 0.12, 0.0), (0.48, 0.22, 0.06))],
        # thin red posts far behind a cup, partly in its projector shadow with the table on
        # the shadow's left: the hidden-object search (nearest_rows)
        [Cylinder("near", 0.65, 0.0), Cylinder("post", 0.35, 0.04, radius=0.012, height=0.06, colour=(200, 60, 60)),
         Cylinder("post2", 0.35, -0.06, radius=0.012, height=0.06, colour=(200, 60, 60))],
    ]
    out = []
    for i, objs in enumerate(scenes):
        f = render(objs, **cam)
        for seed in (0, 1):
            rgb, depth = KinectSensor(KinectSpec(), seed=seed).apply(f.rgb, f.depth, f.K, 0.0)
            out.append(dataclasses.replace(f, rgb=rgb, depth=depth))
    return out


def _ref_cloud_heights(depth, valid, rx, ry, rz, t0, t1, t2, nx, ny, nz, off, hmin, hmax, x0, x1, y0, y1):
    X, Y, Z = t0 + depth * rx, t1 + depth * ry, t2 + depth * rz
    hgt = nx * X
    hgt += ny * Y
    hgt += nz * Z
    hgt += off
    ok = valid & (hgt > hmin) & (hgt < hmax) & (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)
    rows, cols = np.flatnonzero(ok.any(axis=1)), np.flatnonzero(ok.any(axis=0))
    b = (rows[0], rows[-1], cols[0], cols[-1]) if len(rows) else (-1, -1, ok.shape[1], -1)
    return (X, Y, Z, hgt, ok) + b


def _ref_cluster_grid(cand, X, Y, Z, z, rel, absolute):
    h, w = cand.shape
    thr = np.where(cand, z, np.float32(0.0)) * rel + absolute
    thr2 = thr * thr

    def d2(a, b):
        return (X[a] - X[b]) ** 2 + (Y[a] - Y[b]) ** 2 + (Z[a] - Z[b]) ** 2

    L, R = (slice(None), slice(0, w - 1)), (slice(None), slice(1, w))
    U, D = (slice(0, h - 1), slice(None)), (slice(1, h), slice(None))
    grid = np.zeros((2 * h - 1, 2 * w - 1), np.uint8)
    grid[::2, ::2] = cand
    grid[::2, 1::2] = (d2(L, R) < thr2[L]) & cand[L] & cand[R]
    grid[1::2, ::2] = (d2(U, D) < thr2[U]) & cand[U] & cand[D]
    return grid


def _ref_label_sums(labels, n, X, Y, Z):
    m = labels > 0
    return (np.bincount(labels[m], minlength=n + 1),
            np.stack([np.bincount(labels[m], weights=c[m], minlength=n + 1) for c in (X, Y, Z)]))


def _ref_relabel_plane_coords(seg, lut, X, Y, Z, e0, e1):
    labels = lut[seg]
    return (labels,) + table_coordinates((X, Y, Z), np.stack([e0, e1]), labels > 0)


def _ref_object_depths(labels, n, z, height):
    masks = [labels == i for i in range(1, n + 1)]
    return (np.array([m.sum() for m in masks]), np.array([np.median(z[m]) for m in masks], np.float32),
            np.array([np.max(height[m]) for m in masks], np.float32))


def _ref_label_boxes(labels, n):
    import scipy.ndimage as ndi

    return np.array([[-1] * 4 if sl is None else [sl[0].start, sl[0].stop, sl[1].start, sl[1].stop]
                     for sl in ndi.find_objects(labels, max_label=n)], np.int64).reshape(-1, 4)


def _ref_label_extents(labels, n, u, v):
    return np.array([[f(c[labels == i]) for i in range(1, n + 1)] for c in (u, v) for f in (np.min, np.max)])


def _ref_depth_along(rx, ry, rz, r, c, n0, n1, n2, num):
    d = n0 * rx[r, c] + n1 * ry[r, c] + n2 * rz[r, c]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = num / d
    return np.where((d < 0) & (z > 0), z, np.inf).astype(np.float32)


def _ref_weighted_distance(px, ref, wgt):
    return np.linalg.norm((px - ref) * wgt, axis=1)


def _ref_inlier_counts(Q, N, O, threshold):
    from scene.perception.cloud import _inlier_counts

    return _inlier_counts(Q, N, O, threshold)


def _ref_second_differences(depth, valid, step, limit):
    depth, valid = depth[::step], valid[::step]
    a, b, c = depth[:, :-2], depth[:, 1:-1], depth[:, 2:]
    ok = valid[:, :-2] & valid[:, 1:-1] & valid[:, 2:]
    d2 = np.abs(a[ok] - 2 * b[ok] + c[ok])
    return len(d2), np.sort(d2[d2 < limit])       # (the kernel's order differs; the median does not)


def _ref_missing_runs(valid, max_run):
    w = valid.shape[1]
    miss = np.flatnonzero(~valid.reshape(-1))
    new = np.ones(len(miss), bool)
    new[1:] = (np.diff(miss) != 1) | (miss[1:] % w == 0)
    first = np.flatnonzero(new)
    last = np.r_[first[1:], len(miss)] - 1
    row, c0, c1 = miss[first] // w, miss[first] % w, miss[last] % w
    keep = (c0 > 0) & (c1 < w - 1) & (c1 - c0 + 1 <= max_run)
    return row[keep], c0[keep], c1[keep]


def _ref_nearest_rows(valid, r, c, reach):
    (a, oka), (b, okb) = _nearest_reference(valid, r, c, reach)
    return a, oka, b, okb


KERNEL_REFERENCES = {
    "nearest_rows": _ref_nearest_rows,
    "cloud_heights": _ref_cloud_heights, "cluster_grid": _ref_cluster_grid, "label_sums": _ref_label_sums,
    "relabel_plane_coords": _ref_relabel_plane_coords,
    "object_depths": _ref_object_depths, "label_extents": _ref_label_extents, "label_boxes": _ref_label_boxes, "depth_along": _ref_depth_along,
    "weighted_distance": _ref_weighted_distance, "inlier_counts": _ref_inlier_counts,
    "second_differences": _ref_second_differences, "missing_runs": _ref_missing_runs,
}


@pytest.fixture(scope="module")
def kernel_calls():
    """Every kernel call (name, inputs, output) while perception runs on the noisy frames."""
    from scene.perception import kernels, perceive

    calls = []
    saved = {name: getattr(kernels, name) for name in KERNEL_REFERENCES}

    def spy(name, fn):
        def call(*args):
            def copy(xs):     # (the callers change some outputs in place)
                return [x.copy() if isinstance(x, np.ndarray) else x for x in xs]

            out = fn(*args)
            calls.append((name, copy(args), tuple(copy(out)) if isinstance(out, tuple) else out.copy()))
            return out
        return call

    try:
        for name, fn in saved.items():
            setattr(kernels, name, spy(name, fn))
        for frame in _noisy_frames():
            assert perceive(frame).objects
    finally:
        for name, fn in saved.items():
            setattr(kernels, name, fn)
    return calls


def _same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype.kind == b.dtype.kind
    if a.dtype.kind == "f":
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    else:
        assert np.array_equal(a, b)


@pytest.mark.parametrize("name", sorted(KERNEL_REFERENCES))
def test_kernel_equals_the_numpy_it_replaced_on_noisy_frames(kernel_calls, name):
    mine = [(args, out) for n, args, out in kernel_calls if n == name]
    assert mine, f"{name} was never called"
    for args, out in mine:
        ref = KERNEL_REFERENCES[name](*args)
        if name == "second_differences":
            out = (out[0], np.sort(out[1]))
        if name == "label_sums":
            out = (out[0], out[1])
        for got, want in zip(out if isinstance(out, tuple) else (out,), ref if isinstance(ref, tuple) else (ref,)):
            _same_bits(got, want)


def test_the_noisy_frames_exercise_the_kernels_paths(kernel_calls):
    """The frames have shadows filled from the colour image, hidden pixels searched for, a
    touching pair, and medians of even and odd pixel counts: the comparisons above mean something."""
    names = [n for n, _, _ in kernel_calls]
    assert names.count("nearest_rows") >= 1 and names.count("depth_along") >= 4
    counts = np.concatenate([out[0] for n, _, out in kernel_calls if n == "object_depths"])
    assert (counts % 2 == 0).any() and (counts % 2 == 1).any()
    assert sum(len(out[0]) for n, _, out in kernel_calls if n == "missing_runs") > 100


def test_object_depths_median_of_even_and_odd_counts_equals_numpy():
    from scene.perception import kernels

    rng = np.random.default_rng(5)
    labels = rng.integers(0, 6, size=(40, 50)).astype(np.int32)
    z = rng.choice(np.float32([0.5, 0.75, 0.7500001, 1.25, 3.0]), size=(40, 50))   # ties and neighbours
    height = rng.random((40, 50), dtype=np.float32)
    for got, want in zip(kernels.object_depths(labels, 5, z, height), _ref_object_depths(labels, 5, z, height)):
        _same_bits(got, want)


def test_noise_level_equals_the_numpy_median_formula(kernel_calls):
    from scene.perception.depthfilter import noise_level

    for n, args, out in kernel_calls:
        if n == "second_differences":
            depth, valid = args[0], args[1]
            total, d2 = _ref_second_differences(depth, valid, 8, 0.02)
            ref = float(1.4826 * np.median(d2) / np.sqrt(6.0)) if total >= 50 and len(d2) else 0.0
            assert noise_level(depth, valid) == ref and ref > 0


def test_world_rays_equal_the_numpy_matrix_product():
    """scene.camera.world_rays (compiled, kernels.world_rays) against the NumPy it replaced,
    `camera_rays(u, v, K) @ R.T` in float64 rounded to float32, bit for bit, for cameras
    looking down at several angles and rolled."""
    from scene.camera import _RAY_CACHE, camera_pose, camera_rays, intrinsics, world_rays

    rng = np.random.default_rng(7)
    for k in range(6):
        eye = (1.0 + rng.normal(0, 0.2), rng.normal(0, 0.3), 0.4 + rng.random() * 0.5)
        X_WC = camera_pose(eye, (0.55 + rng.normal(0, 0.05), rng.normal(0, 0.05), 0.0))
        if k % 2:                                   # rolled about its axis
            a = rng.normal(0, 0.1)
            roll = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
            X_WC[:3, :3] = X_WC[:3, :3] @ roll
        h, w = (480, 640) if k < 3 else (97, 131)
        K = intrinsics(w, h, 43.0 + k)
        _RAY_CACHE.clear()
        got = world_rays((h, w), K, X_WC)
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        ref = camera_rays(u, v, K) @ X_WC[:3, :3].T
        for j in range(3):
            _same_bits(got[j], np.ascontiguousarray(ref[..., j], dtype=np.float32))


def test_lab_of_one_image_row_equals_the_column_image_conversion():
    """dirt.lab converts its N pixels as one image row; OpenCV's conversion of an N x 1 image
    (what it did before, 5-7 times slower) gives the same bytes (checked once on all 2^24
    colours; here on random ones, odd counts included for the vector loops' tails)."""
    import cv2

    from scene.perception.dirt import lab

    rng = np.random.default_rng(11)
    for n in (1, 3, 7, 17, 33, 1001, 40000):
        px = rng.integers(0, 256, (n, 3), dtype=np.uint8)
        ref = cv2.cvtColor(px.reshape(-1, 1, 3), cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float32)
        ref[:, 0] *= 100.0 / 255.0
        ref[:, 1:] -= 128.0
        _same_bits(lab(px), ref)


def test_kind_codes_by_look_up_equal_the_formula_on_lab():
    """shape.kind_codes (a look-up on OpenCV's Lab bytes) against the formula it tabulates,
    `lab_kind_codes(lab(rgb))` (checked once on all 2^24 colours; here on random ones and on
    greys, whose lightness alone decides)."""
    from scene.perception.dirt import lab
    from scene.perception.shape import kind_codes, lab_kind_codes

    rng = np.random.default_rng(12)
    px = np.concatenate([rng.integers(0, 256, (200000, 3), dtype=np.uint8),
                         np.repeat(np.arange(256, dtype=np.uint8), 3).reshape(-1, 3)])
    codes = kind_codes(px)
    assert codes.dtype == np.int8 and np.array_equal(codes, lab_kind_codes(lab(px)))
    assert set(np.unique(codes)) == {0, 1, 2, 3, 4}
    assert len(kind_codes(np.zeros((0, 3), np.uint8))) == 0


def test_find_objects_equals_scipys():
    """kernels.find_objects against scipy.ndimage.find_objects: labels absent, labels above n
    (ignored), a label at the image's corners, and other integer types (scipy's then)."""
    import scipy.ndimage as ndi

    from scene.perception import kernels

    rng = np.random.default_rng(13)
    for trial in range(20):
        labels = rng.integers(0, 7, size=(rng.integers(1, 40), rng.integers(1, 40))).astype(np.int32)
        labels[labels == 3] = 0                                 # one label absent
        for n in (0, 1, 5, 6, 9):
            assert kernels.find_objects(labels, n) == ndi.find_objects(labels, max_label=n)
    labels = np.zeros((5, 6), np.int32)
    labels[0, 0] = labels[4, 5] = 2
    assert kernels.find_objects(labels, 2) == [None, (slice(0, 5), slice(0, 6))]
    assert kernels.find_objects(labels.astype(np.int64), 2) == ndi.find_objects(labels, max_label=2)


@pytest.mark.parametrize("inward", [0, 2])
def test_compiled_occlusion_stats_equal_the_numpy_ones(inward):
    """occlusion_stats on int32 labels and float32 depths (compiled, kernels.occlusion_pairs)
    against its NumPy and OpenCV reference: random labels and blobs, with depth ties, inf and
    NaN (the medians of the finite depths decide who is nearer)."""
    from scene.perception.occlusion import occlusion_stats_numpy

    rng = np.random.default_rng(14 + inward)
    for t in range(60):
        h, w = rng.integers(1, 50, 2)
        n = int(rng.integers(0, 7))
        labels = rng.integers(0, n + 1, (h, w)).astype(np.int32)
        if t % 3 == 0:
            blocks = rng.integers(0, n + 1, (h // 4 + 1, w // 4 + 1))
            labels = np.kron(blocks, np.ones((4, 4), int))[:h, :w].astype(np.int32)
        depth = (rng.choice(np.float32([0.5, 0.6, 0.61, 0.7, np.inf, np.nan, 1.0, 0.55]), (h, w)) if t % 2
                 else rng.random((h, w), dtype=np.float32))
        got = occlusion_stats(labels, n, depth, 0.005, inward, 0.01)
        want = occlusion_stats_numpy(labels, n, depth, 0.005, inward, 0.01)
        for f in ("tot", "touch", "nearer", "tou"):
            _same_bits(getattr(got, f), getattr(want, f))


def test_compiled_bridge_gaps_equal_the_numpy_steps():
    """occlusion.bridge_gaps on int32 labels and float32 depths (compiled, kernels.grow_once)
    against its NumPy steps (run on int64 labels): labels and depths equal, 1 and 3 steps."""
    from scene.perception.occlusion import bridge_gaps

    rng = np.random.default_rng(15)
    for t in range(30):
        h, w = rng.integers(1, 40, 2)
        labels = np.where(rng.random((h, w)) < 0.3, rng.integers(1, 5, (h, w)), 0).astype(np.int32)
        depth = rng.random((h, w), dtype=np.float32)
        passable = rng.random((h, w)) < 0.8
        for steps in (1, 3):
            got, gz = bridge_gaps(labels, depth, passable, steps)
            want, wz = bridge_gaps(labels.astype(np.int64), depth, passable, steps)
            assert got.dtype == np.int32 and np.array_equal(got, want)
            _same_bits(gz, wz)


def test_pixels_by_flat_index_equal_the_two_index_gather():
    """dirt.pixels against rgb[r, c]: a whole image, crops of it (perception's), one row, a
    three-channel view of a four-channel image (then NumPy's gather), and no pixels."""
    from scene.perception.dirt import pixels

    rng = np.random.default_rng(16)
    full = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    four = rng.integers(0, 256, (20, 30, 4), dtype=np.uint8)
    for img in (full, full[5:40, 7:50], full[:, 3:], full[10:11, :], four[:, :, :3], four[2:9, 4:20, :3]):
        h, w = img.shape[:2]
        r, c = rng.integers(0, h, 500), rng.integers(0, w, 500)
        assert np.array_equal(pixels(img, r, c), img[r, c])
    assert pixels(full, np.zeros(0, int), np.zeros(0, int)).shape == (0, 3)
