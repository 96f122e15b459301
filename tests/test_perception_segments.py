"""Segmentation's failure classes that `dishbot bench perception --generated` found, each in the
smallest generated scene that shows it (a Drake render under the Kinect model, scored against
the label image), and the rules that fixed them on small arrays (fast): segments wider than
one object split (scene/perception/oversize.py), toys against cups split by colour, the merge
rule kept to one object, the pieces of a cut object joined, TOT/TOU across the sensor's gaps and
over a straw's top (scene/perception/occlusion.py), parts seen apart (a handle, a straw's top)
joined, a row of touching cups split at their axes (and a cup with the band of the next as
wide as a mug, when the band reaches the table), pieces under the minimum size behind a
straw given to the segment they were cut from."""

import numpy as np
import pytest

from scene.perception.occlusion import bridge_gaps, overhang
from scene.perception.oversize import Footprints, bridged_groups, extent, fits_one, fragment_groups, kind_width, limit

# generated scene (generator seed 0) -> what the code before these rules got wrong there
CASES = {
    68: "a toy cut in two by a nearer object was two objects (its pieces are joined)",
    160: "two touching cups joined by the clustering were one (a segment wider than a cup is split)",
    155: "the paper's merge rule joined a cup and a toy in front of it (a union wider than one object)",
    23: "a cup cut in two by its neighbour's straw, whose top rises above the height band",
    10: "a duck pressed against a cup at one depth was one object with it (split by colour)",
    58: "a mug's handle seen apart, its box widened past 3 cm by flying pixels, was an object",
    78: "a cup cut in two by a toy in front, one piece in shadow (no kind's colour), was two",
    51: "a red straw's top seen apart from its cup (a block's colour, above any block) was an object",
    62: "a mug's handle seen apart that also borders the toy seen through its loop was an object",
    103: "a cup behind two crossing straws, cut into pieces under the minimum size, was not found",
    156: "a toy in a cup's shadow, past a table strip, took the depth of the toy left of it: a second object",
    71: "a cup and the band of the one beside it (cut off by a straw) were one segment as wide as a mug",
    52: "a red block's sliver behind a cup (125 px) cut by the sensor into pieces under the size cut was lost",
    4: "a red block's top behind a cup, in pieces under the size cut either side of a straw, was lost",
}
# generated scene -> what the code before got wrong there, and what is scored: the segments only
SEGMENT_CASES = {
    103: "a row of eight touching cups seen from a low camera was one segment (split at the cups' axes)",
}
# (generator seed, scene, world seed) -> the same, on scenes of other generator seeds (None: the
# bench's world, the scenario's seed), or in the world an episode of it met (`dishbot run
# gen-2-003.yaml` draws the world from the scenario's seed's child: planning.seeds.child_seeds)
EPISODE_CASES = {
    (2, 3, 3119588018): "a tower in a cup's projector shadow, seen as its top and a piece of its foot, was two objects",
    (1, 179, None): "a red block beside a cup, all of its face in the cup's projector shadow, was not seen",
    (1, 124, None): "a straw's top end seen apart above its cup's rim, bordering no segment, was an object",
    (2, 5, None): "a cup with straws between two others, cut in two by the touching split (centroids 3.8 cm "
                  "apart), was two objects (in its episode a dirty phantom the robot could not reach)",
    (1, 161, None): "a toy cut in two in a cup's projector shadow (centroids 1.4 cm apart) was two objects",
}
# what is still wrong in those frames, another failure class (issue 24, item 6: not fixed yet)
EPISODE_KNOWN_MERGED = {(2, 5, None): [["cup3", "cup4"]]}   # two cups behind a third, one segment


@pytest.fixture(scope="module")
def generated():
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios

    cases = list(dict.fromkeys(list(CASES) + list(SEGMENT_CASES)))
    jobs = [(generate_one(0, k).scenario.with_noise("kinect"), None) for k in cases]
    jobs += [(generate_one(g, k).scenario.with_noise("kinect"), seed) for g, k, seed in EPISODE_CASES]
    frames = render_scenarios([(sc, (sc.seed if seed is None else seed,)) for sc, seed in jobs])
    return dict(zip(cases + list(EPISODE_CASES), frames))


