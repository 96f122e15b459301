"""The optimised routines of perception against straightforward references (same results:
equal bits, or equal integers), on random inputs. Speed itself is measured by
`dishbot bench perception`, never here."""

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
