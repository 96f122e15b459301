"""Completed extents that reach into another object (issue 24: "no grasp refused as blocked by a
hull that overlaps another object"). `dishbot bench perception --generated 200` counted 36
hulls more than 2 mm into another true object; most were fitted solids set a few mm to 5 cm
off (a lying cup's axis, a block's corner) through a neighbour's fitted solid, and the samples
of one extent dropped inside the other did not keep its convex hull out, since the hull spans
the samples left on either side (scene/perception/shape.py `_cut_overlaps`). Others were the
obstacle's drop onto the table (scene/grasping.py `hull_points`): a cup's 4 cm rim dropped
reaches 7 mm past its 3.3 cm foot, into a low neighbour against the foot; an obstacle whose
drop reaches into another's points has its base alone dropped (`obstacle_hulls`)."""

import numpy as np
import pytest

from scene import shapes
from scene.grasping import hull_points, obstacle_hulls
from scene.perception import shape
from scene.perception.hulltruth import hull_planes, outside_distance


def _completion(x, y, yaw=0.0, lying=False):
    X = shapes.rest_pose(x, y, yaw, lying=lying)
    samples, c_local = shape._prior("cup", lying)
    return shape.Completion("cup", True, samples @ X[:3, :3].T + X[:3, 3], X[:3, :3] @ c_local + X[:3, 3],
                            np.zeros(3), X, lying)


def _depth_into(c, other: shapes.Solid) -> float:
    """How deep the obstacle the grasp checks build from `c`'s extent (`grasping.hull_points`:
    its hull and their drop onto the table) reaches into `other`."""
    planes = hull_planes(hull_points(c.hull))    # alone (no neighbour): every point dropped
    return float(max(0.0, -outside_distance(planes, other.samples(0.004)).min()))


def test_fitted_solids_that_enter_each_other_are_cut_apart():
    # a lying cup fitted 2 cm through an upright one beside it; a third cup far off
    lying, upright, far = _completion(0.46, 0.0, 0.0, lying=True), _completion(0.58, 0.0), _completion(0.80, 0.2)
    out = [lying, upright, far]
    solids = [c.solid() for c in out]
    before = [_depth_into(lying, solids[1]), _depth_into(upright, solids[0])]
    assert min(before) > 0.01                       # each hull well inside the other solid
    far_hull = far.hull.copy()
    shape._cut_overlaps(out, solids)
    assert _depth_into(lying, solids[1]) < 0.002 and _depth_into(upright, solids[0]) < 0.002
    assert np.array_equal(far.hull, far_hull)       # a solid entering no other keeps its extent
    assert len(lying.hull) >= 4 and len(upright.hull) >= 4


def test_fitted_solids_that_enter_each_other_less_than_the_sample_depth_are_cut_apart_too():
    # gen-0-035: two cups 1 mm apart, each fitted 3-8 mm off; the fitted solids entered each
    # other 1.3 mm (less than OTHER_DEPTH) and the hidden one's hull reached 5.7 mm into the
    # other true cup, whose grasp was refused as blocked by it. Here: rims 2 mm into each other
    a, b = _completion(0.50, 0.0), _completion(0.50 + 2 * shapes.CUP_RADIUS - 0.002, 0.0)
    sa, sb = a.solid(), b.solid()
    assert _depth_into(a, sb) > 0.001 and _depth_into(b, sa) > 0.001
    shape._cut_overlaps([a, b], [sa, sb])
    assert _depth_into(a, sb) < 0.0005 and _depth_into(b, sa) < 0.0005


def test_solids_that_only_touch_are_not_cut():
    a, b = _completion(0.50, 0.0), _completion(0.50 + 2 * shapes.CUP_RADIUS + 0.004, 0.0)   # rims 4 mm apart
    ha, hb = a.hull.copy(), b.hull.copy()
    shape._cut_overlaps([a, b], [a.solid(), b.solid()])
    assert np.array_equal(a.hull, ha) and np.array_equal(b.hull, hb)


