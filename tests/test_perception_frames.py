"""Perception on synthetic ray-cast RGB-D frames: segmentation, occlusion, dirt, the lifted
object, determinism, resolution scaling and bad frames (warnings, never exceptions)."""

import dataclasses

import numpy as np
import pytest

from scene.perception import PerceptionParams, draw, perceive, to_png
from scene.perception.groundtruth import compare
from scene.perception.synthetic import Box, Cylinder, render

CAM = dict(eye=(1.0, 0.0, 0.55), target=(0.6, 0.0, 0.0), fov_y_deg=43.0)
# front hides the lower half of the back cup's dirt patch, which faces the camera (+x);
# "hidden" has its dirt facing away (-x): dirty but no green visible.
FRONT = Cylinder("front", 0.62, 0.0)
BACK = Cylinder("back", 0.51, 0.02, dirt_towards=0.0)
SIDE = Cylinder("side", 0.50, -0.22, dirt_towards=0.0)
HIDDEN = Cylinder("hidden", 0.45, 0.20, dirt_towards=np.pi)
SCENE = [FRONT, BACK, SIDE, HIDDEN]


def objects_of(frame):
    return {k: v for k, v in frame.label_to_object.items() if v not in ("table", "floor")}


@pytest.fixture(scope="module")
def scene():
    return render(SCENE, **CAM)


@pytest.fixture(scope="module")
def seen(scene):
    return perceive(scene)


def by_name(frame, p):
    score = compare(frame, objects_of(frame), p)
    names = {d["perceived"]: d["truth"] for d in score.details}
    return {names[o.index]: o for o in p.objects}, score


def test_objects_are_segmented_with_centroids_near_the_truth(scene, seen):
    assert seen.warnings == []
    objs, score = by_name(scene, seen)
    assert score.count_exact and set(objs) == {"front", "back", "side", "hidden"}
    for c in SCENE:
        o = objs[c.name]
        # visible-surface centroid: within a cup radius of the axis, between base and rim
        assert np.hypot(o.centroid[0] - c.x, o.centroid[1] - c.y) < c.radius
        assert 0.0 < o.centroid[2] < c.height


def test_occluder_relations_and_ratios_match_the_ground_truth_masks(scene, seen):
    objs, score = by_name(scene, seen)
    assert score.false_positive == 0 and score.false_negative == 0 and score.true_positive >= 1
    assert list(objs["back"].occluders) == [objs["front"].index]
    assert objs["front"].occluders == {} and objs["front"].ratio == 0.0
    assert 0.1 < objs["back"].ratio < 1.0
    assert max(score.ratio_errors) <= 0.05


def test_dirt_visible_is_dirty_hidden_is_clean(scene, seen):
    objs, score = by_name(scene, seen)
    assert objs["side"].observed == "dirty"
    assert objs["hidden"].observed == "clean" and objs["hidden"].green_pixels == 0
    assert objs["front"].observed == "clean"
    assert score.dirt_agree == score.dirt_total


def test_dirt_covered_by_an_occluder_is_observed_clean():
    # the occluder stands right in front of the patch: the back cup shows its rim only
    frame = render([Cylinder("front", 0.60, 0.0, height=0.11), Cylinder("back", 0.51, 0.0, dirt_towards=0.0)], **CAM)
    p = perceive(frame)
    objs, _ = by_name(frame, p)
    assert objs["back"].observed == "clean" and objs["back"].ratio > 0.3
    assert list(objs["back"].occluders) == [objs["front"].index]


def test_a_lifted_object_is_not_on_the_table_and_hides_nothing():
    lifted = dataclasses.replace(FRONT, base=0.17)
    frame = render([lifted, BACK, SIDE, HIDDEN], **CAM)
    p = perceive(frame)
    objs, score = by_name(frame, p)
    assert "front" not in objs and score.perceived_count == 3
    assert objs["back"].occluders == {} and objs["back"].ratio == 0.0
    assert objs["back"].observed == "dirty"    # the patch it hid is seen now


def test_same_seed_same_result_and_drawing(scene, seen):
    again = perceive(scene)
    assert [o.summary() for o in again.objects] == [o.summary() for o in seen.objects]
    assert np.array_equal(again.labels, seen.labels)
    img = draw(scene, seen)
    assert img.shape == scene.rgb.shape and img.dtype == np.uint8
    assert (img != scene.rgb).any()
    assert to_png(img)[:8] == b"\x89PNG\r\n\x1a\n"


def test_thresholds_scale_with_resolution():
    small = render(SCENE, width=320, height=240, **CAM)
    p = perceive(small)
    objs, score = by_name(small, p)
    assert score.count_exact
    assert objs["side"].observed == "dirty" and objs["hidden"].observed == "clean"
    assert PerceptionParams().scaled_pixels(100, 240, 320) == 25


