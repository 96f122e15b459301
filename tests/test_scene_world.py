"""The Drake world: frames, ground truth, determinism, and the physical top grasp. (That every
built-in scene settles: tests/test_perception_drake.py, in the worlds it renders anyway.)

Noise model for the grasp tests: the target point is the centroid of the object's visible
points (label image + depth: the stand-in for perception's centroid) plus a random offset
of exactly 5 mm in a uniformly random 3-D direction (the issue's "centroid noise of 5 mm").
"""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from scene.scenario import load_scenario, parse_scenario  # noqa: E402
from scene.world import DrakeWorld  # noqa: E402


def exact(name):
    """The built-in scenario seen through an exact camera (camera.noise: none)."""
    return load_scenario(name).with_noise("none")


def noisy_centroid(world, name, rng, mm=5.0):
    c = world.object_centroid(name)
    d = rng.normal(size=3)
    return c + d / np.linalg.norm(d) * mm / 1000


def test_frame_contract_and_labels(drake_world):
    w = drake_world(exact("dirty-behind-clean"), 0)
    f = w.render()
    assert f.rgb.shape == (480, 640, 3) and f.rgb.dtype == np.uint8
    assert f.depth.shape == (480, 640) and f.depth.dtype == np.float32
    assert f.label.shape == (480, 640) and f.label.dtype == np.int32
    assert f.K.shape == (3, 3) and f.X_WC.shape == (4, 4)
    assert set(w.label_to_object.values()) == {"front", "back"}
    for lab, name in w.label_to_object.items():
        assert (f.label == lab).sum() > 2000, name           # every object is in view
    # depth is finite on objects; the camera looks down at the table from its front edge
    assert np.isfinite(f.depth[f.label == next(iter(w.label_to_object))]).all()
    assert f.X_WC[2, 3] > 0.3 and f.X_WC[:3, 2] @ [0, 0, -1] > 0.7
    # back-projected object points lie above the table top (z = 0) and near the truth
    for t in w.ground_truth():
        c = w.object_centroid(t.name, f)
        assert 0.0 < c[2] < 0.1
        assert np.linalg.norm(c[:2] - t.pose[:2, 3]) < 0.04
        assert t.location == "table"
    # no arm pixels in the home pose (labels 3..16 are the arm's bodies)
    arm = {int(w.plant.get_body(b).index()) for b in w.plant.GetBodyIndices(w.h.arm)}
    assert not np.isin(f.label, list(arm)).any()


@pytest.mark.slow
def test_dirt_hidden_behind_clean_cup_until_lifted(drake_world):
    import cv2

    def green(frame, label):
        hsv = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2HSV)
        g = (hsv[..., 0] > 45) & (hsv[..., 0] < 80) & (hsv[..., 1] > 120) & (hsv[..., 2] > 60)
        return int((g & (frame.label == label)).sum())

    from scene.variation import MINIMAL

    # the nominal scene: in a randomised world the put-back cup may land about 1 cm off,
    # enough to uncover part of the patch (docs/drake-world.md, "Randomised worlds")
    w = drake_world(exact("dirty-behind-clean").with_variation(MINIMAL), 0)
    lab = {v: k for k, v in w.label_to_object.items()}
    f = w.render()
    assert green(f, lab["back"]) < 20 and green(f, lab["front"]) == 0
    frames = []
    out = w.execute("LIFT", w.object_centroid("front"), observe=frames.append)
    assert out.ok, out.reason
    assert len(frames) == 1 and out.frame_lifted is frames[0]
    assert green(frames[0], lab["back"]) > 300          # the patch shows while the front cup is up
    # put back (within a couple of cm, so the patch is mostly hidden again)
    assert green(w.render(), lab["back"]) < green(frames[0], lab["back"]) / 3


@pytest.mark.slow
def test_same_seed_same_trajectory(drake_world):
    """(That another seed gives another world - poses, frames - is
    test_seeded_worlds_repeat_bit_for_bit_and_differ_between_seeds'; a WASH in it ran here too.)"""
    def run(seed):
        w = drake_world("isolated-cup", seed)
        out = w.execute("WASH", w.object_centroid("cup1"))
        return out.ok, w.plant.GetPositions(w.plant_context)
    a, b = run(3), run(3)
    assert a[0] and np.array_equal(a[1], b[1])


