"""Pieces of what the camera sees above the table that no segment holds (a straw's part the
size cut dropped, the mixed depths along an edge) count for TOT and TOU as the segment they
continue (`occlusion.own_pieces`, issue 24): on hand-made label images and one rendered
generated scene."""

import numpy as np
import pytest

from scene.perception.occlusion import occlusion_stats, own_pieces


def _scene():
    """A cup (2, depth 0.60) in front of the lower part of a cup behind (1, depth 0.70); a
    straw standing in the front cup rises over the cup behind: its pixels (depth 0.61) are in
    no segment."""
    labels = np.zeros((20, 24), np.int32)
    labels[2:18, 2:22] = 1
    labels[12:18, 2:22] = 2
    depth = np.where(labels == 1, 0.70, np.where(labels == 2, 0.60, np.inf))
    free = np.zeros(labels.shape, bool)
    free[4:12, 10:13] = True                    # the straw, from the front cup's top up
    labels[free] = 0
    fdepth = np.where(free, 0.61, depth)
    return labels, depth, free, fdepth


def test_a_straw_in_no_segment_hides_the_cup_behind_as_its_cups_part():
    labels, depth, free, fdepth = _scene()
    plain = occlusion_stats(labels, 2, np.where(labels > 0, depth, np.inf))
    assert plain.tou[0, 1] == 17                # the front cup's top edge only (not under the straw)
    own, z = own_pieces(labels, 2, depth, free, fdepth, max_gap=0.02)
    assert (own[free] == 2).all() and (own[~free] == labels[~free]).all()
    assert np.allclose(z[free], 0.61)
    st = occlusion_stats(own, 2, z)
    # and the pixels of the cup behind beside the straw (8 rows each side) and above its end (3)
    assert st.tou[0, 1] == 17 + 2 * 8 + 3 and st.tou[1, 0] == 0
    assert st.tot[1] > plain.tot[1]             # the straw's outline is the front cup's


def test_a_piece_is_given_to_the_segment_nearest_in_depth_only_within_the_gap():
    labels, depth, free, fdepth = _scene()
    # 1 cm or more from every segment it touches (3 cm behind the front cup): no one's
    far = np.where(free, 0.63, fdepth)
    own, z = own_pieces(labels, 2, depth, free, far, max_gap=0.02)
    assert (own == labels).all()
    # at the cup behind's depth it continues that cup instead
    back = np.where(free, 0.705, fdepth)
    own, _ = own_pieces(labels, 2, depth, free, back, max_gap=0.02)
    assert (own[free] == 1).all()
    # a piece touching no segment stays out
    lone = np.zeros_like(free)
    lone[0, 0] = True
    own, _ = own_pieces(labels, 2, depth, lone, np.where(lone, 0.6, fdepth), max_gap=0.02)
    assert (own == labels).all()


@pytest.mark.slow
def test_a_cup_behind_a_straw_in_no_segment_is_seen_hidden_under_the_kinect_model():
    """gen-0-115 (7 objects; generator seed 0): cup9's straw crosses in front of cup5; its part
    in the height band is a cluster under the size cut and its top links to no segment, so
    cup5 lost that TOU (ratio 0.49, truth 1.0)."""
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    sc = generate_one(0, 115).scenario.with_noise("kinect")
    bf = render_scenarios([(sc, (sc.seed,))])[0]
    pp = PerceptionParams(seed=bf.seed)

    def cup5(params):
        p = perceive(bf.frame, params)
        s = compare(bf.truth, bf.label_to_object, p, params, exclude=bf.off_table)
        d = next(d for d in s.details if d["truth"] == "cup5")
        return abs(d["ratio"] - d["ratio_truth"]), s

    err_before, before = cup5(pp.with_changes(piece_max_gap=0.0))
    err_after, after = cup5(pp)
    assert err_before > 0.3 and err_after < 0.1
    assert after.false_positive <= before.false_positive and after.false_negative <= before.false_negative


def test_a_piece_is_one_surface_not_a_near_pixel_and_the_background_past_it():
    """gen-0-108: one pixel of a cup's rim (0.645 m) in no segment next to the background seen
    past the cup (0.97 m, above the table band's floor, in no segment either): as one piece the
    median over its one touching pixel gave the cup 512 px of background (its TOT 392 -> 525).
    A 4-neighbour more than the gap away is a depth step: no piece across it."""
    labels = np.zeros((12, 20), np.int32)
    labels[2:10, 0:6] = 1
    depth = np.where(labels == 1, 0.64, np.inf)
    free = np.zeros(labels.shape, bool)
    free[5, 6] = True                           # the rim's pixel, beside the cup
    free[2:10, 7:16] = True                     # the background past it
    fdepth = np.where(free, 0.97, depth)
    fdepth[5, 6] = 0.645
    own, _ = own_pieces(labels, 1, depth, free, fdepth, max_gap=0.02)
    assert (own[2:10, 7:16] == 0).all()
