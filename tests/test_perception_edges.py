"""Who occludes whom under the sensor's edge effects (issue 24 item 6): the mixed depths along
a shared edge (`occlusion_stats(..., inward_px)`), on hand-made label images and one rendered
generated scene."""

import numpy as np
import pytest

from scene.perception.occlusion import occlusion_stats

def test_mixed_edge_depths_are_decided_inside_the_objects():
    """The far object's edge pixels carry the near one's depth (the sensor's mixed pixels at
    the edge): its edge and the occluder's are at one depth, so the edge leaves the pair
    undecided; three pixels in, each object has its own depth."""
    labels = np.zeros((14, 30), np.int32)
    labels[2:12, 3:15] = 1
    labels[2:12, 15:27] = 2
    depth = np.where(labels == 1, 0.70, np.where(labels == 2, 0.60, np.inf))
    depth[2:12, 14] = 0.60                      # the far object's column next to the near one
    plain = occlusion_stats(labels, 2, depth)
    assert plain.touch[0, 1] == 10 and plain.tou.sum() == 0
    st = occlusion_stats(labels, 2, depth, inward_px=3, inward_margin=0.01)
    assert st.tou[0, 1] == 10 and st.tou[1, 0] == 0
    assert (st.tot == plain.tot).all() and (st.touch == plain.touch).all()
    # within the inward margin: still undecided
    near = np.where(labels == 2, 0.695, depth)
    near[2:12, 14] = 0.695
    assert occlusion_stats(labels, 2, near, inward_px=3, inward_margin=0.01).tou.sum() == 0


def test_a_pair_the_edge_decides_is_not_changed_inside():
    labels = np.zeros((14, 30), np.int32)
    labels[2:12, 3:15] = 1
    labels[2:12, 15:27] = 2
    depth = np.where(labels == 1, 0.60, np.where(labels == 2, 0.70, np.inf))
    depth[2:12, 14] = 0.80                      # at the edge 1 is behind 2; inside it is in front
    depth[2:12, 15] = 0.70
    st = occlusion_stats(labels, 2, depth, inward_px=3)
    assert st.tou[0, 1] == 10 and st.tou[1, 0] == 0


@pytest.mark.slow
def test_a_cup_behind_a_straw_cup_is_seen_occluded_under_the_kinect_model():
    """gen-0-109 (8 objects; generator seed 0): cup2 stands behind cup6 and its straws; along
    their shared edge the sensor gives cup2's edge pixels cup6's depth, so the edge left the
    pair undecided and the relation (and 60 px of cup2's TOU) was missed."""
    from tests.helpers import generated_kinect_frame, perceived_relations

    bf, pp, t = generated_kinect_frame(109)
    assert ("cup6", "cup2") in t.relations

    before, sc_before = perceived_relations(bf, t, pp.with_changes(edge_inward_px=0))
    after, sc_after = perceived_relations(bf, t, pp)
    assert ("cup6", "cup2") not in before and ("cup6", "cup2") in after
    assert sc_after.false_negative < sc_before.false_negative
    assert sc_after.false_positive <= sc_before.false_positive