@pytest.mark.slow
def test_wash_puts_the_isolated_cup_in_the_dishwasher(drake_world):
    """A seeded world's WASH from a noisy centroid succeeds and the physics agrees (the success
    rate over many worlds is `dishbot bench grasps`' isolated-cup case, not a test's; seeds 1
    and 2 ran here too)."""
    rng = np.random.default_rng(2024)
    w = drake_world("isolated-cup", 0)
    out = w.execute("WASH", noisy_centroid(w, "cup1", rng))
    truth = {t.name: t for t in w.ground_truth()}
    assert out.ok, out.reason
    # success is the physics' verdict: the cup is really in the dishwasher
    assert truth["cup1"].location == "dishwasher"
    assert out.held and out.frame_lifted is None


@pytest.mark.slow
def test_lift_puts_back_within_2cm(drake_world):
    """One seeded world's LIFT from a noisy centroid (seeds 1-3 ran here too; put-backs in more
    randomised worlds, a duck and a lying cup: tests/test_grasp_drake.py)."""
    rng = np.random.default_rng(7)
    w = drake_world("isolated-cup", 0)
    X0 = w.ground_truth()[0].pose
    frames = []
    out = w.execute("LIFT", noisy_centroid(w, "cup1", rng), observe=frames.append)
    assert out.ok and out.held, out.reason
    f = frames[0]
    lab = next(iter(w.label_to_object))
    vs, us = np.nonzero(f.label == lab)
    assert len(vs) > 1000                                  # the lifted cup is in the frame
    (t,) = w.ground_truth()
    assert t.location == "table"
    assert np.linalg.norm(t.pose[:2, 3] - X0[:2, 3]) < 0.02
    assert t.pose[2, 2] > 0.99


@pytest.mark.slow
def test_faults_end_the_action_not_the_episode(drake_world):
    w = drake_world("isolated-cup", 0)
    out = w.execute("WASH", np.array([0.5, 0.9, 0.05]))           # out of reach: no IK solution
    assert not out.ok and "IK" in out.reason and not out.held
    out = w.execute("WASH", np.array([np.nan, 0, 0]))
    assert not out.ok and "target" in out.reason
    out = w.execute("LIFT", np.array([0.40, 0.20, 0.05]))          # nothing there: empty grasp
    assert not out.ok and "grasp failed" in out.reason
    assert w.execute("FINISH").ok
    out = w.execute("WASH", w.object_centroid("cup1"))              # the world still works
    assert out.ok, out.reason


def test_an_action_aimed_where_no_object_is_is_a_fault_not_a_crash():
    """gen-1-000, step 7 (after its duck stood when put back): a WASH aimed at the track of a
    cup that had been lost, no true object within 8 cm of the target point, and the hand
    holding something at the end: judging the target's truth raised KeyError (None) and ended
    the episode. It is the action's fault."""
    from types import SimpleNamespace

    from scene.world import _Referee

    truth = SimpleNamespace(poses=lambda: {"cup1": np.eye(4)}, left_table=lambda before: {},
                            still_moving=lambda since=None: {}, disturbed=lambda before, exclude: None,
                            location=lambda name, X: "table")
    for kind in ("WASH", "LIFT"):
        fault, extra = _Referee(truth, None).judge(kind, None)
        assert fault == "no object at the target point (none within 8 cm)" and extra["left_table"] == {}
    assert _Referee(truth, "cup1").judge("LIFT", None)[0] is None


def test_a_cup_that_fell_over_is_found_by_its_middle():
    """gen-5-011 step 3: cup3, dropped in a carry, lay on its side; the WASH aimed at its
    perceived middle, 4.75 cm from its base along its axis plus the centroid's offset, washed it
    and was judged "no object at the target point": the referee took a standing cup's centre
    for every cup not lying in the scenario. A cup's centre is half its height up its axis, as
    it lies now."""
    from types import SimpleNamespace

    from scene.scenario import CUP_HEIGHT
    from scene.truth import Truth

    fallen = np.eye(4)
    fallen[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]        # its axis along +x
    fallen[:3, 3] = [0.30, -0.40, 0.04]
    truth = Truth.__new__(Truth)
    truth._objects = {"cup3": SimpleNamespace(kind="cup", lying=False)}
    truth.poses = lambda: {"cup3": fallen}
    middle = np.array([0.30 + CUP_HEIGHT / 2 + 0.035, -0.40, 0.04])   # 8.25 cm from the base
    assert truth.nearest_object(middle) == "cup3"
    assert truth.nearest_object(middle + [0.09, 0, 0]) is None


