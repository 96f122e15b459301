"""The shape of partly hidden objects (scene/perception/shape.py): kinds by colour, the
prior's fit, the free space the depth image proves, scores against the true solids."""

import numpy as np
import pytest

from scene import shapes
from scene.perception import PerceptionParams, perceive
from scene.perception import hulltruth, shape
from scene.perception import synthetic as syn

RED = (217, 31, 26)


def _cylinder_solid(x, y):
    return shapes.Solid((shapes.Frustum(0.04, 0.04, 0.0, 0.095),), shapes.rest_pose(x, y, 0.0))


def _scene():
    """A low camera; a red 6 cm block in front of a white cup, a tall red wall (no kind's
    shape) in front of another cup: both cups mostly hidden."""
    objs = [syn.Cylinder("cup", 0.50, 0.0), syn.Box("block", (0.56, -0.03, 0.0), (0.62, 0.03, 0.06), colour=RED),
            syn.Box("wall", (0.56, 0.06, 0.0), (0.58, 0.16, 0.085), colour=RED), syn.Cylinder("cup2", 0.50, 0.11)]
    frame = syn.render(objs, eye=(0.95, 0.0, 0.25), target=(0.55, 0.0, 0.03))
    truth = {"cup": _cylinder_solid(0.5, 0.0), "cup2": _cylinder_solid(0.5, 0.11),
             "block": shapes.solid("block", 0.59, 0.0, 0.0),
             "wall": shapes.Solid((shapes.Box((0.57, 0.11, 0.0425), (0.02, 0.1, 0.085)),), np.eye(4))}
    return frame, truth


@pytest.fixture(scope="module")
def scene():
    frame, truth = _scene()
    p = perceive(frame, PerceptionParams())
    comps = shape.complete(frame, p)
    names = [frame.label_to_object[int(np.bincount(frame.label[o.mask]).argmax())] for o in p.objects]
    return frame, truth, p, dict(zip(names, comps))


def test_kinds_by_colour():
    assert shape.classify(np.array([[242, 242, 237]] * 10 + [[30, 170, 40]] * 3, np.uint8))[0] == "cup"
    assert shape.classify(np.array([[217, 31, 26]] * 10, np.uint8))[0] == "block"
    assert shape.classify(np.array([[250, 209, 26]] * 8 + [[242, 115, 13]] * 2, np.uint8))[0] == "duck"
    assert shape.classify(np.array([[128, 51, 178]] * 6 + [[242, 115, 13]] * 3, np.uint8))[0] == "tower"
    # the orange alone votes for nothing: no kind is invented
    assert shape.classify(np.array([[242, 115, 13]] * 10, np.uint8))[0] == "unknown"


def test_hidden_cups_centroids_within_a_centimetre(scene):
    frame, truth, p, comps = scene
    for name in ("cup", "cup2"):
        s = hulltruth.score_completion(comps[name], truth[name])
        assert comps[name].kind == "cup" and comps[name].fitted
        assert s["visible_centroid_error_m"] > 0.03          # the visible part's mean is far off ...
        assert s["centroid_error_m"] < 0.01                  # ... the completed centroid is not
        assert s["iou"] > 0.75                               # (a cylinder scored against the cup's frustum)


def test_completed_block_has_its_hidden_back(scene):
    frame, truth, p, comps = scene
    s = hulltruth.score_completion(comps["block"], truth["block"])
    assert s["centroid_error_m"] < 0.003 < 0.02 < s["visible_centroid_error_m"]
    assert s["iou"] > 0.9


def test_no_extent_reaches_into_another_object(scene):
    frame, truth, p, comps = scene
    for name, c in comps.items():
        s = hulltruth.score_completion(c, truth[name], {n: t for n, t in truth.items() if n != name})
        assert max(s["overlap_m"].values(), default=0.0) < 0.003, (name, s["overlap_m"])


def test_a_shape_no_kind_fits_keeps_its_visible_hull(scene):
    """The red wall votes "block" but a 6 cm cube explains too few of its points: it is not
    completed (a block pushed behind it would reach into the cup there: 18 mm)."""
    frame, truth, p, comps = scene
    c = comps["wall"]
    assert c.kind == "block" and not c.fitted and "fits only" in c.reason
    pts = shape.object_points(frame.depth, frame.K, frame.X_WC, p.objects[0].mask)[0]
    assert len(pts)


def test_extent_stays_out_of_proven_free_space(scene):
    frame, truth, p, comps = scene
    free = shape.FreeSpace(frame.depth, frame.K, frame.X_WC)
    for c in comps.values():
        if c.fitted:
            assert not free.free(c.hull).any()
    # a point in front of the block, on the camera's side, is seen through; one behind the cup is hidden
    assert free.free(np.array([[0.70, 0.0, 0.03]]))[0]
    assert not free.free(np.array([[0.47, 0.0, 0.03]]))[0]


def test_score_of_the_truth_itself():
    s = shapes.solid("block", 0.5, 0.0, 20.0)
    c = shape.Completion("block", True, s.samples(0.004), s.centroid(), s.centroid())
    r = hulltruth.score_completion(c, s, {"near": shapes.solid("block", 0.55, 0.0, 20.0)})
    assert r["iou"] > 0.95 and r["centroid_error_m"] < 2e-3
    # the two 6 cm cubes 5 cm apart (turned 20 degrees) overlap: the depth is measured
    assert r["overlap_m"]["near"] > 0.003


