"""Failure classes the bench found on generated scenes (`dishbot bench perception --generated`),
each at the size of the smallest scene that shows it, on ray-cast frames (fast)."""

import dataclasses

import numpy as np

from scene.perception.params import PerceptionParams
from scene.perception.perceive import perceive
from scene.perception.synthetic import TABLE_LABEL, Box, Cylinder, render

BLOCKS = [Box("a", (0.47, -0.0425, 0.0), (0.53, -0.0075, 0.06)), Box("b", (0.47, 0.0075, 0.0), (0.53, 0.0425, 0.06))]


def test_a_hole_between_two_objects_side_by_side_at_one_depth_does_not_join_them():
    """Two narrow blocks 1.5 cm apart at the same distance (too narrow for the touching-object
    split's cores, as partly hidden objects are), the sensor's hole over the table between them
    (rows whose both ends are the blocks, at one depth): the hole filling took it for one
    surface's small hole and joined them across it (gen-0-010: two cups, one object). The
    colour camera sees the table there: it is table, or stays empty."""
    frame = render(BLOCKS)
    depth = frame.depth.copy()
    la = next(k for k, n in frame.label_to_object.items() if n == "a")
    lb = next(k for k, n in frame.label_to_object.items() if n == "b")
    holes = 0
    for r in range(depth.shape[0]):
        ca, cb = np.flatnonzero(frame.label[r] == la), np.flatnonzero(frame.label[r] == lb)
        if len(ca) and len(cb):
            lo, hi = min(ca.max(), cb.max()), max(ca.min(), cb.min())
            gap = np.arange(lo + 1, hi)
            gap = gap[frame.label[r, gap] == TABLE_LABEL]
            if abs(depth[r, lo] - depth[r, hi]) < 0.005 * depth[r, lo] and len(gap):
                depth[r, gap] = np.nan
                holes += len(gap)
    assert holes > 200
    p = perceive(dataclasses.replace(frame, depth=depth))
    assert len(p.objects) == 2
    assert len(perceive(frame).objects) == 2


def test_a_mug_handle_seen_apart_from_its_body_is_part_of_it():
    """A mug's handle behind its body, its join to the wall hidden: a small segment that
    floats above the table (every object stands on it) joins the object in front of it
    (gen-0-005: one mug seen as two objects). A small object standing on the table stays."""
    cup = Cylinder("cup", 0.5, 0.0)
    handle = Box("handle", (0.515, 0.042, 0.022), (0.527, 0.070, 0.080))
    p = perceive(render([cup, handle]))
    assert len(p.objects) == 1
    apart = perceive(render([cup, handle]), PerceptionParams(part_max_extent=0.0))
    assert len(apart.objects) == 2                      # the rule is what joins them
    standing = Box("peg", (0.515, 0.042, 0.0), (0.527, 0.070, 0.080))
    assert len(perceive(render([cup, standing])).objects) == 2


def _sliver():
    """A cup and, behind it, a red box of which only a sliver beside the cup is in view (a low
    camera): 124 px visible, 112 of them left after the depth's clean-up, under the 120 px size
    cut (gen-0-052's red block behind a cup: 125 visible pixels in pieces of 55, 36 and 14)."""
    cup = Cylinder("cup", 0.50, 0.0)
    block = Box("block", (0.60, -0.011, 0.0), (0.66, 0.049, 0.06), colour=(190, 30, 25))
    frame = render([cup, block], eye=(-0.25, 0.0, 0.3))
    lb = next(k for k, n in frame.label_to_object.items() if n == "block")
    return frame, frame.label == lb


def test_a_toys_sliver_under_the_size_cut_is_an_object_of_its_own():
    """Pieces under the size cut that together make a toy (most of their pixels of a toy's
    colour, together 80 px or more, no wider or higher than that toy, beside no segment of its
    colour) are a segment (perceive._toy_pieces): before, the block was not seen at all."""
    frame, truth = _sliver()
    assert 120 < truth.sum() < 130
    before = perceive(frame, PerceptionParams(toy_piece_pixels=0))
    assert len(before.objects) == 1                       # the cup only: the block was lost
    p = perceive(frame)
    assert len(p.objects) == 2
    block = max(p.objects, key=lambda o: (o.mask & truth).sum())
    assert (block.mask & truth).sum() > 100 and (block.mask & ~truth).sum() <= 5
    assert 0 in block.occluders                           # behind the cup
    # cut in two by a bar in front (pieces of 101 and 60 px): the larger is the toy, the smaller
    # given to it across the bar (perceive._attach_small, after the toys' pieces: gen-0-004's
    # block top seen in two pieces either side of a straw)
    bar = Box("bar", (0.44, 0.02, 0.076), (0.446, 0.12, 0.081), colour=(242, 242, 237))
    block = Box("block", (0.60, -0.009, 0.0), (0.66, 0.051, 0.06), colour=(190, 30, 25))
    frame = render([Cylinder("cup", 0.50, 0.0), block, bar], eye=(-0.25, 0.0, 0.3))
    truth = frame.label == next(k for k, n in frame.label_to_object.items() if n == "block")
    assert len(perceive(frame, PerceptionParams(toy_piece_pixels=0)).objects) == 2    # cup and bar
    p = perceive(frame)
    assert len(p.objects) == 3
    assert max((o.mask & truth).sum() for o in p.objects) > 140
    # a red piece under the size cut higher than any block (a red straw's top) is no block;
    # the same piece standing on the table is one
    cup = Cylinder("cup", 0.50, 0.0)
    for base, count in ((0.09, 1), (0.0, 2)):
        piece = Box("piece", (0.50, 0.10, base), (0.5045, 0.1045, base + 0.04), colour=(190, 30, 25))
        frame = render([cup, piece], eye=(-0.25, 0.0, 0.3))
        assert len(perceive(frame).objects) == count