def _scored(bf):
    """Perception's score on the rendered generated frame `bf` (the bench's)."""
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    pp = PerceptionParams(seed=bf.seed)
    return compare(bf.truth, bf.label_to_object, perceive(bf.frame, pp), pp, exclude=bf.off_table)


@pytest.mark.slow
@pytest.mark.parametrize("k", list(CASES), ids=[f"gen-0-{k:03d}" for k in CASES])
def test_every_object_of_the_generated_scene_is_one_segment(generated, k):
    sc = _scored(generated[k])
    assert (sc.split, sc.merged) == ([], []), CASES[k]
    assert sc.count_exact, CASES[k]


@pytest.mark.slow
@pytest.mark.parametrize("case", list(EPISODE_CASES), ids=[f"gen-{g}-{k:03d}" + (f"-world-{w}" if w else "") for g, k, w in EPISODE_CASES])
def test_every_object_of_the_episodes_world_is_one_segment(generated, case):
    sc = _scored(generated[case])
    known = EPISODE_KNOWN_MERGED.get(case, [])
    assert (sc.split, sc.merged) == ([], known), EPISODE_CASES[case]
    assert sc.count_exact or known, EPISODE_CASES[case]


@pytest.mark.slow
@pytest.mark.parametrize("k", list(SEGMENT_CASES), ids=[f"gen-0-{k:03d}" for k in SEGMENT_CASES])
def test_no_object_of_the_generated_scene_is_split_or_merged(generated, k):
    sc = _scored(generated[k])
    assert (sc.split, sc.merged) == ([], []), SEGMENT_CASES[k]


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
        self.low = [0.0] * len(xy)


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


def test_a_toys_sliver_made_of_pieces_joins_a_piece_behind_the_same_occluder_only_within_the_toys_width():
    """gen-0-004: two red blocks side by side behind two cups, the first one's top face seen
    as a sliver under the size cut (a segment of pieces, perceive._toy_pieces), the other's as
    a segment. Their union behind the same cup is 9.5 cm wide: within a block's 8.5 cm and the
    sensor's 1.2 cm slack, so the pieces rule made them one block (two blocks in one segment).
    A union with a sliver made of pieces must fit the kind's own width, as a sliver given to a
    segment must (perceive._attach_small)."""
    sliver = np.c_[np.linspace(-0.0475, -0.0225, 40), np.zeros(40)]
    other = np.c_[np.linspace(0.0075, 0.0475, 60), np.zeros(60)]
    cup = np.c_[np.zeros(20), np.linspace(0.0, 0.01, 20)]
    tou = np.zeros((3, 3), int)
    tou[0, 2] = tou[1, 2] = 5                    # the cup (2) occludes both
    feet = _Feet([sliver, other, cup], ["block", "block", "cup"])
    feet.top = [0.06, 0.06, 0.095]
    assert fragment_groups(tou, feet) == [[0, 1], [2]]
    feet.tight = np.array([True, False, False])
    assert fragment_groups(tou, feet) == [[0], [1], [2]]


def _tower_in_shadow():
    """A tower's top (label 1) and foot (2) seen apart, a cup (3) nearer on their right: 40 x 40 px."""
    labels = np.zeros((40, 40), np.int32)
    labels[2:9, 5:16] = 1
    labels[20:31, 5:16] = 2
    labels[:, 20:36] = 3
    z = np.where(labels == 3, 0.6, np.where(labels > 0, 0.7, np.inf))
    top = np.c_[np.linspace(-0.019, 0.019, 30), np.zeros(30)]
    foot = np.c_[np.linspace(-0.03, 0.03, 40), np.full(40, 0.01)]
    cup = np.c_[np.full(30, 0.0), np.linspace(0.06, 0.1, 30)]
    feet = _Feet([top, foot, cup], ["tower", "tower", "cup"])
    feet.top = [0.09, 0.03, 0.095]
    return labels, z, feet