def test_a_drop_that_reaches_into_another_obstacle_is_the_base_alone():
    cup = _completion(0.50, 0.0)
    # a low box 1.5 mm clear of the cup's wall, under its rim (a lying cup's side, a duck's body)
    low = shapes.Solid((shapes.Box((0.0, 0.0, 0.01), (0.04, 0.04, 0.02)),),
                       shapes.rest_pose(0.50 + shapes.cup_radius_at(0.02) + 0.0015 + 0.02, 0.0, 0.0))
    assert float(cup.solid().sdf(low.samples(0.002)).min()) > 0.001
    alone = obstacle_hulls({"cup": cup.hull})["cup"]
    assert np.array_equal(alone, hull_points(cup.hull))           # nothing against it: dropped whole
    assert _depth_into(cup, low) > 0.003                          # ... the rim's drop 4 mm into the box
    hp = obstacle_hulls({"cup": cup.hull, "low": low.samples(0.01)})["cup"]
    assert hp[:, 2].min() == 0.0                                  # still standing on the table,
    foot = np.linalg.norm(hp[hp[:, 2] < 0.001, :2] - [0.50, 0.0], axis=1)
    assert foot.max() <= shapes.CUP_BOTTOM_RADIUS + 0.001         # ... on its foot, not under its rim
    assert -outside_distance(hull_planes(hp), low.samples(0.004)).min() < 0.001
    # a cloud that shows no base (its lowest point 5 cm up: what is below is unknown) is dropped whole
    top = cup.hull[cup.hull[:, 2] > 0.05]
    assert np.array_equal(hull_points(top, base_only=True), hull_points(top))


# generated scene (generator seed 0) -> what the code before the fix got wrong there
CASES = {126: "a lying cup's completed hull reached 25 mm into the duck its fit went through",
         18: "a cup's completed solid stays out of the duck beside it (1.6 mm), but its rim dropped onto the "
             "table reached 6 mm into the duck's body (and into its fitted extent)"}


@pytest.fixture(scope="module")
def generated():
    from scene.generate import generate_one
    from scene.perception.bench import render_scenarios

    scenarios = [generate_one(0, k).scenario.with_noise("kinect") for k in CASES]
    frames = render_scenarios([(sc, (sc.seed,)) for sc in scenarios])
    return dict(zip(CASES, frames))


@pytest.mark.slow
@pytest.mark.parametrize("k", list(CASES), ids=[f"gen-0-{k:03d}" for k in CASES])
def test_no_hull_of_the_generated_scene_reaches_into_another_object(generated, k):
    from scene.perception.bench import OVERLAP_TOL_M, hull_scores
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    bf = generated[k]
    pp = PerceptionParams(seed=bf.seed)
    p = perceive(bf.frame, pp)
    rows = hull_scores(bf, p, compare(bf.truth, bf.label_to_object, p, pp, exclude=bf.off_table))
    assert rows
    deepest = {r["truth"]: max(r["overlaps"].values(), default=0.0) for r in rows}
    assert max(deepest.values()) <= OVERLAP_TOL_M, (CASES[k], deepest)


def test_a_drop_into_another_hull_between_its_points_is_the_base_alone():
    # the other obstacle given by its corners only (sparse samples: a fitted extent's are 1 cm
    # apart): the rim's drop enters its hull 4 mm through a face, between the corners
    cup = _completion(0.50, 0.0)
    x0 = 0.50 + shapes.CUP_RADIUS - 0.004                # the box's near face, under the rim
    box = shapes.Solid((shapes.Box((0.0, 0.0, 0.01), (0.04, 0.30, 0.02)),), shapes.rest_pose(x0 + 0.02, 0.0, 0.0))
    corners = np.array([[x, y, z] for x in (x0, x0 + 0.04) for y in (-0.15, 0.15) for z in (0.0, 0.01, 0.02)])
    assert float(cup.solid().sdf(box.samples(0.002)).min()) > 0.001     # the fitted solid is clear of it
    full = hull_points(cup.hull)
    eq = hull_planes(full)
    assert float((corners @ eq[:, :3].T + eq[:, 3]).max(axis=1).min()) > 0.0   # every corner outside the drop
    hp = obstacle_hulls({"cup": cup.hull, "box": corners})["cup"]
    assert -outside_distance(hull_planes(hp), box.samples(0.002)).min() < 0.001


def test_a_cups_straws_are_parts_of_their_own_not_in_its_hull():
    # a straw leaning from a cup over a block beside it: the convex hull of the cup and the
    # straw (and its drop) covered the space under the straw, 12 mm into the block
    from scene import grasping
    from tests.test_grasp_clearance import BLUE, RED, _cup, _frame

    cup = _cup(0.5, 0.0)
    block = shapes.Solid(shapes.parts("block"), shapes.rest_pose(0.5, 0.045 + 0.03, 0.0))
    frame = _frame([((0.51, 0.0), 0.11, BLUE), ((0.50, 0.057), 0.19, RED)])   # the straw's foot and its top
    body = cup.hull.copy()
    shape._add_straws([cup], frame, 0.0)
    assert len(cup.hull) > len(body)                                       # the straw is in the extent
    obstacle_parts = getattr(grasping, "obstacle_parts", lambda o: {k: [v] for k, v in obstacle_hulls(o).items()})
    for hp in obstacle_parts({"cup": cup.hull})["cup"]:                   # every geometry the checks build
        assert -outside_distance(hull_planes(hp), block.samples(0.004)).min() < 0.001
    parts = grasping.cloud_parts(cup.hull)
    assert isinstance(cup.hull, grasping.Extent) and np.array_equal(parts[0], body) and len(parts) == 3
    assert max(q[:, 2].max() for q in parts[1:]) > 0.19                    # the straw up to its top
    # the parts travel with the points (a recorded session pickles them); a slice is all body
    import pickle

    again = pickle.loads(pickle.dumps(cup.hull))
    assert [len(q) for q in grasping.cloud_parts(again)] == [len(q) for q in parts]
    assert len(grasping.cloud_parts(cup.hull[:10])) == 1


