"""Perception on the Drake world's frames (slow): accuracy on every built-in scenario with exact
images and through the Kinect model (the benchmark, `dishbot bench perception --noise kinect
--seeds 5`, measures the issue's targets over more seeds), the captured planning worlds up
to date, a LIFT that reveals hidden dirt, and the perceive/capture commands; and, in the same
seed-0 worlds, that every built-in scene settles."""

import json
import math

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def without_solids(frames):
    """The frames without the true solids: measure() then skips the hull scores (`geometry`,
    about 95 % of its time here), which these tests do not check - the scoring of hulls against
    the true solids is tests/test_perception_scoring.py's."""
    import dataclasses

    return [dataclasses.replace(bf, solids=None) for bf in frames]


def one_second_later(world):
    """(poses, the deepest interpenetration) of the world's objects one simulated second on."""
    world.simulator.AdvanceTo(world.time + 1.0)
    res = world.plant.get_contact_results_output_port().Eval(world.plant_context)
    depth = max([res.point_pair_contact_info(i).point_pair().depth for i in range(res.num_point_pair_contacts())]
                or [0.0])
    return {t.name: t for t in world.ground_truth()}, depth


@pytest.fixture(scope="module")
def builtin_worlds():
    """Seed 0's world of every built-in: its first frame through the Kinect model (the
    built-ins' camera model: the frames of `dishbot bench perception --noise kinect`) with its
    exact twin, the objects' truth then, and one simulated second later; and the exact first
    frame of its nominal scene (scene.variation.MINIMAL: the `bench` fixture's), from the same
    world reset to that scenario (`DrakeWorld.reset(seed, scenario=...)`: the same diagram, so
    the frames `render_first_frames(seed=0, noise="none", variation=MINIMAL)` renders in fresh
    worlds, bit for bit: tests/test_station.py) rather than building every world twice."""
    from scene.perception.bench import bench_frame
    from scene.scenario import builtin_names, load_scenario
    from scene.variation import MINIMAL
    from scene.world import DrakeWorld

    frames, rest, nominal = [], {}, []
    for name in builtin_names():
        sc = load_scenario(name)
        assert sc.camera.noise == "kinect", name
        world = DrakeWorld(sc, 0)
        frames.append(bench_frame(world, sc))
        rest[name] = ({t.name: t for t in world.ground_truth()}, *one_second_later(world))
        exact = sc.with_noise("none").with_variation(MINIMAL)
        world.reset(0, scenario=exact)
        nominal.append(bench_frame(world, exact))
    return without_solids(frames), rest, without_solids(nominal)


@pytest.fixture(scope="module")
def frames(builtin_worlds):
    """Seed 0's first frame of every built-in, through the Kinect model, with its exact twin."""
    return builtin_worlds[0]


def test_every_builtin_scene_settles(builtin_worlds):
    """Every object in the camera's view, resting on the table without interpenetration, and
    still there, upright as it was, one simulated second later."""
    frames, rest, _ = builtin_worlds
    for bf in frames:
        for lab, obj in bf.label_to_object.items():
            assert (bf.truth.label == lab).sum() > 300, (bf.name, obj)
        before, after, depth = rest[bf.name]
        assert depth < 0.001, f"{bf.name}: interpenetration {depth * 1000:.1f} mm"
        for name, t in after.items():
            X0 = before[name].pose
            assert np.linalg.norm(t.pose[:3, 3] - X0[:3, 3]) < 0.002, (bf.name, name)
            assert t.pose[:3, 2] @ X0[:3, 2] > math.cos(math.radians(1.0)), (bf.name, name)
            assert t.location == "table", (bf.name, name)


@pytest.fixture(scope="module")
def bench(builtin_worlds):
    """Exact images of the nominal scenes (scene.variation.MINIMAL: the worlds before
    randomisation, from which the planning worlds are captured)."""
    from scene.perception.bench import measure

    exact = builtin_worlds[2]
    return exact, measure(exact, repeats=0)


def test_accuracy_through_the_kinect_model(frames):
    from scene.perception.bench import measure

    r = measure(frames, repeats=0)
    bad = [(p["scenario"], p["objects_perceived"], p["objects_truth"]) for p in r["per_frame"] if not p["count_exact"]]
    assert r["count_exact_fraction"] >= 0.94, bad             # at most one of the 19 scenes off
    assert r["relation_precision"] >= 0.95 and r["relation_recall"] >= 0.95, r["per_scenario"]
    assert r["ratio_mae"] <= 0.03
    assert r["dirt_accuracy"] >= 0.97 and r["clean_seen_dirty"] == 0
    assert r["hidden_dirt"] > 0 and r["hidden_dirt_seen_clean"] == r["hidden_dirt"]


