"""gen-5-007 in Drake (slow): `dishbot scenes generate --count 8 --seed 5`, nine objects in
rows seen from a low camera (0.27 m). cup5 stands 60 % hidden behind cup6; aimed at its
visible points' mean (moved the fixed bias back, 1-1.4 cm off its axis) every grasp of it came
within 5 mm of cup6 and it was refused as "blocked by" cup6, so the robot finished with it on
the table. A partly hidden fitted upright cup is aimed at its completion's centre
(scene.grasping.aim, scene.perception.shape.completed_extents) and the grasp is feasible."""

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_a_partly_hidden_upright_cup_is_aimed_at_its_completed_centre():
    from scene.generate import generate_one
    from scene.grasping import Infeasible, grasp_target
    from sessions.drake_env import DrakeEnvironment

    sc = generate_one(5, 7).scenario
    env = DrakeEnvironment(sc, seed=sc.seed, steps=2)
    truth = {o.name: o for o in env.sim.ground_truth()}
    wm = env.world_model()

    def nearest(name):
        return min(wm.objects, key=lambda o: np.linalg.norm(np.asarray(o.centroid[:2]) - truth[name].pose[:2, 3]))

    cup = nearest("cup5")
    assert cup.infeasible is None, cup.infeasible
    # the old aim, the visible points' mean, against the same completed extents: refused
    track = env.tracker.tracks[cup.id]
    old = env.sim.plan_grasp(grasp_target(np.asarray(cup.centroid), track.kind), env._clouds, exclude=cup.id)
    assert isinstance(old, Infeasible) and old.reason.startswith(f"blocked by {nearest('cup6').id}"), old