def test_a_straw_piece_is_continued_down_its_line_to_the_rim():
    X = shapes.rest_pose(0.5, 0.0, 0.0)
    t = np.linspace(0.0, 1.0, 12)[:, None]
    line = np.array([0.51, 0.0, 0.13]) + t * np.array([0.02, 0.0, 0.06])    # leaning 18 deg off vertical
    foot = shape._straw_foot(line, X)
    assert foot is not None and abs(foot[0, 2] - shapes.CUP_HEIGHT) < 1e-9
    assert np.hypot(foot[0, 0] - 0.5, foot[0, 1]) < shapes.CUP_RADIUS                # inside the rim
    flat = np.array([0.51, 0.0, 0.13]) + t * np.array([0.06, 0.0, 0.02])    # leaning 72 deg: no straw's line
    assert shape._straw_foot(flat, X) is None
    away = line + [0.06, 0.0, 0.0]                                           # its line misses the rim
    assert shape._straw_foot(away, X) is None


def test_a_hull_exact_in_the_robots_frame_is_scored_apart_from_the_cameras_calibration_error():
    # gen-0-035: two cups 1.1 mm apart; the world's true camera is 1.2 mm and 0.38 degrees off the
    # nominal pose the robot computes with, which moves everything it sees 6 mm at the cups. A hull
    # exact in the robot's frame then reaches 3-5 mm into the true neighbour: the bench counted it
    # (and the grasp of the neighbour refused as blocked by it, which the truth passed only because the
    # hand, placed in the robot's frame too, is off by the same 6 mm). No rule of perception sees
    # that error; the bench now scores the hull against the truth in the robot's frame as well
    # (`overlaps_seen`, `seen_solids`), and the world's figure stays as it was.
    import math

    from scene.camera import camera_pose
    from scene.perception.bench import OVERLAP_TOL_M, geometry_summary, seen_solids
    from scene.perception.hulltruth import hull_overlaps

    X_WC = camera_pose((0.94, 0.08, 0.47), (0.35, -0.05, 0.0))
    a = math.radians(0.35)                                   # the true camera turned about its own y axis
    R = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])
    X_true = X_WC.copy()
    X_true[:3, :3] = X_WC[:3, :3] @ R
    A = shapes.Solid(shapes.parts("cup"), shapes.rest_pose(0.33, -0.095, 0.0))
    T = X_WC @ np.linalg.inv(X_true)
    move = (T @ np.append(A.X[:3, 3], 1.0))[:2] - A.X[:2, 3]
    assert 0.004 < np.linalg.norm(move) < 0.007              # what the robot sees of A is this far off
    u = move / np.linalg.norm(move)
    bx, by = A.X[:2, 3] + (2 * shapes.CUP_RADIUS + 0.0011) * u     # B beside A, rims 1.1 mm apart, on that side
    B = shapes.Solid(shapes.parts("cup"), shapes.rest_pose(float(bx), float(by), 0.0))
    truth = {"A": A, "B": B}
    seen = seen_solids(truth, X_WC, X_true)
    hull_A = hull_points(seen["A"].samples(0.01))            # A's hull exact in the robot's frame
    world = hull_overlaps(hull_A, {"B": truth["B"]}).get("B", 0.0)
    robot = hull_overlaps(hull_A, {"B": seen["B"]}).get("B", 0.0)
    assert world > OVERLAP_TOL_M and robot < 0.0005
    assert seen_solids(truth, X_WC, None) is None             # frames recorded without the true pose
    row = {"ratio_truth": 0.6, "iou": 1.0, "centroid_m": 0.0, "centroid_xy_m": 0.0, "miss_m": 0.0, "excess_m": 0.0,
           "hull": True, "overlaps": {"B": world}, "overlaps_seen": {"B": robot}}
    g = geometry_summary([row])["all"]
    assert g["overlapping_hulls"] == 1 and g["overlapping_hulls_seen"] == 0
    del row["overlaps_seen"]
    assert "overlapping_hulls_seen" not in geometry_summary([row])["all"]
