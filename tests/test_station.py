"""The station (scene/station.py): its state is in the Drake Context, and `reset(seed)` gives the
world a fresh build would give, bit for bit; the robot's side (scene/robot.py) never hands out
the truth."""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from scene.layout import HOME  # noqa: E402
from scene.world import DrakeWorld  # noqa: E402


def test_the_command_and_the_robots_memory_live_in_the_context(drake_world):
    w = drake_world("isolated-cup", 0)
    robot = w.robot
    assert np.array_equal(robot.commanded(), HOME) and robot.placed() == 0
    saved = w.context.Clone()
    q = HOME + 0.1
    robot.hold(q)
    robot.set_placed(3)
    assert np.array_equal(robot.commanded(), q) and robot.placed() == 3
    w.context.SetTimeStateAndParametersFrom(saved)          # the Context is all there is
    assert np.array_equal(robot.commanded(), HOME) and robot.placed() == 0
    robot.hold(q)
    robot.set_placed(2)
    w.reset(5)
    assert np.array_equal(robot.commanded(), HOME) and robot.placed() == 0 and w.seed == 5
    frame = robot.render()
    assert frame.label is None and w.render().label is not None     # the label image is the truth's


def _fingerprint(w, actions):
    out = {"sample": w.sample.to_json(), "q0": w.plant.GetPositions(w.plant_context).copy()}
    f = w.render()
    out["frame0"] = (f.rgb.copy(), f.depth.copy(), f.label.copy())
    for kind, name in actions:
        seen = []
        o = w.execute(kind, w.object_centroid(name), observe=seen.append if kind == "LIFT" else None)
        out[kind, name] = (o.ok, o.reason, o.held, o.target, o.sim_s, o.hand, o.grasp, o.collided, o.left_table,
                           [(s.rgb.copy(), s.depth.copy(), s.label.copy()) for s in seen],
                           w.plant.GetPositions(w.plant_context).copy(), w.plant.GetVelocities(w.plant_context).copy())
        log = w.robot_log.take()
        out[kind, name, "log"] = ([s.time for s in log], np.concatenate([s.poses.ravel() for s in log]))
    f = w.render()
    out["frame1"] = (f.rgb.copy(), f.depth.copy(), f.label.copy())
    return out


def _same(a, b, where=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b), where
    else:
        assert a == b, where


@pytest.mark.slow
def test_a_reset_world_is_a_fresh_one_bit_for_bit():
    """A world that ran another episode (another seed: other friction, mass, gains, joint
    offsets, camera pose and light; an object washed, its dishwasher memory used), reset to
    seed 4, runs the same LIFT to the same bits as a world built for seed 4: frames (the one
    taken while holding the cup up too), joints, the outcome, the robot log. (That the reset
    empties the robot's memory: the test above.)"""
    actions = [("LIFT", "front")]
    used = DrakeWorld("dirty-behind-clean", 3)
    used.execute("WASH", used.object_centroid("front"))
    assert used.robot.placed() == 1                   # the robot remembers a dishwasher spot taken
    used.reset(4)
    again = _fingerprint(used, actions)
    fresh = _fingerprint(DrakeWorld("dirty-behind-clean", 4), actions)
    assert fresh["LIFT", "front"][0] and len(fresh["LIFT", "front"][9]) == 1, fresh["LIFT", "front"][1]
    _same(again, fresh)


def test_a_world_reset_to_another_camera_model_and_variation_is_a_fresh_one():
    """`reset(seed, scenario=...)` with the scenario through another camera model and varied by
    other ranges (the same diagram) gives the world a station built for that scenario gives: the
    same draw and frame, bit for bit (tests/test_perception_drake.py renders the nominal exact
    frames so); a scenario that builds another diagram is refused."""
    from scene.scenario import load_scenario
    from scene.variation import MINIMAL

    sc = load_scenario("isolated-cup")
    exact = sc.with_noise("none").with_variation(MINIMAL)
    used = DrakeWorld(sc, 3)
    used.render()
    used.simulator.AdvanceTo(used.time + 0.1)
    used.reset(2, scenario=exact)
    assert used.scenario is exact and used.sensor is None
    fresh = DrakeWorld(exact, 2)
    _same({"sample": used.sample.to_json(), "q": used.plant.GetPositions(used.plant_context)},
          {"sample": fresh.sample.to_json(), "q": fresh.plant.GetPositions(fresh.plant_context)})
    a, b = used.render(), fresh.render()
    _same((a.rgb, a.depth, a.label, a.time), (b.rgb, b.depth, b.label, b.time))
    moved = load_scenario("isolated-cup")
    moved.objects[0].x += 0.01
    with pytest.raises(ValueError, match="another diagram"):
        used.reset(0, scenario=moved)
    assert used.scenario is exact
