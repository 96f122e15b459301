"""Segmentation's failure classes that `dishbot bench perception --generated` found, each in the
smallest generated scene that shows it (a Drake render under the Kinect model, scored against
the label image), and the rules that fixed them on small arrays (fast): segments wider than
one object split (scene/perception/oversize.py), toys against cups split by colour, the merge
rule kept to one object, the pieces of a cut object joined, TOT/TOU across the sensor's gaps and
over a straw's top (scene/perception/occlusion.py)."""

import numpy as np
import pytest

from scene.perception.occlusion import bridge_gaps, overhang
from scene.perception.oversize import Footprints, extent, fits_one, fragment_groups, kind_width, limit

# generated scene (generator seed 0) -> what the code before these rules got wrong there
CASES = {
    68: "a toy cut in two by a nearer object was two objects (its pieces are joined)",
    160: "two touching cups joined by the clustering were one (a segment wider than a cup is split)",
    155: "the paper's merge rule joined a cup and a toy in front of it (a union wider than one object)",
    23: "a cup cut in two by its neighbour's straw, whose top rises above the height band",
    10: "a duck pressed against a cup at one depth was one object with it (split by colour)",
}


@pytest.fixture(scope="module")
def generated():
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios

    jobs = [(generate_one(0, k).scenario.with_noise("kinect"), None) for k in CASES]
    frames = render_scenarios([(sc, (sc.seed,)) for sc, _ in jobs])
    return {k: bf for k, bf in zip(CASES, frames)}


@pytest.mark.slow
@pytest.mark.parametrize("k", list(CASES), ids=[f"gen-0-{k:03d}" for k in CASES])
def test_every_object_of_the_generated_scene_is_one_segment(generated, k):
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    bf = generated[k]
    pp = PerceptionParams(seed=bf.seed)
    sc = compare(bf.truth, bf.label_to_object, perceive(bf.frame, pp), pp, exclude=bf.off_table)
    assert (sc.split, sc.merged) == ([], []), CASES[k]
    assert sc.count_exact, CASES[k]


def test_the_widest_pose_of_each_kind_comes_from_its_solid():
    cup, cup_top = kind_width("cup")                    # standing, with a handle
    lying, lying_top = kind_width("cup", lying=True)
    assert 0.095 < cup < 0.105 and abs(cup_top - 0.095) < 1e-3
    assert lying > cup and lying_top < cup_top
    assert 0.084 < kind_width("block")[0] < 0.086     # a 6 cm cube's diagonal
    # a low cup segment may be a lying cup's, a tall one only a standing cup's
    assert limit("cup", lying_top) > limit("cup", cup_top)
    assert limit("unknown", cup_top) == limit("cup", cup_top)
    face = np.c_[np.linspace(0.0, 0.05, 40), np.zeros(40)]      # half of a red wall 8.5 cm high
    assert fits_one(face, "block", 0.06) and not fits_one(face, "block", 0.085)


def test_a_segment_two_cups_wide_does_not_fit_one():
    rng = np.random.default_rng(0)
    ring = lambda cx: np.c_[cx + 0.04 * np.cos(a := rng.uniform(0, np.pi, 300)), 0.04 * np.sin(a)]
    one, two = ring(0.0), np.vstack([ring(0.0), ring(0.081)])
    assert fits_one(one, "cup", 0.095) and not fits_one(two, "cup", 0.095)
    flying = np.vstack([one, [[0.3, 0.3]]])             # one flying pixel does not widen it
    assert abs(extent(flying) - extent(one)) < 0.005


def test_gaps_are_bridged_but_never_across_the_table():
    labels = np.zeros((5, 7), np.int32)
    labels[:, :3] = 1
    labels[:, 4:] = 2
    depth = np.where(labels == 1, 1.0, 0.8).astype(np.float32)
    depth[:, 3] = np.inf
    passable = np.ones_like(labels, bool)
    grown, z = bridge_gaps(labels, depth, passable, 1)
    assert (grown[:, 3] == 1).all() and (z[:, 3] == 1.0).all()     # the first neighbour: above, below, left
    table = passable.copy()
    table[:, 3] = False                                             # the camera sees the table there
    same, _ = bridge_gaps(labels, depth, table, 1)
    assert (same == labels).all()
    assert bridge_gaps(labels, depth, passable, 0)[0] is labels


def test_a_straw_above_the_band_belongs_to_its_cup_only_when_linked_to_it_alone():
    labels = np.zeros((6, 6), np.int32)
    labels[4:, 0:3] = 1                         # the straw's cup
    labels[4:, 4:] = 2
    above = np.zeros_like(labels, bool)
    above[:4, 1] = True                          # the straw's top, linked to segment 1
    above[:4, 5] = True                          # something above the band linked to segment 2
    links = np.zeros_like(labels)
    links[labels == 1] = 1
    links[:4, 1] = 1
    links[labels == 2] = 2
    links[:4, 5] = 2
    out = overhang(labels, links, above)
    assert (out[:4, 1] == 1).all() and (out[:4, 5] == 2).all()
    links[4:, 2] = 2                             # now link 2 joins both segments (the arm between): ambiguous
    out = overhang(labels, links, above)
    assert (out[:4, 5] == 0).all() and (out[:4, 1] == 1).all()


class _Feet(Footprints):
    def __init__(self, xy, kinds):
        self.xy = xy
        self.top = [0.095] * len(xy)
        self.count = [len(p) for p in xy]
        self.votes = [{k: len(p)} for p, k in zip(xy, kinds)]


def test_pieces_behind_one_occluder_are_joined_when_they_fit_one_object_of_one_kind():
    left = np.c_[np.linspace(-0.04, -0.01, 50), np.zeros(50)]
    right = np.c_[np.linspace(0.01, 0.04, 50), np.zeros(50)]
    far = right + [0.09, 0.0]
    post = np.c_[np.zeros(20), np.linspace(0.0, 0.01, 20)]
    tou = np.zeros((4, 4), int)
    tou[0, 3] = tou[1, 3] = tou[2, 3] = 5        # the post (3) occludes 0, 1 and 2
    groups = fragment_groups(tou, _Feet([left, right, far, post], ["cup", "cup", "cup", "cup"]))
    assert groups == [[0, 1], [2], [3]]          # 2 would make it two cups wide
    assert fragment_groups(tou, _Feet([left, right, far, post], ["cup", "duck", "cup", "cup"])) == [[0], [1], [2], [3]]
    assert fragment_groups(np.zeros((4, 4), int), _Feet([left, right, far, post], ["cup"] * 4)) == [[0], [1], [2], [3]]