def test_a_toy_in_a_nearer_objects_shadow_seen_as_two_segments_is_one_when_both_lie_behind_it():
    """gen-2-003 in its episode's world (seed 3119588018): a tower behind a cup, in the cup's
    projector shadow, was seen as its top over the cup's rim and a piece of its foot, with no
    depth between the foot and the cup: two ids for one toy. The colour camera sees the tower's
    colours there (`bridge`: pixels in no segment of a toy's colour, not proven table): the
    foot lies behind the cup that hides the top, so they are one tower (oversize.bridged_groups),
    when they fit one. The toy's colour between the two pieces alone joins nothing."""
    from scene.perception.occlusion import occlusion_stats

    labels, z, feet = _tower_in_shadow()
    z = z.astype(np.float32)
    none = np.zeros(labels.shape, bool)
    tou = occlusion_stats(labels, 3, z)             # (nothing touches)
    tou.tou[0, 2] = tou.touch[0, 2] = 6             # the cup occludes the top
    apart = occlusion_stats(labels, 3, z)
    groups = [[0], [1], [2]]
    between = none.copy()
    between[9:20, 8:13] = True                      # the tower's middle, seen in colour only
    assert bridged_groups(groups, labels, feet, lambda: between, 20, tou, z, 0.005) == groups
    assert bridged_groups(groups, labels, feet, lambda: none, 20, tou, z, 0.005) == groups
    beside = none.copy()
    beside[22:29, 16:20] = True                     # the foot's part in the cup's shadow
    assert bridged_groups(groups, labels, feet, lambda: beside, 20, tou, z, 0.005) == [[0, 1], [2]]
    assert bridged_groups(groups, labels, feet, lambda: beside, 20, apart, z, 0.005) == groups
    # touching each other (left to the other rules), farther than the reach, or a union wider
    # than one tower: apart
    touching = occlusion_stats(labels, 3, z)
    touching.tou[0, 2] = touching.touch[0, 2] = 6
    touching.touch[0, 1] = 3
    assert bridged_groups(groups, labels, feet, lambda: beside, 20, touching, z, 0.005) == groups
    assert bridged_groups(groups, labels, feet, lambda: beside, 2, tou, z, 0.005) == groups
    feet.xy[1] = feet.xy[1] + [0.08, 0.0]
    assert bridged_groups(groups, labels, feet, lambda: beside, 20, tou, z, 0.005) == groups


def test_pieces_behind_something_nearer_that_is_no_segment_are_joined(monkeypatch):
    """gen-1-001 in its episode's world (13 objects), the first frame: a cup cut in two by the
    straw of a cup in front of it, the straw's top above the height band and in no segment:
    its 197-pixel piece got a second id (a phantom). What is nearer but no segment occludes
    too, for joining the pieces of one object: here a thin bar above the band, in front of a
    cup (a thin plate no higher than a straw's top, 16-24.5 cm up), cuts it in two halves that
    are joined; without that rule they stay two segments."""
    import importlib

    from scene.perception.params import PerceptionParams
    from scene.perception.synthetic import Box, Cylinder, render

    perceive = importlib.import_module("scene.perception.perceive")
    bar = Box("bar", (0.58, -0.004, 0.16), (0.76, 0.004, 0.245), colour=(150, 20, 20))
    f = render([Cylinder("cup", 0.5, 0.0), bar], eye=(1.0, 0.0, 0.55), target=(0.6, 0.0, 0.0),
               fov_y_deg=43.0, width=320, height=240)
    cup = f.label == next(k for k, v in f.label_to_object.items() if v == "cup")
    p = perceive.perceive(f, PerceptionParams())
    assert len(p.objects) == 1 and abs(p.objects[0].pixels - cup.sum()) < 0.1 * cup.sum()
    monkeypatch.setattr(perceive, "_unsegmented_tou", lambda labels, n, *a, **k: np.zeros((n, 0), np.int64))
    assert len(perceive.perceive(f, PerceptionParams()).objects) == 2