def test_merge_rule_joins_an_object_split_by_segmentation():
    # one object seen as two segments: a low front lip hides most of the back wall, which shows
    # as a thin strip above it, 3 cm behind (a depth jump: clustering cuts it off)
    frame = render([Box("back", (0.50, -0.03, 0.0), (0.51, 0.03, 0.07)),
                    Box("front", (0.535, -0.03, 0.0), (0.545, 0.03, 0.068))], **CAM)
    # no ratio is above 1; and the segments' centroids, 3.5 cm apart, are too close to be two
    # objects (`close_join_m`, its own test in tests/test_perception_occlusion.py): both off
    unmerged = perceive(frame, PerceptionParams(merge_ratio=1.0, close_join_m=0.0))
    assert len(unmerged.objects) == 2
    assert len(perceive(frame, PerceptionParams(merge_ratio=1.0)).objects) == 1
    strip = max(unmerged.objects, key=lambda o: o.ratio)
    assert strip.ratio > 0.5 and len(strip.occluders) == 1
    merged = perceive(frame)
    assert len(merged.objects) == 1
    o = merged.objects[0]
    assert o.pixels == sum(u.pixels for u in unmerged.objects)
    assert o.occluders == {} and o.ratio == 0.0          # the ratio is recomputed
    # centroids farther apart than the merge distance: two objects
    assert len(perceive(frame, PerceptionParams(merge_distance=0.02, close_join_m=0.0)).objects) == 2


# ---------------------------------------------------------------- bad frames

@dataclasses.dataclass
class F:
    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    X_WC: np.ndarray


def _variant(frame, **changes):
    d = {k: getattr(frame, k) for k in ("rgb", "depth", "K", "X_WC")}
    d.update(changes)
    return F(**d)


def _check_bad(p, *words):
    assert isinstance(p.warnings, list) and p.warnings, "a bad frame must give a warning"
    assert any(any(w in m for w in words) for m in p.warnings), p.warnings
    # and the tracker turns what is left into a valid (maybe empty) world model
    from scene.perception import Tracker

    tr = Tracker(name="bad")
    tr.update(p)
    assert len(tr.world_model().objects) == len(p.objects)


def test_nan_depth_pixels_warn_but_the_rest_is_perceived(scene, seen):
    depth = scene.depth.copy()
    depth[::7, ::5] = np.nan
    p = perceive(_variant(scene, depth=depth))
    _check_bad(p, "NaN")
    assert len(p.objects) == len(seen.objects)


def test_all_nan_or_inf_depth_is_an_empty_world_with_a_warning(scene):
    for bad in (np.nan, np.inf, 0.0, -1.0):
        p = perceive(_variant(scene, depth=np.full(scene.depth.shape, bad, np.float32)))
        assert p.objects == []
        _check_bad(p, "nothing")


def test_empty_table_and_everything_on_the_plane():
    empty = render([], **CAM)
    p = perceive(empty)
    assert p.objects == [] and p.plane is not None
    _check_bad(p, "no objects")
    flat = render([Cylinder("coaster", 0.5, 0.0, height=0.002)], **CAM)
    p = perceive(flat)
    assert p.objects == []
    _check_bad(p, "no objects")


def test_camera_looking_at_nothing():
    sky = render(SCENE, eye=(0.5, 0.0, 0.5), target=(0.5, 0.0, 2.0), **{k: v for k, v in CAM.items() if k == "fov_y_deg"})
    p = perceive(sky)
    assert p.objects == []
    _check_bad(p, "nothing")
    wall = render([], eye=(0.5, 0.0, 0.3), target=(3.0, 0.0, 0.3), table=((0.0, -0.6), (1.2, 0.6)))
    wall = _variant(wall, depth=np.full(wall.depth.shape, 1.5, np.float32))  # a vertical wall
    p = perceive(wall)
    assert p.objects == []
    _check_bad(p, "no table")


def test_one_huge_object_is_dropped_with_a_warning():
    frame = render([Box("crate", (0.3, -0.3, 0.0), (0.8, 0.3, 0.12)), ], **CAM)
    p = perceive(frame)
    assert p.objects == []
    _check_bad(p, "wide")


def test_malformed_frames_warn_instead_of_raising(scene):
    cases = [
        _variant(scene, depth=scene.depth[:, :10]),
        _variant(scene, K=np.full((3, 3), np.nan)),
        _variant(scene, X_WC=np.eye(3)),
        _variant(scene, X_WC=np.diag([2.0, 2.0, 2.0, 1.0])),
        _variant(scene, rgb=np.zeros((4, 4, 3), np.uint8)),
        object(),
    ]
    for frame in cases:
        p = perceive(frame)
        assert p.objects == []
        _check_bad(p, "unusable")
