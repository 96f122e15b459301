"""Occlusion inheritance in Drake (slow): on tests/scenes/inheritance-handoff.yaml (a low camera;
C hides A's side, A hides B), the prediction made with A in place against what the camera sees
once A is off the table (`dishbot bench inheritance`, scene/perception/inheritance_bench.py)."""

from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

SCENE = str(Path(__file__).parent / "scenes" / "inheritance-handoff.yaml")


def test_removing_a_makes_c_occlude_b_as_predicted():
    from scene.perception.inheritance_bench import measure

    r = measure([SCENE], seeds=(0,))
    (scene,) = r["per_scene"]
    rem = {x["removed"]: x for x in scene["removals"]}
    a = rem["a"]
    # the label image after the removal: C touches B along 21 px (predicted 27 when written)
    assert set(a["true"]) == {"c>b"} and set(a["predicted"]) == {"c>b"}
    assert abs(a["predicted"]["c>b"] - a["true"]["c>b"]) <= 10
    (b,) = [x for x in a["ratios"] if x["object"] == "b"]
    # B's ratio after the removal: nearer the label image's with inheritance than without
    assert abs(b["predicted"] - b["truth"]) < abs(b["paper"] - b["truth"])
    assert r["precision"] == 1.0 and r["recall"] == 1.0


def test_a_tracked_episode_start_carries_the_inheritance():
    from dataclasses import replace

    from planning import model as M
    from planning.actions import Action, Observation
    from planning.world import ModelParams
    from scene.perception.params import PerceptionParams
    from scene.perception.tracker import Tracker
    from scene.scenario import load_scenario
    from scene.world import DrakeWorld

    world = DrakeWorld(load_scenario(SCENE), 0)
    frame = world.render()
    tr = Tracker(PerceptionParams(seed=0), name="handoff", model_params=ModelParams(occlusion_inheritance=True))
    tr.observe(frame)
    wm = tr.world_model()
    back = [o for o in wm.objects if o.inherited]
    assert len(back) == 1
    (a, by), = back[0].inherited.items()
    (c, n), = by.items()
    gone = M.observe(wm, Action("WASH", a), Observation(True, ("C", "-")))
    assert gone.present_occluders(back[0].id) == {c} and M.ratio_of(gone, back[0].id) > 0
    off = replace(wm, params=replace(wm.params, occlusion_inheritance=False))
    assert M.ratio_of(M.observe(off, Action("WASH", a), Observation(True, ("C", "-"))), back[0].id) == 0.0


def test_a_generated_scene_whose_hidden_cup_is_drawn_as_its_fitted_solid():
    """gen-0-023 (5 objects, pairs; the smallest generated scene where the frustum prior was
    wrong): removing cup1 shows cup2 beside cup5 alone. The frustum drawn from cup2's visible
    points also reached toy3 (predicted toy3 on cup2, not seen); cup2's fitted cup does not."""
    from scene.generate import generate_one
    from scene.perception.inheritance_bench import measure

    g = generate_one(0, 23)
    r = measure(jobs=[(g.scenario.with_noise("kinect"), (g.scenario.seed,))])
    (scene,) = r["per_scene"]
    rem = {x["removed"]: x for x in scene["removals"]}["cup1"]
    assert set(rem["true"]) == {"cup5>cup2"} and set(rem["predicted"]) == {"cup5>cup2"}