def test_a_piece_of_no_kinds_colour_joins_a_piece_behind_the_same_occluder():
    left = np.c_[np.linspace(-0.04, -0.01, 50), np.zeros(50)]
    right = np.c_[np.linspace(0.01, 0.04, 50), np.zeros(50)]
    post = np.c_[np.zeros(20), np.linspace(0.0, 0.01, 20)]
    tou = np.zeros((3, 3), int)
    tou[0, 2] = tou[1, 2] = 5
    shaded = _Feet([left, right, post], ["cup", "cup", "cup"])
    shaded.votes[1] = {}                          # a piece in shadow: no kind's colour
    assert shaded.kind([1]) == "unknown"
    assert fragment_groups(tou, shaded) == [[0, 1], [2]]
    both = _Feet([left, right, post], ["cup", "cup", "cup"])
    both.votes[0] = both.votes[1] = {}            # two pieces of no colour: nothing tells they are one
    assert fragment_groups(tou, both) == [[0], [1], [2]]


def test_a_toys_colour_above_that_toys_top_is_no_toy():
    body = np.c_[np.linspace(-0.035, 0.035, 60), np.zeros(60)]
    straw = np.c_[np.zeros(10), np.linspace(0.0, 0.01, 10)]
    feet = _Feet([body, straw], ["cup", "block"])
    feet.low[1] = 0.11                            # a red straw's top end, above any block
    assert feet.member_kind(1) == "unknown" and feet.fits([0, 1])
    feet.low[1] = 0.03                            # as low as a block's face: a block it may be
    assert feet.member_kind(1) == "block" and not feet.fits([0, 1])


def test_a_part_joins_the_next_longest_border_when_the_longest_does_not_fit():
    from types import SimpleNamespace

    from scene.perception.oversize import part_groups

    touch = np.zeros((3, 3), int)
    touch[0, 1] = touch[1, 0] = 40               # the handle (0) borders the toy in its loop (1) most
    touch[0, 2] = 25                             # and its cup's body (2)
    stats = SimpleNamespace(tot=np.array([50, 300, 900]), touch=touch)
    centroids = np.array([[0.0, 0.0, 0.05], [0.01, 0.0, 0.04], [0.04, 0.0, 0.05]])
    parts = np.array([True, False, False])
    same_kind = lambda members: 1 not in members or members == [1]      # noqa: E731 (the toy joins nothing)
    assert part_groups([[0], [1], [2]], stats, centroids, parts, 0.08, same_kind) == [[0, 2], [1]]
    far = centroids.copy()
    far[2, 0] = 0.2                              # its body too far: it stays alone
    assert part_groups([[0], [1], [2]], stats, far, parts, 0.08, same_kind) == [[0], [1], [2]]
    assert part_groups([[0, 1], [2]], stats, centroids, np.zeros(3, bool), 0.08, same_kind) == [[0, 1], [2]]


def test_a_part_that_borders_no_segment_joins_the_nearest_it_fits_with():
    """gen-1-124: a straw's top end seen apart above its cup's rim, with only pixels of no
    segment around it (the rest of the straw too thin and too high for the band), was an
    object. It joins the segment with the nearest centroid within the merge distance that it
    fits one object with; none near enough: it stays alone."""
    from types import SimpleNamespace

    from scene.perception.oversize import part_groups

    stats = SimpleNamespace(tot=np.array([40, 900, 900]), touch=np.zeros((3, 3), int))
    centroids = np.array([[0.67, -0.19, 0.14], [0.705, -0.167, 0.079], [0.62, -0.15, 0.10]])
    parts = np.array([True, False, False])
    fits = lambda members: members != [0, 1, 2]      # noqa: E731 (never all three)
    assert part_groups([[0], [1], [2]], stats, centroids, parts, 0.08, fits) == [[0, 1], [2]]
    no_cup = lambda members: 1 not in members or members == [1]      # noqa: E731 (segment 1 fits no union)
    assert part_groups([[0], [1], [2]], stats, centroids, parts, 0.08, no_cup) == [[0, 2], [1]]
    assert part_groups([[0], [1], [2]], stats, centroids, parts, 0.05, fits) == [[0], [1], [2]]