def test_same_frame_same_completion(scene):
    frame, truth, p, comps = scene
    again = dict(zip(comps, shape.complete(frame, p)))
    for name, x in comps.items():
        y = again[name]
        assert np.array_equal(x.hull, y.hull) and np.array_equal(x.centroid, y.centroid)


def test_a_speck_is_not_given_a_shape(scene):
    frame, truth, p, comps = scene
    mask = np.zeros(frame.depth.shape, bool)
    ys, xs = np.nonzero(p.objects[0].mask)
    mask[ys[0], xs[0]] = True
    free = shape.FreeSpace(frame.depth, frame.K, frame.X_WC)
    c = shape.complete_one(mask, frame, frame.rgb.reshape(-1, 3), free, 0.0, frame.X_WC[:2, 3])
    assert not c.fitted and len(c.hull) <= 2     # (grasping drops obstacles of under 10 points)


def test_branch_and_bound_finds_the_lowest_cost_pose(scene):
    """`_best` (partial costs as lower bounds) picks the pose costing every pose would."""
    frame, truth, p, comps = scene
    free = shape.FreeSpace(frame.depth, frame.K, frame.X_WC)
    pts = shape.object_points(frame.depth, frame.K, frame.X_WC, p.objects[0].mask)[0].astype(np.float32)
    samples = shape._prior("cup", False)[0].astype(np.float32)
    rng = np.random.default_rng(0)
    c = pts.mean(axis=0)
    for _ in range(3):
        X = shape._poses(c[0] + rng.uniform(-0.04, 0.04, 300), c[1] + rng.uniform(-0.04, 0.04, 300),
                         rng.uniform(0, 360, 300), np.eye(4), 0.0).astype(np.float32)
        prims = shape._prims("cup")
        full = shape._cost(prims, X, pts, samples, free)
        k, cost = shape._best(prims, X, pts, samples, free)
        assert k == int(np.argmin(full)) and cost == pytest.approx(float(full.min()), abs=1e-5)


def test_unrefined_rest_changes_no_fit(scene, monkeypatch):
    """A cup's rest left unrefined (REFINE_MARGIN) would not have won: refining both gives the same."""
    frame, truth, p, comps = scene
    monkeypatch.setattr(shape, "REFINE_MARGIN", np.inf)
    again = dict(zip(comps, shape.complete(frame, p)))
    for name in ("cup", "cup2", "block"):
        assert np.array_equal(again[name].pose, comps[name].pose)



@pytest.mark.parametrize("kind,lying", [("cup", False), ("cup", True), ("duck", False), ("tower", False)])
def test_image_silhouette_is_the_solid_seen(kind, lying):
    """`image_silhouette` (occlusion inheritance's hidden silhouettes): the fitted solid's
    primitives projected and filled are the pixels whose rays hit the solid (sphere-traced on
    its signed distance), to within the outline's edge pixels, and `image_depth` is where those
    rays enter it; no fitted solid gives None."""
    import cv2

    from scene.camera import camera_pose, intrinsics, world_rays

    K, X_WC, hw = intrinsics(160, 120, 45.0), camera_pose((0.85, 0.1, 0.3), (0.5, 0.0, 0.04)), (120, 160)
    X = shapes.rest_pose(0.5, 0.0, 30.0, lying=lying)
    c = shape.Completion(kind, True, np.zeros((0, 3)), np.zeros(3), np.zeros(3), pose=X, lying=lying)
    sil = shape.image_silhouette(c, K, X_WC, hw)
    solid = shapes.Solid(shapes.parts(kind), X)
    rays = np.stack([r.ravel() for r in world_rays(hw, K, X_WC)], axis=1).astype(float)
    t = np.full(len(rays), 0.2)                       # camera depth along each ray, sphere-traced
    for _ in range(40):
        d = solid.sdf(X_WC[:3, 3] + t[:, None] * rays)
        t = np.where(d > 5e-4, np.minimum(t + d / np.linalg.norm(rays, axis=1), 2.0), t)
    hit = (solid.sdf(X_WC[:3, 3] + t[:, None] * rays) <= 5e-4).reshape(hw).astype(np.uint8)
    edge = cv2.dilate(hit, np.ones((3, 3), np.uint8)).astype(bool) & ~cv2.erode(hit, np.ones((3, 3), np.uint8)).astype(bool)
    hit = hit.astype(bool)
    assert hit.sum() > 150
    assert not (sil & ~hit & ~edge).any() and not (hit & ~sil & ~edge).any()
    # `image_depth`: where the rays enter the solid (the camera depth), NaN where they miss it
    v, u = np.nonzero(hit & ~edge)
    z = shape.image_depth(c, K, X_WC, v, u)
    assert np.all(np.abs(z - t.reshape(hw)[v, u]) < 2e-3)
    mv, mu = np.nonzero(~hit & ~edge)
    assert np.isnan(shape.image_depth(c, K, X_WC, mv[::50], mu[::50])).all()
    assert shape.image_silhouette(shape.Completion(kind, False, np.zeros((0, 3)), np.zeros(3), np.zeros(3)),
                                  K, X_WC, hw) is None
