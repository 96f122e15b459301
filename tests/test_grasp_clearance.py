"""Grasps that pass the check against the completed extents yet touch a true object (issue 24).
On the 200 generated bench frames 54 of 1582 passing grasps came closer than 0 to another
object's true solid; most reached into a neighbour cup's straws, which the cup's fitted prior
leaves out: they stand up to 11 cm above its rim and lean 2 cm past it, where a neighbour's
grasp descends. A fitted upright cup's extent now holds the visible straw-coloured points
above its rim within the straws' reach (scene/perception/shape.py `_add_straws`)."""

from types import SimpleNamespace

import numpy as np
import pytest

from scene import shapes
from scene.perception import shape

RED, BLUE, GREY = (217, 38, 38), (38, 76, 217), (128, 128, 128)


def _cup(x, y):
    X = shapes.rest_pose(x, y, 0.0)
    samples, c_local = shape._prior("cup", False)
    return shape.Completion("cup", True, samples @ X[:3, :3].T + X[:3, 3], X[:3, :3] @ c_local + X[:3, 3],
                            np.zeros(3), X, False)


def _frame(patches):
    """A camera 0.5 m above (0.5, 0) looking straight down at a grey table; each patch
    (centre xy, height z, colour) is a 5 x 5 pixel square seen at that height."""
    h, w, f = 120, 160, 100.0
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[:3, 3] = (0.5, 0.0, 0.5)
    depth = np.full((h, w), 0.5, np.float32)
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:] = GREY
    for (x, y), z, colour in patches:
        d = 0.5 - z
        u, v = int(round(w / 2 + f * (x - 0.5) / d)), int(round(h / 2 + f * (-y) / d))
        depth[v - 2:v + 3, u - 2:u + 3] = d
        rgb[v - 2:v + 3, u - 2:u + 3] = colour
    return SimpleNamespace(depth=depth, rgb=rgb, K=K, X_WC=X)


def test_a_cups_visible_straws_join_its_extent_and_nothing_else_does():
    cup, other = _cup(0.5, 0.0), _cup(0.5, 0.14)         # rims 6 cm apart
    before = [cup.hull.copy(), other.hull.copy()]
    frame = _frame([((0.51, 0.0), 0.11, BLUE),           # a straw leaving the cup, just above its rim
                    ((0.54, 0.04), 0.19, RED),           # its top, 5.7 cm off the axis, leaning to the other cup
                    ((0.5, 0.07), 0.05, RED),            # a red block between the cups (under the rims)
                    ((0.75, 0.0), 0.18, BLUE)])          # far from every cup's straws
    shape._add_straws([cup, other], frame, 0.0)
    assert np.array_equal(other.hull, before[1])         # none leaves the other cup: its extent is unchanged
    added = cup.hull[len(before[0]):]
    assert np.array_equal(cup.hull[:len(before[0])], before[0]) and len(added) >= 3
    assert added[:, 2].min() > shapes.CUP_HEIGHT and added[:, 2].max() > 0.185   # the straw up to its top
    assert np.linalg.norm(added[:, :2] - (0.5, 0.0), axis=1).max() < 0.065 + shape.STRAW_PAD * 2 ** 0.5  # not the far
    #                                                                   blue patch (the seen points padded)
    # a lying cup (or an unfitted one) gets none
    lying = _cup(0.5, 0.0)
    lying.lying, h = True, lying.hull.copy()
    shape._add_straws([lying], frame, 0.0)
    assert np.array_equal(lying.hull, h)


@pytest.mark.slow
def test_a_grasp_beside_a_cup_with_straws_does_not_touch_them():
    # gen-0-023 (4 objects): obj1 (cup2) passed the check and descended 9.9 mm into cup1's straws
    from scene.generate import generate_one
    from scene.grasping import Infeasible, standard_planner
    from scene.perception.bench import render_scenarios
    from scene.perception.groundtruth import compare
    from scene.perception.params import PerceptionParams
    from scene.perception.perceive import perceive

    sc = generate_one(0, 23).scenario.with_noise("kinect")
    bf = render_scenarios([(sc, (sc.seed,))])[0]
    pp = PerceptionParams(seed=bf.seed)
    p = perceive(bf.frame, pp)
    score = compare(bf.truth, bf.label_to_object, p, pp, exclude=bf.off_table)
    comps = shape.complete(bf.frame, p)
    ids = [f"obj{i + 1}" for i in range(len(p.objects))]
    completed = {ids[i]: c.hull for i, c in enumerate(comps) if len(c.hull) and c.same_as is None}
    solids = {n: s for n, s in bf.solids.items() if n not in bf.off_table}
    truth_of = {d["perceived"]: d.get("truth") for d in score.details}
    pl = standard_planner(np.asarray(bf.frame.X_WC)[:2, 3])
    checked = []
    for i, o in enumerate(p.objects):
        own = truth_of.get(i)
        if own not in solids:
            continue
        pl.scene._key = None
        plan = pl.plan(o.centroid, completed, exclude=ids[i])
        if isinstance(plan, Infeasible):
            continue
        pl.scene._key = None
        pl.scene.set_obstacles({n: s.samples(0.005) for n, s in solids.items() if n != own})
        pl._exclude = ()
        clearance = float(pl._path_clearance(plan.q)[0])
        assert clearance >= 0.0, (ids[i], own, clearance)
        checked.append(own)
    # cup2, the neighbour; cup1 itself is blocked by its own straws (grasping.straws_name)
    assert "cup2" in checked and "cup1" not in checked, checked