def test_a_handle_with_a_few_flying_pixels_is_still_a_part():
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import _parts

    labels = np.zeros((20, 20), np.int32)
    labels[2:18, 8:12] = 1                       # a handle: 2.3 x 1.2 cm, 2-8 cm above the table
    ys, xs = np.nonzero(labels)
    u = np.zeros(labels.shape)
    v = np.zeros(labels.shape)
    u[ys, xs] = (xs - 8) * 0.004
    v[ys, xs] = (ys - 2) * 0.0015
    height = np.where(labels > 0, 0.02 + 0.003 * (17 - np.arange(20))[:, None], 0.0).astype(np.float32)
    u[17, 11] = 0.04                             # one flying pixel: its box 4 cm wide
    pp = PerceptionParams()
    assert _parts(labels, 1, u, v, height, pp).tolist() == [True]
    height[17, 8] = 0.005                        # it reaches down to the table: a whole object
    assert _parts(labels, 1, u, v, height, pp).tolist() == [False]


def _cups_image(axes, rng, per_cup=1200, camera=(0.0, -1.0)):
    """(mask, X, Y, height) of an image of upright cups at `axes`, each pixel a point of a cup's
    wall facing `camera` (its xy) or of its flat top."""
    from scene.shapes import CUP_BOTTOM_RADIUS, CUP_HEIGHT, CUP_RADIUS

    pts = []
    for c in axes:
        toward = np.arctan2(camera[1] - c[1], camera[0] - c[0])
        a = toward + rng.uniform(-np.pi / 2, np.pi / 2, per_cup)
        h = rng.uniform(0.0, CUP_HEIGHT, per_cup)
        r = CUP_BOTTOM_RADIUS + (CUP_RADIUS - CUP_BOTTOM_RADIUS) * h / CUP_HEIGHT
        top = rng.random(per_cup) < 0.3
        r = np.where(top, CUP_RADIUS * np.sqrt(rng.random(per_cup)), r)
        a = np.where(top, rng.uniform(0, 2 * np.pi, per_cup), a)
        h = np.where(top, CUP_HEIGHT, h)
        pts.append(np.c_[c[0] + r * np.cos(a), c[1] + r * np.sin(a), h + rng.normal(0, 0.0015, per_cup)])
    p = np.vstack(pts)
    side = int(np.ceil(np.sqrt(len(p))))
    img = np.zeros((side * side, 3))
    img[:len(p)] = p
    mask = np.zeros(side * side, bool)
    mask[:len(p)] = True
    img = img.reshape(side, side, 3)
    return mask.reshape(side, side), img[..., 0], img[..., 1], img[..., 2].astype(np.float32)


def test_a_row_of_touching_cups_is_split_at_their_axes():
    from scene.perception.oversize import _cup_axes

    rng = np.random.default_rng(0)
    axes = np.array([[0.0, 0.0], [0.08, 0.0], [0.16, 0.0], [0.04, 0.08]])      # touching at their rims
    m, X, Y, h = _cups_image(axes, rng)
    owner = _cup_axes(m, X, Y, h, 120, lambda o: True)
    assert owner is not None and owner.max() == 4
    # every part is one cup's: its pixels' xy around one true axis
    cup = np.repeat(np.arange(4), 1200)
    got = owner[m]
    for k in range(1, 5):
        assert np.bincount(cup[got == k], minlength=4).max() > 0.9 * np.count_nonzero(got == k)
    one, X1, Y1, h1 = _cups_image(axes[:1], rng)
    assert _cup_axes(one, X1, Y1, h1, 120, lambda o: True) is None         # one cup: one axis
    assert _cup_axes(m, X, Y, h, 120, lambda o: False) is None              # the parts must fit


