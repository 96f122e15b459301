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
    from tests.helpers import generated_kinect_frame, perceived_relations

    bf, pp, t = generated_kinect_frame(68)

    def scored(params):
        s = perceived_relations(bf, t, params)[1]
        return s, {d["truth"]: abs(d["ratio"] - d["ratio_truth"]) for d in s.details if d["truth"]}

    before, err_before = scored(pp.with_changes(outline_rounds=0))
    after, err_after = scored(pp)
    assert err_before["toy2"] > 0.2 and err_after["toy2"] < err_before["toy2"] - 0.04
    assert sum(err_after.values()) < sum(err_before.values())
    assert after.count_exact and before.count_exact
    assert (after.true_positive, after.false_positive, after.false_negative) == \
        (before.true_positive, before.false_positive, before.false_negative)


def _strip_scene(strip_colour):
    """Two objects (1 left, 2 right and nearer) whose masks touch along a column the depth
    closed; in the colour image that column (the outline of 1) shows `strip_colour`."""
    labels = np.zeros((20, 30), np.int32)
    labels[4:16, 4:15] = 1
    labels[4:16, 15:26] = 2
    depth = np.where(labels == 1, 0.70, np.where(labels == 2, 0.60, np.inf))
    table = (180, 160, 120)
    rgb = np.zeros((20, 30, 3), np.uint8)
    rgb[:] = table
    rgb[labels == 1] = (235, 235, 235)                              # a white cup
    rgb[labels == 2] = (200, 30, 30)                                # a red block
    rgb[4:16, 14] = strip_colour
    return labels, depth, rgb, table


def test_a_contact_across_a_strip_of_table_colour_is_none():
    """Two objects a pixel or two apart: the depth masks touch, the colour camera sees the
    table between them (gen-0-132: cup4 and cup3, 2-3 px apart, were a false relation)."""
    from scene.perception.dirt import lab
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import contacts_seen_in_colour

    pp = PerceptionParams()
    labels, depth, rgb, table = _strip_scene((180, 160, 120))
    table_lab = lab(np.array([table], np.uint8))[0]
    st = occlusion_stats(labels, 2, depth)
    assert st.tou[0, 1] == 12                                       # the masks say: 2 hides 1
    seen = contacts_seen_in_colour(st, labels, 2, rgb, table_lab, pp)
    assert seen.tou.sum() == 0 and seen.touch.sum() == 0 and not seen.nearer.any()
    assert (seen.tot == st.tot).all()
    # the same strip in the object's own colour: a contact, kept as it was
    labels, depth, rgb, _ = _strip_scene((235, 235, 235))
    st = occlusion_stats(labels, 2, depth)
    kept = contacts_seen_in_colour(st, labels, 2, rgb, table_lab, pp)
    assert (kept.tou == st.tou).all() and (kept.touch == st.touch).all()
    # a contact only partly across the table's colour: kept whole (TOU unchanged)
    labels, depth, rgb, _ = _strip_scene((180, 160, 120))
    rgb[10:16, 14] = (235, 235, 235)
    st = occlusion_stats(labels, 2, depth)
    part = contacts_seen_in_colour(st, labels, 2, rgb, table_lab, pp)
    assert (part.tou == st.tou).all()


@pytest.mark.slow
def test_two_cups_apart_by_a_strip_of_table_are_no_occluder_relation_under_the_kinect_model():
    """gen-0-132 (7 objects; generator seed 0): cup4 and cup3 stand 2-3 px apart in the image;
    the depth closes the strip and cup4 was seen occluding cup3 (7 px of TOU)."""
    from tests.helpers import generated_kinect_frame, perceived_relations

    bf, pp, t = generated_kinect_frame(132)
    assert ("cup4", "cup3") not in t.relations

    before, sc_before = perceived_relations(bf, t, pp.with_changes(contact_table_chroma=0))
    after, sc_after = perceived_relations(bf, t, pp)
    assert ("cup4", "cup3") in before and ("cup4", "cup3") not in after
    assert sc_after.false_positive < sc_before.false_positive
    assert sc_after.true_positive == sc_before.true_positive
