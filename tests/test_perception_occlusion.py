"""TOT, TOU, who occludes whom and the merge rule, on hand-made label images."""

import numpy as np
import pytest

from planning.model import occlusion_ratio
from scene.perception.draw import edge_mask
from scene.perception.occlusion import merge_groups, occlusion_stats


def _square_labels():
    lab = np.zeros((30, 40), np.int32)
    lab[5:15, 5:15] = 1           # a 10 x 10 square
    return lab


def test_tot_of_a_square_is_its_border():
    lab = _square_labels()
    st = occlusion_stats(lab, 1, np.ones(lab.shape))
    assert st.tot[0] == 4 * 10 - 4
    assert st.tou.sum() == 0 and st.ratio(0) == 0.0


def test_tot_at_the_image_border_counts_outside_as_not_in_mask():
    lab = np.zeros((10, 10), np.int32)
    lab[:, :] = 1
    st = occlusion_stats(lab, 1, np.ones(lab.shape))
    assert st.tot[0] == 36
    assert st.tot[0] == edge_mask(lab).sum()


def test_tou_counts_pixels_of_the_occluded_touching_the_nearer_object():
    lab = np.zeros((30, 40), np.int32)
    lab[5:15, 5:15] = 1            # far object
    lab[5:15, 15:25] = 2           # near object, sharing a vertical edge of 10 pixels
    depth = np.where(lab == 1, 1.0, 0.9)
    st = occlusion_stats(lab, 2, depth, margin=0.005)
    assert st.touch[0, 1] == 10 and st.touch[1, 0] == 10
    assert st.tou[0, 1] == 10 and st.tou[1, 0] == 0      # 2 occludes 1, not the reverse
    assert st.occluders(0) == {1: 10} and st.occluders(1) == {}
    assert st.ratio(0) == pytest.approx(occlusion_ratio(36, 10))


def test_diagonal_contact_counts_in_the_8_neighbourhood():
    lab = np.zeros((10, 10), np.int32)
    lab[2:4, 2:4] = 1
    lab[4:6, 4:6] = 2
    st = occlusion_stats(lab, 2, np.where(lab == 2, 0.5, 1.0))
    assert st.tou[0, 1] == 1


def test_equal_depth_is_no_occlusion():
    lab = np.zeros((20, 20), np.int32)
    lab[5:10, 5:10] = 1
    lab[5:10, 10:15] = 2
    st = occlusion_stats(lab, 2, np.ones(lab.shape), margin=0.005)
    assert st.tou.sum() == 0 and st.touch[0, 1] == 5


def test_depth_is_decided_at_the_touching_pixels_not_the_whole_object():
    lab = np.zeros((20, 30), np.int32)
    lab[5:15, 5:15] = 1
    lab[5:15, 15:25] = 2
    depth = np.full(lab.shape, 1.0)
    depth[lab == 2] = 2.0             # object 2 is far on average ...
    depth[5:15, 15] = 0.5             # ... but its column touching 1 is nearer
    st = occlusion_stats(lab, 2, depth)
    assert st.tou[0, 1] == 10 and st.tou[1, 0] == 0


def test_several_occluders_sum_per_occluder():
    lab = np.zeros((30, 30), np.int32)
    lab[10:20, 10:20] = 1
    lab[10:20, 20:25] = 2
    lab[20:25, 10:20] = 3
    depth = np.where(lab == 1, 1.0, 0.5)
    st = occlusion_stats(lab, 3, depth)
    assert st.occluders(0) == {1: 10, 2: 10}
    assert st.ratio(0) == pytest.approx(occlusion_ratio(36, 20))


def test_merge_rule_needs_both_high_ratio_and_close_centroids():
    lab = np.zeros((30, 30), np.int32)
    lab[10:12, 10:20] = 1             # a thin sliver (TOT 20) ...
    lab[12:20, 10:20] = 2             # ... whose whole lower edge touches a nearer segment
    depth = np.where(lab == 1, 1.0, 0.9)
    st = occlusion_stats(lab, 2, depth)
    assert occlusion_ratio(st.tot[0], st.tou[0, 1]) > 0.5
    near = np.array([[0.5, 0.0, 0.05], [0.52, 0.0, 0.05]])
    far = np.array([[0.5, 0.0, 0.05], [0.60, 0.0, 0.05]])
    assert merge_groups(st, near, 0.5, 0.08) == [[0, 1]]
    assert merge_groups(st, far, 0.5, 0.08) == [[0], [1]]
    lab2 = np.zeros((30, 30), np.int32)
    lab2[5:20, 5:20] = 1
    lab2[5:20, 20:22] = 2             # small ratio on the big one, none on the near one
    st2 = occlusion_stats(lab2, 2, np.where(lab2 == 1, 1.0, 0.9))
    assert merge_groups(st2, near, 0.5, 0.08) == [[0], [1]]


def test_touching_segments_too_close_to_be_two_objects_are_one_if_their_union_fits():
    """gen-2-005: a cup cut in two by the touching split, its halves side by side (neither
    hides the other: no ratio), their centroids 3.8 cm apart: one object when the union fits
    one (`can_join`), two when it does not or when they are farther apart."""
    lab = np.zeros((30, 30), np.int32)
    lab[5:25, 5:15] = 1
    lab[5:25, 15:25] = 2
    st = occlusion_stats(lab, 2, np.ones((30, 30)))
    assert st.tou.sum() == 0 and st.touch[0, 1] > 0
    close = np.array([[0.60, 0.0, 0.07], [0.60, 0.038, 0.07]])
    apart = np.array([[0.60, 0.0, 0.07], [0.60, 0.045, 0.07]])
    assert merge_groups(st, close, 0.5, 0.08) == [[0], [1]]                 # the paper's rule alone
    assert merge_groups(st, close, 0.5, 0.08, close_m=0.04) == [[0, 1]]
    assert merge_groups(st, apart, 0.5, 0.08, close_m=0.04) == [[0], [1]]
    assert merge_groups(st, close, 0.5, 0.08, close_m=0.04, can_join=lambda m: False) == [[0], [1]]
    lab[5:25, 15] = 0                                                        # not touching
    lab[5:25, 14] = 0
    lab[5:25, 16] = 0
    st = occlusion_stats(lab, 2, np.ones((30, 30)))
    assert merge_groups(st, close, 0.5, 0.08, close_m=0.04) == [[0], [1]]
