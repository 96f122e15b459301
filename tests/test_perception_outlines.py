"""TOT and TOU on outlines the sensor made ragged (issue 24 item 6): the sensor's lateral noise
moves a depth edge by a pixel here and there, and every one-pixel notch, spur or hole adds to
the 8-neighbour boundary TOT counts (and takes from the TOU along an occluder), where the
clean render's outline is smooth. `occlusion.smooth_outlines` (a 3x3 majority of the labels)
on hand-made label images, and on the smallest generated scene that shows it."""

import numpy as np
import pytest

from scene.perception.occlusion import occlusion_stats, smooth_outlines


def _clean():
    """A far object (1) with its corners cut, and a nearer one (2) right of it, touching."""
    labels = np.zeros((32, 40), np.int32)
    labels[5:26, 5:21] = 1
    for y, x in ((5, 5), (25, 5)):
        labels[y, x] = 0
    labels[3:29, 21:36] = 2
    for y, x in ((3, 21), (3, 35), (28, 21), (28, 35)):
        labels[y, x] = 0
    depth = np.where(labels == 1, 0.70, np.where(labels == 2, 0.60, np.inf))
    return labels, depth


def _ragged(labels):
    """The same with one-pixel defects: notches and spurs on the free outline, a hole inside,
    the shared edge moved by a pixel in two places (none next to another)."""
    out = labels.copy()
    for y, x in ((5, 9), (5, 15), (25, 12), (12, 5), (20, 5)):     # notches
        out[y, x] = 0
    for y, x in ((4, 12), (26, 8), (16, 4), (9, 36)):              # spurs
        out[y, x] = out[y + (y == 4) - (y == 26), x + (x == 4) - (x == 36)]
    out[15, 12] = 0                                                # a hole
    out[10, 20] = 2                                                # the shared edge, moved
    out[19, 21] = 1
    return out


def test_a_ragged_outline_is_measured_as_the_smooth_one():
    clean, depth = _clean()
    assert (smooth_outlines(clean, 2) == clean).all()              # a smooth outline stays as it is
    ragged = _ragged(clean)
    z = np.where(ragged == 1, 0.70, np.where(ragged == 2, 0.60, np.inf))
    st_clean = occlusion_stats(clean, 2, depth)
    st_ragged = occlusion_stats(ragged, 2, z)
    assert st_ragged.tot[0] > st_clean.tot[0] + 10                 # the defects inflate TOT
    assert st_ragged.ratio(0) < st_clean.ratio(0) - 0.05
    smooth = smooth_outlines(ragged, 2)
    assert (smooth == clean).all()
    st = occlusion_stats(smooth, 2, z)
    assert (st.tot == st_clean.tot).all() and (st.tou == st_clean.tou).all()


def test_where_three_labels_meet_a_pixel_keeps_its_own():
    labels = np.zeros((9, 9), np.int32)
    labels[:, :3] = 1
    labels[:, 3:6] = 2
    labels[:, 6:] = 3
    labels[4, 3] = 3                                               # 1, 2 and 3 around (4, 3)
    labels[4, 4] = 3                                               # 2 and 3 around (4, 4)
    out = smooth_outlines(labels, 1)
    assert out[4, 3] == 3                                          # the median (2) is no extreme: kept
    assert out[4, 4] == 2                                          # two labels: the majority
    assert smooth_outlines(labels, 0) is labels


@pytest.mark.slow
def test_a_partly_hidden_toy_s_ratio_is_nearer_the_truth_under_the_kinect_model():
    """gen-0-068 (3 objects; generator seed 0): toy2, partly hidden (true ratio 0.88), was seen
    at 0.67 with its ragged outline's TOT; measured on the smoothed outline, 0.72."""
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    sc = generate_one(0, 68).scenario.with_noise("kinect")
    bf = render_scenarios([(sc, (sc.seed,))])[0]
    pp = PerceptionParams(seed=bf.seed)

    def scored(params):
        s = compare(bf.truth, bf.label_to_object, perceive(bf.frame, params), params, exclude=bf.off_table)
        return s, {d["truth"]: abs(d["ratio"] - d["ratio_truth"]) for d in s.details if d["truth"]}

    before, err_before = scored(pp.with_changes(outline_rounds=0))
    after, err_after = scored(pp)
    assert err_before["toy2"] > 0.2 and err_after["toy2"] < err_before["toy2"] - 0.04
    assert sum(err_after.values()) < sum(err_before.values())
    assert after.count_exact and before.count_exact
    assert (after.true_positive, after.false_positive, after.false_negative) == \
        (before.true_positive, before.false_positive, before.false_negative)
