"""Whose dirt a green patch is (scene.perception.dirt.patch_counts): on hand-made arrays, and on
the generated Drake frames where `dishbot bench perception --generated` found a patch given to
the wrong object or to none."""

import numpy as np
import pytest

from scene.perception.dirt import patch_counts
from scene.perception.params import PerceptionParams


def _scene():
    """Three cups in a row of a 20 x 30 image: 1 (far, depth 1.0) on top, 2 and 3 (near, 0.6)
    below it either side of a 4-pixel gap, where cup 1 shows through."""
    labels = np.zeros((20, 30), np.int32)
    labels[0:8, :] = 1
    labels[8:20, 0:13] = 2
    labels[8:20, 17:30] = 3
    depth = np.where(labels == 1, 1.0, 0.6).astype(np.float32)
    measured = np.ones(labels.shape, bool)
    return labels, depth, measured


def _counts(labels, green, measured, depth, can_own=None, **changes):
    params = PerceptionParams().with_changes(**changes)
    own = np.ones(4, bool) if can_own is None else np.asarray(can_own)
    return patch_counts(labels, 3, green, measured, depth, own, params, 3)[1:].tolist()


def test_a_measured_patch_counts_for_the_segments_it_lies_on():
    labels, depth, measured = _scene()
    green = np.zeros(labels.shape, bool)
    green[10:15, 2:8] = True                         # 30 pixels on cup 2
    green[2:5, 20:25] = True                         # 15 on cup 1
    assert _counts(labels, green, measured, depth) == [15, 30, 0]
    # green on a toy is a cup's dirt seen past it: the toy counts none
    assert _counts(labels, green, measured, depth, can_own=[True, False, True, True]) == [0, 30, 0]


def test_a_patch_the_sensor_did_not_measure_between_two_nearer_cups_is_the_farther_cups():
    # the gap between cups 2 and 3 shows cup 1's dirt, without depth (the projector's
    # shadow); the hole filling gave its pixels the depth of cup 2 and 3 beside it
    labels, depth, measured = _scene()
    labels[8:20, 13:15] = 2
    labels[8:20, 15:17] = 3
    depth[8:20, 13:17] = 0.6
    measured[8:20, 13:17] = False
    green = np.zeros(labels.shape, bool)
    green[8:18, 13:17] = True                        # 40 pixels
    assert _counts(labels, green, measured, depth) == [40, 0, 0]
    # (each segment counting its own pixels, as before: the near cups' 20 and 20)
    assert _counts(labels, green, measured, depth, dirt_unmeasured=0.0) == [0, 20, 20]
    # a toy is never the owner: the farthest cup around it is
    assert _counts(labels, green, measured, depth, can_own=[True, False, True, True]) == [0, 40, 0]


def test_a_measured_strip_no_segment_holds_counts_for_the_cup_at_its_depth():
    labels, depth, measured = _scene()
    labels[8:20, 13:17] = 0                          # cut off cup 1's segment by the cups in front
    depth[8:20, 13:17] = 1.02
    green = np.zeros(labels.shape, bool)
    green[9:19, 13:17] = True
    assert _counts(labels, green, measured, depth) == [40, 0, 0]
    # nothing around it at its depth (within dirt_owner_depth): nobody's
    depth[8:20, 13:17] = 0.8
    assert _counts(labels, green, measured, depth) == [0, 0, 0]


# (generator seed, scene) -> the patch perception gave to the wrong object, in the bench's frame
DRAKE_CASES = {
    (0, 91): ("cup8", "a dirty cup's patch seen in the 1-cm gap between two nearer cups, without depth, "
                      "was counted for those two (both clean, both seen dirty), and cup8 seen clean"),
    (0, 3): ("cup4", "a strip of a cup with its patch (50 pixels), cut off its segment by the objects in "
                     "front, was nobody's: cup4 seen clean"),
}


@pytest.fixture(scope="module")
def frames():
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios

    jobs = [generate_one(g, k).scenario.with_noise("kinect") for g, k in DRAKE_CASES]
    return dict(zip(DRAKE_CASES, render_scenarios([(sc, (sc.seed,)) for sc in jobs])))


@pytest.mark.slow
@pytest.mark.parametrize("case", list(DRAKE_CASES), ids=[f"gen-{g}-{k:03d}" for g, k in DRAKE_CASES])
def test_every_object_is_seen_dirty_exactly_when_its_dirt_is_in_view(frames, case):
    from scene.perception.groundtruth import compare
    from scene.perception.perceive import perceive

    bf = frames[case]
    name, why = DRAKE_CASES[case]

    def wrong(pp):
        sc = compare(bf.truth, bf.label_to_object, perceive(bf.frame, pp), pp, exclude=bf.off_table)
        return sorted(d["truth"] for d in sc.details if d["observed"] != d["observed_truth"])

    pp = PerceptionParams(seed=bf.seed)
    assert wrong(pp) == [], why
    assert name in wrong(pp.with_changes(dirt_unmeasured=0.0)), "the case no longer shows the failure"
