"""The bench's scoring (truth only): hulls against the true solids (scene/perception/hulltruth.py),
split and merged segments (scene/perception/groundtruth.py `segments`), the obstacle points
cut from the depth the masks were cut from, and `bench perception --generated`."""

import dataclasses

import numpy as np
import pytest

from scene import shapes
from scene.perception.groundtruth import FrameTruth, segments
from scene.perception.hulltruth import score_hull


def cup(x=0.5, y=0.0):
    return shapes.solid("cup", x, y, 0.0)


def test_the_true_hull_scores_perfectly_and_a_shifted_one_overlaps_its_neighbour():
    own, other = cup(0.5, 0.0), cup(0.5, 0.085)            # 5 mm apart at the rims
    hv = own.hull()
    r = score_hull(hv, own.centroid(), own, {"b": other})
    assert r["iou"] > 0.95 and r["miss_m"] < 0.001 and r["excess_m"] < 0.001
    assert r["centroid_m"] < 1e-3 and r["overlaps"] == {}
    shifted = hv + [0.0, 0.02, 0.0]                          # 2 cm towards the neighbour
    r = score_hull(shifted, own.centroid() + [0.0, 0.02, 0.0], own, {"b": other})
    assert 0.010 < r["overlaps"]["b"] < 0.020                # 2 cm - the 5 mm gap
    assert 0.015 < r["miss_m"] <= 0.021 and 0.015 < r["excess_m"] <= 0.021
    assert abs(r["centroid_xy_m"] - 0.02) < 1e-6 and r["iou"] < 0.75


def test_a_hull_of_the_visible_half_misses_the_hidden_half_and_no_hull_misses_all():
    own = cup()
    hv = own.hull()
    half = hv[hv[:, 0] < 0.5]                                # the camera's side only (x < 0.5)
    half = np.vstack([half, [[0.5, -0.04, 0.0], [0.5, 0.04, 0.0], [0.5, -0.04, 0.095], [0.5, 0.04, 0.095]]])
    r = score_hull(half, own.centroid(), own, {})
    assert 0.35 < r["iou"] < 0.65 and r["miss_m"] > 0.03
    r = score_hull(None, own.centroid(), own, {})
    assert r["iou"] == 0.0 and r["miss_m"] > 0.09 and not r["hull"]


@dataclasses.dataclass
class _Seg:
    mask: np.ndarray


def _truth(labels, names):
    n = len(names)
    return FrameTruth(names, labels, np.zeros(n), set(), np.zeros(n, int), ["clean"] * n)


def test_segments_finds_a_split_object_and_a_merged_segment():
    labels = np.zeros((20, 30), np.int32)
    labels[2:10, 2:12] = 1                  # a
    labels[2:10, 14:24] = 2                 # b
    labels[12:18, 2:12] = 3                 # c
    t = _truth(labels, ["a", "b", "c"])
    exact = [_Seg(labels == k) for k in (1, 2, 3)]
    assert segments(type("P", (), {"objects": exact})(), t) == ([], [])
    left, right = labels == 1, labels == 1
    left = left & (np.arange(30) < 7)
    right = right & (np.arange(30) >= 7)
    both = (labels == 2) | (labels == 3)
    p = type("P", (), {"objects": [_Seg(left), _Seg(right), _Seg(both)]})()
    assert segments(p, t) == (["a"], [["b", "c"]])


def test_obstacle_points_come_from_the_depth_the_masks_were_cut_from():
    """A pixel of an object's mask whose raw depth is the table behind (the sensor's edge
    noise, which perception's clean-up removed) is not an obstacle point 10 cm away."""
    from scene.grasping import object_clouds
    from scene.perception.perceive import perceive
    from scene.perception.synthetic import Cylinder, render

    frame = render([Cylinder("a", 0.5, 0.0)])
    p = perceive(frame)
    (o,) = p.objects
    clean = object_clouds(frame, p, ["a"], stride=1)["a"]
    noisy = frame.depth.copy()
    ys, xs = np.nonzero(o.mask)
    noisy[ys[::50], xs[::50]] += 0.1                          # behind the cup
    bad = object_clouds(dataclasses.replace(frame, depth=noisy), p, ["a"], stride=1)["a"]
    assert np.array_equal(bad, clean)
    assert clean[:, 2].min() > 0.004


def test_bench_generated_options_are_checked(capsys):
    from console.cli import main

    assert main(["bench", "perception", "--generated", "2", "--noise", "none"]) == 2
    assert "--generated" in capsys.readouterr().err
    assert main(["bench", "perception", "--generated", "0"]) == 2
    assert "--generated" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_generated_scores_a_generated_scene_against_its_truth():
    from scene.perception.bench import measure, render_generated

    frames = render_generated(1, 4)
    assert frames[0].name == "gen-4-000" and frames[0].solids
    r = measure(frames, repeats=0)
    g = r["geometry"]["all"]
    assert g["objects"] >= 2 and g["iou_median"] > 0.4 and g["centroid_median_m"] < 0.06
    assert r["count_exact_fraction"] in (0.0, 1.0) and r["segments_exact_fraction"] in (0.0, 1.0)
    for row in r["per_frame"][0]["geometry"]:
        assert row["truth"] in frames[0].solids and 0.0 <= row["iou"] <= 1.0
