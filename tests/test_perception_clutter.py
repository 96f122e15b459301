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