@pytest.mark.slow
def test_an_object_still_moving_is_one_that_moves_not_one_whose_contacts_chatter(drake_world):
    """gen-1-124 step 5: a lying cup at rest (creeping 0.05 cm/s) read 2 cm/s at the instant
    the next action ended, and the outcome reported it "still moving". With the poses from when
    the arm set off home, an object is still moving only when it also moved, on the mean, at
    least half of STILL_V since then."""
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.math import RigidTransform

    from scene.layout import STILL_V

    w = drake_world(exact("dirty-behind-clean"), 0)
    truth, st = w.truth, w.station
    body = st.h.bodies["front"]
    since = truth.snapshot()
    st.advance_to(st.time + 1.4)                       # the home phase: the cups rest
    V = SpatialVelocity(np.zeros(3), np.array([1.5 * STILL_V, 0.0, 0.0]))
    st.plant.SetFreeBodySpatialVelocity(st.plant_context, body, V)    # a contact's chatter, at rest
    assert set(truth.still_moving()) == {"front"}                     # the instant's velocity alone
    assert truth.still_moving(since=since) == {}
    X = st.plant.EvalBodyPoseInWorld(st.plant_context, body)
    st.plant.SetFreeBodyPose(st.plant_context, body,
                             RigidTransform(X.rotation(), X.translation() + [0.03, 0.0, 0.0]))
    assert set(truth.still_moving(since=since)) == {"front"}          # 3 cm in 1.4 s, and moving now


def test_knocked_neighbour_is_a_fault():
    sc = parse_scenario("name: t\nobjects:\n  - {name: a, x: 0.52, y: 0.0}\n  - {name: b, x: 0.61, y: 0.0}\n",
                        "t.yaml")
    w = DrakeWorld(sc, seed=0)
    # aim between the cups: the fingers land on both
    out = w.execute("WASH", np.array([0.565, 0.0, 0.07]))
    assert not out.ok
    assert any(k in out.reason for k in ("pushed", "knocked", "grasp failed", "collision")), out.reason


@pytest.mark.slow
def test_straws_make_the_grasp_fail(drake_world):
    """The palm lands on the straws: the descent is blocked and the action aborts (rates for
    straws and lying cups over more trials: `python -m scene.bench rates`, docs/drake-world.md;
    seeds 1 and 2 ran here too)."""
    sc = parse_scenario("name: t\nobjects:\n  - {name: c, x: 0.52, y: 0.0, dirty: true, straws: true}\n", "t.yaml")
    rng = np.random.default_rng(5)
    w = drake_world(sc, 0)
    out = w.execute("WASH", noisy_centroid(w, "c", rng))
    assert not out.ok, out.reason
    (t,) = w.ground_truth()
    assert t.location == "table"


@pytest.mark.slow
def test_seeded_worlds_repeat_bit_for_bit_and_differ_between_seeds(drake_world):
    """The randomised world and the sensor model: the same seed gives the same frames, another
    seed other poses, light, camera pose and noise (scene/variation.py, scene/sensor.py)."""
    def world(seed):
        w = drake_world("dirty-behind-clean", seed)
        return w, w.render(), w.sample.to_json(), {t.name: t.pose[:3, 3] for t in w.ground_truth()}

    a, fa, sa, pa = world(3)
    assert np.array_equal(fa.rgb, a.render().rgb)                     # rendering again: the same frame
    exact = a.render(noise=False)                                        # the sensor model's effect
    _, fc, sc, pc = world(4)
    _, fb, sb, _ = world(3)
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
    assert not np.array_equal(fa.rgb, fc.rgb) and not np.array_equal(fa.depth, fc.depth)
    assert sa == sb != sc
    assert max(np.linalg.norm(pa[n] - pc[n]) for n in pa) > 0.002       # centimetre-scale variation
    lost = np.isfinite(exact.depth) & ~np.isfinite(fa.depth)
    assert 0.002 < lost.mean() < 0.1                                     # shadow bands, grazing edges
    table = (exact.label == 1) & np.isfinite(fa.depth)
    err = (fa.depth - exact.depth)[table]
    assert 0.0008 < 1.4826 * np.median(np.abs(err - np.median(err))) < 0.003   # about Nguyen's 1.4 mm
