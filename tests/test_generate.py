"""Generated scenes (scene/generate.py, `dishbot scenes generate`): reproducible from the seed,
accepted by the loader, the promised variety, physically valid (geometry for every scene, Drake
for samples)."""

import math

import numpy as np
import pytest

from console.cli import main
from scene import generate as gen
from scene.scenario import MIN_GAP_M, WORKSPACE_X, WORKSPACE_Y, footprint_gap, load_scenario, object_footprint, \
    parse_scenario

SCENES = 20


@pytest.fixture(scope="module")
def scenes():
    return gen.generate(SCENES, 11)


def test_same_seed_same_bytes_and_scene_k_alone(scenes):
    again = gen.generate(3, 11)
    assert [g.text for g in again] == [g.text for g in scenes[:3]]
    assert gen.generate_one(11, 7).text == scenes[7].text
    assert gen.generate_one(12, 0).text != scenes[0].text


def test_the_loader_reads_every_scene_back_the_same(scenes):
    for g in scenes:
        sc = parse_scenario(g.text, g.name)
        assert sc == g.scenario
        assert sc.name == g.name and 2 <= len(sc.objects) <= 16


def test_variety_over_the_scenes(scenes):
    objs = [o for g in scenes for o in g.scenario.objects]
    kinds = {("toy", o.shape) if o.kind == "toy" else ("cup", "mug" if o.handle else "lying" if o.lying else
                                                      "straws" if o.straws else "plain") for o in objs}
    assert kinds == {("toy", "block"), ("toy", "duck"), ("toy", "tower"), ("cup", "mug"), ("cup", "lying"),
                     ("cup", "straws"), ("cup", "plain")}
    dirty = [o for o in objs if o.dirty]
    assert 0.3 < len(dirty) / sum(o.kind == "cup" for o in objs) < 0.7
    moved = [o for o in dirty if o.dirt_arc_deg != gen.ObjectSpec().dirt_arc_deg]
    assert moved and len({round(o.dirt_azimuth_deg) for o in moved}) > 3
    assert {g.layout for g in scenes} == set(gen.LAYOUTS)
    assert any(g.low_camera for g in scenes) and not all(g.low_camera for g in scenes)
    assert max(len(g.scenario.objects) for g in scenes) >= 12


def test_cameras_within_the_documented_range(scenes):
    r = gen.CAMERA_RANGE
    for g in scenes:
        p, t = np.array(g.scenario.camera.position), np.array(g.scenario.camera.target)
        assert r["target_x"][0] <= t[0] <= r["target_x"][1] and r["target_y"][0] <= t[1] <= r["target_y"][1]
        assert t[2] == 0.0 and r["height_m"][0] <= p[2] <= r["height_m"][1]
        assert r["distance_m"][0] - 1e-4 <= math.hypot(*(p - t)[:2]) <= r["distance_m"][1] + 1e-4
        az = math.degrees(math.atan2(p[1] - t[1], p[0] - t[0]))
        assert r["azimuth_deg"][0] - 0.1 <= az <= r["azimuth_deg"][1] + 0.1
        assert math.hypot(p[0], p[1]) >= r["min_base_distance_m"]
        assert g.low_camera == (p[2] <= r["low_height_m"][1])


def test_every_scene_is_geometrically_valid(scenes):
    touching = 0
    for g in scenes:
        sc = g.scenario
        view = gen._View(sc.camera.position, sc.camera.target)
        outlines = [object_footprint(o, collision=True) for o in sc.objects]
        for i, a in enumerate(sc.objects):
            assert WORKSPACE_X[0] <= a.x <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= a.y <= WORKSPACE_Y[1]
            assert view.sees(a), (g.name, a.name)
            for j in range(i):
                gap = footprint_gap(a, sc.objects[j], outlines[i], outlines[j])   # the collision shapes too
                assert gap >= MIN_GAP_M - 1e-9, (g.name, a.name, sc.objects[j].name, gap)
                touching += gap < 0.004
    assert touching >= 10          # objects touching (1-4 mm apart) are common


def test_scenes_generate_writes_loadable_files_and_keeps_existing_ones(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["scenes", "generate", "--count", "2", "--seed", "3", "--objects", "4-6", "--out", str(out)]) == 0
    files = sorted(out.glob("*.yaml"))
    assert [f.name for f in files] == ["gen-3-000.yaml", "gen-3-001.yaml"]
    for f in files:
        assert 4 <= len(load_scenario(str(f)).objects) <= 6
    assert files[0].read_text() == gen.generate_one(3, 0, (4, 6)).text
    capsys.readouterr()
    assert main(["scenes", "generate", "--count", "1", "--seed", "3", "--objects", "4-6", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["scenes", "generate", "--objects", "9-3", "--out", str(out)]) == 2
    assert "LO-HI" in capsys.readouterr().err


@pytest.mark.slow
def test_generated_scenes_settle_in_drake():
    """The densest of a sample, and one with every kind near others: nothing interpenetrates at
    load, nothing moves more than 3 mm or turns more than 3 degrees in 1.5 s."""
    from scene.settle import settle_check

    sample = gen.generate(12, 5)
    dense = max(sample, key=lambda g: len(g.scenario.objects))
    mixed = max(sample, key=lambda g: len({(o.kind, o.shape, o.lying, o.handle) for o in g.scenario.objects}))
    for g in {dense.name: dense, mixed.name: mixed}.values():
        r = settle_check(g.scenario, g.scenario.seed)
        assert r["valid"], r
