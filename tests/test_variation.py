"""Randomised worlds (scene/variation.py): what a seed varies, within the scenario's ranges,
the same draw for the same seed, and the pre-randomisation worlds reproduced exactly."""

import math

import numpy as np
import pytest

from scene.scenario import MIN_GAP_M, footprint_gap, load_scenario, parse_scenario
from scene.variation import MINIMAL, NOMINAL, sample_world


def test_ranges_are_respected_and_documented_defaults():
    sc = load_scenario("sim-9")                  # 8 cups, the tightest built-in
    v = sc.variation
    assert (v.object_position_m, v.object_yaw_deg) == (0.01, 10.0)
    assert v.camera_position_m == 0.003 and v.camera_rotation_deg == 0.3
    for seed in range(30):
        s = sample_world(sc, seed)
        for o, spec in zip(s.objects, sc.objects):
            assert abs(o.x - spec.x) <= v.object_position_m + 1e-12 and abs(o.y - spec.y) <= v.object_position_m + 1e-12
            assert abs(o.yaw_deg - spec.yaw_deg) <= v.object_yaw_deg + 1e-9
            assert abs(o.friction / spec.friction - 1) <= v.friction_fraction + 1e-9
            assert abs(o.mass_scale - 1) <= v.mass_fraction + 1e-9
        assert np.all(np.abs(s.X_WC_true[:3, 3] - s.X_WC_nominal[:3, 3]) <= v.camera_position_m + 1e-12)
        dR = s.X_WC_nominal[:3, :3].T @ s.X_WC_true[:3, :3]
        assert math.degrees(math.acos(min(1.0, (np.trace(dR) - 1) / 2))) <= math.sqrt(3) * v.camera_rotation_deg + 1e-6
        assert np.all(np.abs(s.arm_gain_scale - 1) <= v.arm_gain_fraction + 1e-12)
        assert np.all(np.abs(np.degrees(s.joint_offset)) <= v.joint_offset_deg + 1e-12)
        assert [li.frame for li in s.lights] == ["camera", "world"]
        d = np.array(s.lights[1].direction)
        assert d[2] < -math.sin(math.radians(v.light_elevation_deg[0])) + 1e-9   # from above
        # no two objects overlap
        for i, a in enumerate(s.objects):
            for b in s.objects[:i]:
                sa, sb = sc.object(a.name), sc.object(b.name)
                pa = type(sa)(**{**sa.__dict__, "x": a.x, "y": a.y, "yaw_deg": a.yaw_deg})
                pb = type(sb)(**{**sb.__dict__, "x": b.x, "y": b.y, "yaw_deg": b.yaw_deg})
                assert footprint_gap(pa, pb) >= MIN_GAP_M - 1e-12


def test_same_seed_same_world_other_seeds_differ():
    sc = load_scenario("robot-1")
    a, b, c = sample_world(sc, 3).to_json(), sample_world(sc, 3).to_json(), sample_world(sc, 4).to_json()
    assert a == b
    assert a["objects"] != c["objects"] and a["lights"] != c["lights"] and a["camera_offset_m"] != c["camera_offset_m"]
    spread = [sample_world(sc, s).objects[0].x - sc.objects[0].x for s in range(200)]
    assert np.std(spread) > 0.004                  # about uniform on +-1 cm: sd 5.8 mm


def test_minimal_is_the_old_jitter_and_nominal_is_exact():
    sc = load_scenario("robot-1")
    rng = np.random.default_rng(5)                 # the world's draws before randomisation grew
    s = sample_world(sc.with_variation(MINIMAL), 5)
    for o, spec in zip(s.objects, sc.objects):
        d = rng.uniform(-0.001, 0.001, 2)
        dyaw = rng.uniform(-2.0, 2.0)
        assert (o.dx, o.dy, o.dyaw_deg) == (d[0], d[1], dyaw)
        assert o.friction == spec.friction and o.mass_scale == 1.0
    assert np.array_equal(s.X_WC_true, s.X_WC_nominal) and s.lights == []
    assert np.all(s.arm_gain_scale == 1.0) and np.all(s.joint_offset == 0.0)
    n = sample_world(sc.with_variation(NOMINAL), 5)
    assert all((o.x, o.y, o.yaw_deg) == (spec.x, spec.y, spec.yaw_deg) for o, spec in zip(n.objects, sc.objects))


def test_variation_is_settable_and_checked_in_the_scenario(tmp_path):
    text = ("name: t\nvariation: {object_position_m: 0.002, object_yaw_deg: 0, room_light: false}\n"
            "objects:\n  - {name: a, x: 0.5}\n")
    sc = parse_scenario(text, "t.yaml")
    s = sample_world(sc, 1)
    assert abs(s.objects[0].x - 0.5) <= 0.002 and s.objects[0].yaw_deg == 0.0 and s.lights == []
    from scene.scenario import ScenarioError
    for bad, key in (("variation: {object_position_m: 0.2}", "variation.object_position_m"),
                     ("variation: {light_elevation_deg: [80, 40]}", "variation.light_elevation_deg"),
                     ("camera: {noise: kinekt}", "camera.noise"),
                     ("camera: {kinect: {baseline_m: -1}}", "camera.kinect.baseline_m")):
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
            parse_scenario(f"name: t\n{bad}\nobjects:\n  - {{name: a, x: 0.5}}\n", "t.yaml")