def _cup_and_band(lift):
    """(labels, X, Y, height, codes) of one segment: a cup at the origin seen from -y, and beside
    it (up to x 6.5 cm) the front wall of a cup touching it at x 8 cm, from `lift` up; the
    union is as wide as a mug (wider than a cup's body, within a cup with its handle); and
    which of its pixels are the second cup's."""
    rng = np.random.default_rng(0)
    m, X, Y, h = _cups_image(np.array([[0.0, 0.0], [0.08, 0.0]]), rng, per_cup=3000)
    second = np.zeros(m.shape, bool)
    second.reshape(-1)[3000:6000] = True
    keep = m & (X < 0.065) & ~(second & (h < lift))
    codes = np.zeros(m.shape, np.int8)
    codes[::2, ::2] = 1                                 # a cup's colour (shape.kind_codes), every 2nd pixel
    f = np.float32
    return keep.astype(np.int32), X.astype(f), Y.astype(f), h.astype(f), codes, second


def test_a_cup_and_the_band_of_the_next_as_wide_as_a_mug_are_split_when_the_band_reaches_the_table():
    """gen-0-071: a cup and the band of the one beside it, cut off the rest of it by a straw,
    were one segment as wide as a mug (a cup with its handle): not wider than one cup, so not
    split. A part beside a cup's body that reaches the table is no handle (a handle never
    does): split at the cups' axes. Lifted off the table, as a handle is, it stays."""
    from scene.perception.oversize import BODY_WIDTH, SLACK, _cup_axes, split_oversized
    from scene.perception.params import PerceptionParams

    for lift, parts in ((0.0, 2), (0.022, 1)):
        labels, X, Y, h, codes, second = _cup_and_band(lift)
        m = labels > 0
        assert BODY_WIDTH + SLACK < extent(np.c_[X[m], Y[m]].astype(np.float64)) <= limit("cup", 0.095)
        z = np.where(m, np.float32(1.0), np.float32(np.inf))
        out, n = split_oversized(labels, 1, X, Y, h, z, h, codes, PerceptionParams(), 120)
        assert n == parts, lift
        if parts == 2:                                  # each part one cup's
            for k in (1, 2):
                assert np.bincount(second[out == k], minlength=2).max() > 0.95 * np.count_nonzero(out == k)
        else:                                           # (the axes alone would have split it)
            assert _cup_axes(m, X, Y, h, 120, lambda o: True) is not None


def _drum_image(rng, radius, height, n=4000, camera=(0.0, -1.0)):
    """(mask, X, Y, height) of one wide cylinder (no known kind) seen from `camera`."""
    a = np.arctan2(camera[1], camera[0]) + rng.uniform(-np.pi / 2, np.pi / 2, n)
    h = rng.uniform(0.0, height, n)
    top = rng.random(n) < 0.3
    r = np.where(top, radius * np.sqrt(rng.random(n)), radius)
    a = np.where(top, rng.uniform(0, 2 * np.pi, n), a)
    h = np.where(top, height, h) + rng.normal(0, 0.0015, n)
    side = int(np.ceil(np.sqrt(n)))
    img = np.zeros((side * side, 3))
    img[:n] = np.c_[r * np.cos(a), r * np.sin(a), h]
    mask = np.zeros(side * side, bool)
    mask[:n] = True
    img = img.reshape(side, side, 3)
    return mask.reshape(side, side), img[..., 0], img[..., 1], img[..., 2].astype(np.float32)


def test_an_object_wider_than_a_cup_is_no_row_of_cups():
    from scene.perception.oversize import _cup_axes

    rng = np.random.default_rng(1)
    for radius, height in ((0.07, 0.14), (0.07, 0.085)):      # taller than a cup; its top not a cup's
        m, X, Y, h = _drum_image(rng, radius, height)
        assert _cup_axes(m, X, Y, h, 120, lambda o: True) is None, (radius, height)


