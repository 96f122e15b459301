"""Issue 24's block in front of a cup, seen from a low camera, in Drake (slow): the cup's
segment takes pixels of the block's top face, and the block's top face is a segment of its
own; with the visible points' hulls the block is refused as "blocked by" the cup, with the
completed extents (scene/perception/shape.py) it is grasped and lifted."""

import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def world_frame():
    from scene.perception import PerceptionParams, perceive
    from scene.perception.shape_bench import scenario
    from scene.world import DrakeWorld

    world = DrakeWorld(scenario("block-cup"), seed=0)
    frame = world.render()
    return world, frame, perceive(frame, PerceptionParams())


def test_completed_extents_and_centroids(world_frame):
    from scene.perception import hulltruth

    world, frame, p = world_frame
    rows = hulltruth.score_frame(frame, p, world.ground_truth(), world.label_to_object)
    assert {r["name"] for r in rows} == {"cup1", "block"}
    for r in rows:
        assert r["fitted"] and r["centroid_error_m"] < 0.01 and r["iou"] > 0.7, r
        assert max(r["overlap_m"].values(), default=0.0) < 0.003, r       # no extent inside the other object
    # the old extents: a visible hull reaches into the cup by centimetres
    from scene.perception.shape_bench import visible_completions

    old = hulltruth.score_frame(frame, p, world.ground_truth(), world.label_to_object, visible_completions(frame, p))
    assert max(max(r["overlap_m"].values(), default=0.0) for r in old) > 0.02


def test_block_no_longer_refused_as_blocked(world_frame):
    from scene.grasping import Infeasible
    from scene.perception import shape
    from scene.perception.shape_bench import visible_completions

    world, frame, p = world_frame
    ids = [f"obj{i + 1}" for i in range(len(p.objects))]
    comps = shape.complete(frame, p)
    # the block is two segments (its front face, its top face at a grazing view): one carries it
    blocks = [i for i, c in enumerate(comps) if c.kind == "block"]
    assert len(blocks) == 2 and sorted(c.same_as is None for c in (comps[i] for i in blocks)) == [False, True]
    b = next(i for i in blocks if comps[i].same_as is None)
    visible = {ids[i]: c.hull for i, c in enumerate(visible_completions(frame, p))}
    old = world.plan_grasp(p.objects[b].centroid, visible, exclude=ids[b])
    assert isinstance(old, Infeasible) and old.reason.startswith("blocked by"), old   # the symptom
    new = world.plan_grasp(p.objects[b].centroid, shape.completed_clouds(frame, p, ids), exclude=ids[b])
    assert not isinstance(new, Infeasible), new.reason


def test_block_lifted_in_an_episode():
    from planning.actions import Action
    from sessions.drake_env import DrakeEnvironment
    from scene.perception.shape_bench import scenario

    env = DrakeEnvironment(scenario("block-cup"), seed=0, steps=2)
    truth = {o.name: o for o in env.sim.ground_truth()}
    wm = env.world_model()
    near = [o for o in wm.objects if np.linalg.norm(np.asarray(o.centroid[:2]) - truth["block"].pose[:2, 3]) < 0.04]
    feasible = [o for o in near if o.infeasible is None]
    assert near and feasible, [(o.id, o.infeasible) for o in wm.objects]
    block = feasible[0]
    step = env.execute(Action("LIFT", block.id))
    out = step.info["outcome"]
    assert out["ok"] and out["held"] and out["hand_target"] == "block", out
    assert out["collided_tracked"] == []


def test_the_shape_benchs_truth_counts_a_cups_own_straws():
    """The shape bench's grasp check against the truth (`--grasps`) left out the target's own
    straws, so a straws cup that perception refuses as "blocked by its own straws" (the hand
    stops on them: `straws`, issue 24) was counted a refusal the truth passes."""
    from scene.perception.shape_bench import run_scene

    r = run_scene("straws", 0, True)["grasps"]
    case = next(c for c in r["cases"] if c["truth_name"] == "straws")
    assert case["completed"].startswith("blocked by its own straws"), case
    assert case["truth"].startswith("blocked by straws's straws"), case
    assert r["refused_completed_not_truth"] == 0
