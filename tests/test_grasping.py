"""Grasp candidates chosen before moving (scene/grasping.py): IK for every waypoint, clearance to
the perceived obstacles by Drake's signed-distance queries, the most clearance wins. Obstacles
here are synthetic point clouds shaped like what the camera gives for a cup (its surface)."""

import math

import numpy as np
import pytest

pytest.importorskip("pydrake")

from scene.grasping import (ALONG_TOL_DEG, CANDIDATES, CLEARANCE_ENOUGH, CLEARANCE_MIN, Infeasible,  # noqa: E402
                            GraspPlan, along_order, closing_line, hand_axis, hand_rotation, hull_points,
                            standard_planner)
from scene.layout import CAMERA_POSITION  # noqa: E402

PITCH = 0.084          # cup centres 8.4 cm apart: 4 mm between the rims


def cup_cloud(x, y, r=0.04, h=0.095, n=700, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * np.pi, n)
    side = np.stack([x + r * np.cos(a), y + r * np.sin(a), rng.uniform(0, h, n)], 1)
    k = rng.uniform(0, 1, n // 5)
    top = np.stack([x + r * k * np.cos(a[: n // 5]), y + r * k * np.sin(a[: n // 5]), np.full(n // 5, h)], 1)
    return np.vstack([side, top])


def centroid_of(x, y):
    """Where perception puts a standing cup's centroid (7.5 cm up, 1.9 cm towards the camera)."""
    return np.array([x + 0.019, y, 0.075])


@pytest.fixture(scope="module")
def planner():
    return standard_planner(CAMERA_POSITION[:2])


def test_family_and_orientations():
    assert len(CANDIDATES) == 36 and CANDIDATES[0].tilt_deg == 0 and CANDIDATES[0].turn_deg == 0
    for c in CANDIDATES:
        R = hand_rotation((0.6, 0.2), (0.95, 0.0), c.tilt_deg, c.turn_deg)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
        a = hand_axis((0.6, 0.2), c.tilt_deg)
        assert np.allclose(R[:, 2], -a)                                   # link_6 z = minus the hand axis
        assert math.degrees(math.acos(-a[2])) == pytest.approx(c.tilt_deg)
    # the tilt leans radially away from the arm's base, which stands at the origin
    a = hand_axis((0.6, 0.2), 30.0)
    assert np.dot(a[:2], [0.6, 0.2]) > 0 and abs(a[0] * 0.2 - a[1] * 0.6) < 1e-12
    # at turn 0 the thumb (link_6 +y) faces the camera
    R = hand_rotation((0.5, 0.0), (0.95, 0.0), 0.0, 0.0)
    assert np.allclose(R[:, 1], [1, 0, 0], atol=1e-12)


def test_turns_are_j6_alone_and_verified_by_forward_kinematics(planner):
    chain = planner.chain(centroid_of(0.5, 0.1), 15.0)
    for turn in (30.0, -90.0, 180.0):
        q = planner.turned(chain, turn)
        assert q is not None
        R = chain["R"] @ np.array([[math.cos(math.radians(turn)), -math.sin(math.radians(turn)), 0],
                                   [math.sin(math.radians(turn)), math.cos(math.radians(turn)), 0], [0, 0, 1]])
        assert planner.kin.reaches(q["grasp"], chain["grasp_point"], R)
        assert np.allclose(np.delete(q["grasp"], 5), np.delete(chain["q"]["grasp"], 5))


def test_open_table_takes_the_first_candidate(planner):
    plan = planner.plan(centroid_of(0.52, 0.0), {})
    assert isinstance(plan, GraspPlan) and plan.candidate == CANDIDATES[0] and plan.checked == 1
    assert plan.clearance >= CLEARANCE_ENOUGH
    assert set(plan.q) == {"pre", "mid", "grasp", "up", "put"}
    # every waypoint puts the grasp point where it should be, the lift straight up
    assert planner.kin.reaches(plan.q["grasp"], plan.grasp_point, hand_rotation(plan.grasp_point, (0.95, 0), 0, 0))
    for s in np.linspace(0, 1, 6):
        p = planner.kin.grasp_pose(plan.q["grasp"] + s * (plan.q["up"] - plan.q["grasp"]))[:3, 3]
        assert np.linalg.norm(p[:2] - plan.grasp_point[:2]) < 0.01        # no swing on the way up


def test_far_targets_need_a_tilted_hand_and_beyond_is_out_of_reach(planner):
    plan = planner.plan(centroid_of(0.72, 0.0), {})
    assert isinstance(plan, GraspPlan) and plan.candidate.tilt_deg > 0
    far = planner.plan(np.array([0.92, 0.0, 0.075]), {})
    assert isinstance(far, Infeasible) and far.reason.startswith("out of reach")


def test_a_lying_cup_is_grasped_closing_along_its_axis(planner):
    """A lying cup's perceived axis (`along`): the fingers close along it, on its bottom and
    its rim (docs/drake-world.md, "Putting an object back"); without it the family's first."""
    t = np.array([0.52, 0.04, 0.06])
    cam = CAMERA_POSITION[:2]
    assert np.allclose(closing_line((0.5, 0.0), (0.95, 0.0), CANDIDATES[0]), [1.0, 0.0])   # thumb to the camera
    for yaw in (0.0, 54.0, 90.0, 144.0):
        along = np.array([math.cos(math.radians(yaw)), math.sin(math.radians(yaw))])
        order, preferred = along_order(CANDIDATES, t[:2], cam, along)
        assert sorted(map(str, order)) == sorted(map(str, CANDIDATES)) and len(preferred) >= 6
        assert list(order[:len(preferred)]) == sorted(preferred, key=order.index)
        plan = planner.plan(t, {}, along=along)
        line = closing_line(plan.grasp_point[:2], cam, plan.candidate)
        assert plan.candidate in preferred and abs(line @ along) >= math.cos(math.radians(ALONG_TOL_DEG)), yaw
        assert plan.candidate.tilt_deg == 0.0
    assert planner.plan(t, {}).candidate == CANDIDATES[0]


def test_a_neighbour_turns_the_hand_and_the_target_is_excluded(planner):
    t = centroid_of(0.52, 0.0)
    front = {"f": cup_cloud(0.52 + PITCH, 0.0)}
    plan = planner.plan(t, front)
    assert isinstance(plan, GraspPlan) and plan.candidate.turn_deg != 0     # thumb turned off the neighbour
    assert plan.clearance >= CLEARANCE_MIN and plan.rejected.get("too close to a perceived object", 0) >= 1
    # the target's own body is ignored when named as the excluded one (the fingers close on it)
    own = dict(front, t=cup_cloud(0.52, 0.0, seed=1))
    assert planner.plan(t, own, exclude="t").candidate == plan.candidate
    assert planner.plan(t, own).candidate != plan.candidate


def test_a_cups_own_straws_block_its_grasp(planner):
    """A cup's straws (an `Extent`'s hung part) stand up out of its mouth, where the palm comes
    down: they are not left out with its body (the straws scene: the palm landed on them, 5 cm
    short of the grasp point, before the straws were checked)."""
    from scene.grasping import Extent

    t = centroid_of(0.52, 0.0)
    body = cup_cloud(0.52, 0.0, seed=1)
    z = np.linspace(0.10, 0.20, 12)
    straw = np.concatenate([np.stack([0.52 + dx + 0.0 * z, dy + 0.0 * z, z], axis=1)
                            for dx in (-0.004, 0.004) for dy in (-0.004, 0.004)])
    plain = planner.plan(t, {"t": body}, exclude="t")
    assert isinstance(plain, GraspPlan)
    blocked = planner.plan(t, {"t": Extent(np.vstack([body, straw]), len(body), [len(straw)])}, exclude="t")
    assert isinstance(blocked, Infeasible) and blocked.reason.startswith("blocked by its own straws"), blocked


def test_the_most_clearance_wins(planner):
    t = centroid_of(0.52, 0.0)
    obstacles = {"l": cup_cloud(0.52, -PITCH - 0.004), "r": cup_cloud(0.52, PITCH + 0.004)}
    plan = planner.plan(t, obstacles)
    assert isinstance(plan, GraspPlan)
    # no candidate of the family checked before it had more (capped) clearance
    scene = planner.scene
    for c in CANDIDATES[: CANDIDATES.index(plan.candidate)]:
        chain = planner.chain(t, c.tilt_deg)
        if isinstance(chain, str):
            continue
        clear, _, _ = planner._path_clearance(planner.turned(chain, c.turn_deg))
        assert min(clear, CLEARANCE_ENOUGH) <= min(plan.clearance, CLEARANCE_ENOUGH) + 1e-9
    assert scene.obstacle_names == ["l", "r"]


def test_boxed_in_is_known_infeasible_and_names_the_blocker(planner):
    t = centroid_of(0.52, 0.0)
    boxed = {"b": cup_cloud(0.52 - PITCH, 0.0), "l": cup_cloud(0.52, -PITCH)}
    out = planner.plan(t, boxed)
    assert isinstance(out, Infeasible) and out.reason.startswith("blocked by ")
    assert out.checked == len(CANDIDATES)
    # take one neighbour away (washed): feasible again
    assert isinstance(planner.plan(t, {"b": boxed["b"]}), GraspPlan)


def test_hull_points_are_a_solid_down_to_the_table():
    p = hull_points(cup_cloud(0.5, 0.0))
    assert p.shape[1] == 3 and p[:, 2].min() == 0.0 and p[:, 2].max() == pytest.approx(0.095, abs=1e-3)
    assert hull_points(np.zeros((3, 3))) is None                 # a speck is not an obstacle


def test_a_duck_is_aimed_at_by_its_neck_other_kinds_at_their_centroid():
    """A perceived duck's grasp aims at its neck sphere's equator (5.5 cm up), not at its
    centroid's height, where the fingers pressed its body's upper half and it slipped and
    turned in the hand (tests/test_grasp_drake.py, the duck put back standing)."""
    from scene.grasping import grasp_target

    c = np.array([0.55, -0.07, 0.049])
    assert np.allclose(grasp_target(c, "duck"), [0.55, -0.07, 0.055])
    for kind in ("cup", "tower", "block", "unknown", None):
        assert np.array_equal(grasp_target(c, kind), c)


def test_a_mostly_hidden_lying_cup_is_aimed_at_its_completed_centre():
    """gen-1-000: a lying cup 83 % hidden, its visible points' mean 5 cm off its middle (the
    completion's centroid 1.9 cm): four grasps at the mean failed. Hidden by half or more, a
    fitted lying cup is aimed at its completed centroid, handed to the planner `centroid_bias`
    nearer the camera, as the planner moves every target that far away (`grasp_point`);
    seen more fully, at its centroid as before where the two agree (the bias is the measure
    of a visible one)."""
    from scene.grasping import AIM_AGREE_M, HIDDEN_AIM_RATIO, aim, grasp_point

    camera, bias = (1.2, 0.0), 0.018
    target, centre = np.array([0.39, -0.11, 0.044]), np.array([0.39, -0.08, 0.03])
    t = aim(target, centre, HIDDEN_AIM_RATIO, camera, bias)
    assert np.allclose(grasp_point(t, camera, bias, 0.03)[:2], centre[:2]) and t[2] == target[2]
    agreeing = grasp_point(target, camera, bias, 0.03) + np.array([0.6, 0.6, 0.0]) * AIM_AGREE_M
    assert np.array_equal(aim(target, agreeing, HIDDEN_AIM_RATIO - 0.01, camera, bias), target)
    assert np.array_equal(aim(target, None, 1.0, camera, bias), target)


def test_a_lying_cup_whose_visible_aim_is_off_its_completion_is_aimed_at_the_completion():
    """gen-6-010 (`dishbot scenes generate --count 12 --seed 6`, a camera 0.38 m high): a lying
    cup in full view, its axis pointing at the camera, shows its bottom; the visible points'
    mean moved the fixed bias back was 2 cm from the cup's middle along the axis, and the
    fingers closed on nothing twice there. Its completion's centroid was 8 mm off the middle:
    farther than `AIM_AGREE_M` from the visible aim, so the grasp aims at the completion."""
    from scene.grasping import AIM_AGREE_M, aim, grasp_point

    camera, bias = (0.8919, 0.3098), 0.018
    target, centre = np.array([0.393, 0.0603, 0.0492]), np.array([0.363, 0.040, 0.036])
    assert np.hypot(*(grasp_point(target, camera, bias, 0.03) - centre)[:2]) > AIM_AGREE_M
    t = aim(target, centre, 0.0, camera, bias)
    assert np.allclose(grasp_point(t, camera, bias, 0.03)[:2], centre[:2]) and t[2] == target[2]
    # an upright cup in full view keeps the visible aim, however far its completion
    assert np.array_equal(aim(target, centre, 0.0, camera, bias, lying=False), target)


def test_a_partly_hidden_upright_cup_is_aimed_at_its_completed_axis():
    """gen-5-007 (low camera, cups in rows): an upright cup 41 % hidden behind another had its
    visible points' mean, moved the fixed bias back, 1.4 cm off its axis, so that every grasp of
    it was refused as blocked by its neighbours; its completion's centre was 2 mm off. A fitted
    upright cup hidden at all is aimed at its completed centre; fully visible, as before; a
    lying cup below `HIDDEN_AIM_RATIO` only where its visible aim is off the completion."""
    from scene.grasping import AIM_AGREE_M, HIDDEN_AIM_RATIO, UPRIGHT_AIM_RATIO, aim, grasp_point

    camera, bias = (1.065, 0.313), 0.018
    target, centre = np.array([0.468, -0.003, 0.083]), np.array([0.4405, -0.0155, 0.051])
    t = aim(target, centre, 0.41, camera, bias, lying=False)
    assert np.allclose(grasp_point(t, camera, bias, 0.03)[:2], centre[:2]) and t[2] == target[2]
    assert np.array_equal(aim(target, centre, UPRIGHT_AIM_RATIO, camera, bias, lying=False), target)
    agreeing = grasp_point(target, camera, bias, 0.03) + np.array([0.0, 0.9, 0.0]) * AIM_AGREE_M
    assert np.array_equal(aim(target, agreeing, 0.41, camera, bias), target)      # lying: below 0.5
    assert np.allclose(aim(target, centre, HIDDEN_AIM_RATIO, camera, bias)[:2], t[:2])