def _pieces_scene():
    """A cup's wall (segment 1) with a straw in front of it (segment 2, 10 cm nearer), and
    beyond the straw three pieces under the minimum size: A grey (the wall's), B red (a
    block's colour); C grey against another segment (3) with nothing nearer between them."""
    from scene.perception.shape import kind_codes

    h, w = 40, 64
    seg = np.zeros((h, w), np.int32)
    seg[5:35, 5:25] = 1                  # the wall, 600 px
    seg[:, 25:29] = 2                    # the straw
    seg[10:20, 29:35] = 3                # piece A, 60 px
    seg[22:32, 29:35] = 4                # piece B, 60 px
    seg[10:20, 40:46] = 5                # piece C, 60 px
    seg[5:35, 46:56] = 6                 # another segment, 300 px
    labels = np.zeros((h, w), np.int32)
    labels[seg == 1], labels[seg == 2], labels[seg == 6] = 1, 2, 3
    rgb = np.full((h, w, 3), 200, np.uint8)
    rgb[seg == 4] = (200, 30, 30)
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    X, Y, Z = cols * 0.001, rows * 0.001, np.full((h, w), 0.05, np.float32)
    depth = np.where(seg > 0, np.float32(0.8), np.float32(0.0))
    depth[seg == 2] = 0.7
    Y[seg == 2] -= 0.1                  # (the straw's points 10 cm nearer the camera)
    height = np.full((h, w), 0.09, np.float32)       # (above a lying cup's top: a standing cup)
    codes = np.zeros((h, w), np.int8)
    codes[labels > 0] = kind_codes(rgb[labels > 0])
    return seg, labels, X, Y, Z, depth, height, codes, rgb


def test_a_piece_under_the_minimum_size_behind_a_straw_joins_the_segment_it_was_cut_from():
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import _attach_small

    seg, labels, X, Y, Z, depth, height, codes, rgb = _pieces_scene()
    counts = np.bincount(seg.ravel())
    out = _attach_small(labels, seg, counts, 120, X, Y, Z, depth, height, PerceptionParams(), (480, 640), codes, rgb)
    assert out is not None
    assert (out[seg == 3] == 1).all()                   # A: the wall's, across the straw
    assert (out[seg == 4] == 0).all()                   # B: a block's colour is no cup's
    assert (out[seg == 5] == 0).all()                   # C: nothing nearer between it and segment 3
    keep = (seg != 3)
    assert (out[keep] == labels[keep]).all()
    # a piece that would make the wall wider than a standing cup (10 cm) stays out: the wall
    # 9.9 cm wide, the piece 5-10 mm beyond its edge
    X2 = X.copy()
    X2[seg == 1] = 0.024 - (24 - X[seg == 1] * 1000) * 0.0052
    assert _attach_small(labels, seg, counts, 120, X2, Y, Z, depth, height, PerceptionParams(), (480, 640), codes,
                         rgb) is None


def test_the_arm_in_front_of_two_cups_joins_no_piece_of_one_to_the_other():
    """clutter-10 seed 0, the LIFT of the tower: in the frame taken while it is held up the arm
    cuts back_right in two, and as an occluder that is no segment it joined one piece to the cup
    beside it (back_right then had no segment and stayed hidden). What is higher than a straw's
    top (the arm, from above) is no such occluder: the same plate reaching 45 cm up joins nothing."""
    import importlib

    from scene.perception.params import PerceptionParams
    from scene.perception.synthetic import Box, Cylinder, render

    perceive = importlib.import_module("scene.perception.perceive")
    arm = Box("arm", (0.58, -0.004, 0.16), (0.80, 0.004, 0.45), colour=(150, 20, 20))
    f = render([Cylinder("cup", 0.5, 0.0), arm], eye=(1.0, 0.0, 0.55), target=(0.6, 0.0, 0.0),
               fov_y_deg=43.0, width=320, height=240)
    assert len(perceive.perceive(f, PerceptionParams()).objects) == 2