def test_every_builtin_scenario_meets_the_accuracy_targets(bench):
    frames, r = bench
    from scene.scenario import builtin_names

    assert r["scenarios"] == len(builtin_names()) >= 1
    assert r["count_exact_fraction"] == 1.0, [p["scenario"] for p in r["per_frame"] if not p["count_exact"]]
    assert r["relation_precision"] >= 0.95 and r["relation_recall"] >= 0.95
    assert r["relations_truth"] > 0
    for p in r["per_frame"]:
        assert p["count_exact"], p["scenario"]
        assert p["ratio_mae"] <= 0.05, p
        for o in p["objects"]:
            assert o["truth"] is not None, p["scenario"]
            assert abs(o["ratio"] - o["ratio_truth"]) <= 0.05, (p["scenario"], o)
            assert o["observed"] == o["observed_truth"], (p["scenario"], o)   # dirt vs visible green
    assert r["clean_seen_dirty"] == 0
    assert r["hidden_dirt"] > 0 and r["hidden_dirt_seen_clean"] == r["hidden_dirt"]
    # of the hidden dirt, the objects that still show some green (under the threshold)
    partly = sum(1 for bf, p in zip(frames, r["per_frame"]) for o in p["objects"]
                 if o["truth"] is not None and bf.dirty.get(o["truth"]) and o["observed_truth"] == "clean"
                 and o["green_truth"] > 0)
    assert r["hidden_dirt_partly_in_view"] == partly <= r["hidden_dirt"]


def test_captured_configurations_are_up_to_date(bench):
    """`dishbot capture --all` would write the same files (perception or scenes changed?): the
    bench's exact frames of the nominal scenes are the frames `capture` perceives (the same
    scenario, camera model, variation and seed, each the first frame of a fresh world)."""
    from console.commands.capture import SIM_CONFIGURATIONS, perceived_world
    from planning.world import load_world

    sims = {bf.name: bf for bf in bench[0] if bf.name in SIM_CONFIGURATIONS}
    assert sorted(sims) == sorted(SIM_CONFIGURATIONS)
    for name, bf in sims.items():
        fresh, warnings = perceived_world(bf.frame, bf.seed, name)
        assert warnings == []
        assert fresh.to_json() == load_world(name).to_json(), f"{name}: run `dishbot capture --all`"


def test_every_first_frame_gives_a_valid_world_model(frames):
    from planning.world import WorldModel
    from scene.perception import Tracker

    for bf in frames:
        tr = Tracker(name=bf.name)
        rep = tr.observe(bf.frame)
        assert rep.warnings == [], (bf.name, rep.warnings)
        w = tr.world_model()
        assert len(w.objects) == len(bf.label_to_object) - len(bf.off_table)
        assert WorldModel.from_json(w.to_json()).to_json() == w.to_json()


def test_lifting_the_front_cup_reveals_the_dirt_behind_it_then_washing_it(drake_world):
    from planning.actions import Observation
    from scene.perception import Tracker

    world = drake_world("dirty-behind-clean", 0)
    tr = Tracker(name="dirty-behind-clean")
    rep = tr.observe(world.render())
    w = tr.world_model()
    front = max(w.objects, key=lambda o: o.centroid[0])
    back = min(w.objects, key=lambda o: o.centroid[0])
    assert list(back.occluders) == [front.id] and back.remembered([front.id]) == "clean"
    out = world.execute("LIFT", np.asarray(front.centroid))
    assert out.ok and out.frame_lifted is not None, out.reason
    step = tr.after_action(f"LIFT:{front.id}", frame=world.render(), lifted_frame=out.frame_lifted)
    assert step.grasp is True and step.observation == Observation(True, ("D",))
    after = tr.world_model()
    assert after.object(back.id).remembered([]) == "dirty"
    assert after.object(front.id).grasp_success == 1 and after.object(front.id).on_table
    assert not [e for e in step.events if e["event"] in ("vanished", "appeared")], step.events
    # then WASH it: it leaves the table, and the back cup is in plain view
    out = world.execute("WASH", np.asarray(after.object(front.id).centroid))
    assert out.ok, out.reason
    step = tr.after_action(f"WASH:{front.id}", frame=world.render())
    assert step.grasp is True and step.observation == Observation(True, ("D",))
    final = tr.world_model()
    assert final.object(front.id).location == "dishwasher"
    assert final.present_occluders(back.id) == frozenset()
    assert [e["event"] for e in step.events] == ["washed"]


def test_perceive_and_capture_commands(tmp_path, capsys, monkeypatch):
    from console.cli import main
    from planning.world import load_world

    png = tmp_path / "seen.png"
    assert main(["perceive", "dirty-behind-clean", "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["objects"]) == 2 and out["warnings"] == []
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["perceive", "dirty-behind-clean"]) == 0
    assert "obj1" in capsys.readouterr().out
    dest = tmp_path / "w.json"
    assert main(["capture", "dirty-behind-clean", "-o", str(dest)]) == 0
    w = load_world(str(dest))
    assert len(w.objects) == 2 and sum(1 for o in w.objects if o.occluders) == 1
    assert main(["capture", "no-such-scene"]) == 2
    assert "no-such-scene" in capsys.readouterr().err
    assert main(["capture"]) == 2
    # a segment the tracker takes for a piece of another object has no id: it is listed as that
    # object's piece (it crashed the command: gen-1-001's first frame); here the hidden cup is
    # made a "piece" of the front one by a fragment fraction no real rule has
    import scene.perception.tracker as tracker

    monkeypatch.setattr(tracker, "FRAGMENT_FRACTION", 0.99)
    assert main(["perceive", "dirty-behind-clean", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(o["id"], o["shown"]) for o in out["objects"]][-1] == (None, "piece of obj1")
    assert main(["perceive", "dirty-behind-clean"]) == 0
    assert "piece of obj1" in capsys.readouterr().out
