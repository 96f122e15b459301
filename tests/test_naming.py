"""One name per object and different names for different things (sessions/naming.py)."""

from __future__ import annotations

import re

import pytest

from console.cli import main
from planning.world import builtin_names, load_world
from scene.scenario import SCENARIO_DIR
from sessions.naming import label, labels, names_line, truth_label


def test_labels_put_the_simulators_name_beside_the_robots_id():
    names = {"obj1": "back", "obj2": "front", "obj10": "cup3"}
    assert label("obj1", names) == "obj1 (back)"
    assert label("obj7", names) == "obj7"
    assert truth_label("front", names) == "obj2 (front)"
    assert truth_label("cup9", names) == "(cup9, never tracked)"
    assert truth_label("cup1", {}) == "cup1"  # the simulated dynamics: ids are the robot's
    assert labels([], names) == "none"
    assert names_line(names) == "obj1 = back, obj2 = front, obj10 = cup3"


def test_a_world_model_named_like_a_scenario_is_that_scenarios_capture():
    """Hand-written world models have names no scenario has; the ones that share a scenario's
    name were captured from it (their ids are the tracker's objN)."""
    scenarios = {p.stem for p in SCENARIO_DIR.glob("*.yaml")}
    shared = set(builtin_names()) & scenarios
    assert "dirty-behind-clean" not in builtin_names() and "worked-example" in builtin_names()
    for name in shared:
        world = load_world(name)
        assert all(re.fullmatch(r"obj[0-9]+", o.id) for o in world.objects), name


def test_plan_on_a_scenario_name_says_what_it_is(capsys):
    assert main(["plan", "dirty-behind-clean"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a Drake scenario, not a world model" in err[0]
    assert "dishbot capture dirty-behind-clean" in err[0]


@pytest.mark.parametrize("argv", [["simulate", "straws"], ["run", "straws", "--auto", "--env", "simulated"],
                                  ["console", "straws", "--env", "simulated"]])
def test_every_world_model_command_points_at_capture_for_a_scenario(argv, capsys):
    assert main(argv) == 2
    assert "is a Drake scenario, not a world model" in capsys.readouterr().err


def test_act_accepts_the_robots_ids_and_the_scenarios_names():
    from console.commands.act import parse_actions

    assert parse_actions(["LIFT:obj2", "WASH:back", "FINISH"], {"front", "back"}) == [
        ("LIFT", "obj2"), ("WASH", "back"), ("FINISH", None)]


def test_run_and_replay_summaries_name_objects_by_the_robots_ids():
    from console.commands.run import final_lines

    final = {"in_dishwasher": ["obj1"], "dirty_on_table": [], "dirty_total": 1, "total_reward": 5.0,
             "tracked": {"obj2": "front"}, "names": {"obj1": "back", "obj2": "front"}, "never_tracked": []}
    expected = ["  in dishwasher: obj1 (back)", "  dirty on table: none", "  dirty total: 1",
                "  names (robot id = simulator's object): obj1 = back, obj2 = front"]
    assert final_lines(final) == expected
    # a session recorded before the summaries listed robot ids reads the same
    old = {**final, "in_dishwasher": ["back"]}
    del old["never_tracked"]
    assert final_lines(old) == expected
    never = {**final, "dirty_on_table": ["cup9"], "never_tracked": ["cup9"]}
    assert final_lines(never)[1:3] == ["  dirty on table: (cup9, never tracked)", "  dirty total: 1"]
    assert "  never tracked (the simulator's names): cup9" in final_lines(never)


def test_the_drake_final_summary_lists_the_robots_ids_with_the_names_beside():
    """`run --json`'s `final` and the `/summary` channel name objects as the steps do."""
    from types import SimpleNamespace

    from sessions.drake_env import DrakeEnvironment

    class Truth(SimpleNamespace):
        pass

    truth = [Truth(name="front", location="table", dirty=False), Truth(name="back", location="dishwasher", dirty=True),
             Truth(name="cup3", location="table", dirty=True), Truth(name="cup4", location="floor", dirty=True)]
    env = SimpleNamespace(sim=SimpleNamespace(ground_truth=lambda: truth),
                          names={"obj1": "back", "obj2": "front", "obj3": "cup4", "obj5": "cup4"},
                          total_reward=5.0, track_truth=lambda t: {"obj2": "front"})
    final = DrakeEnvironment.final_summary(env)
    assert final["in_dishwasher"] == ["obj1"] and final["clean_in_dishwasher"] == []
    assert final["dirty_on_table"] == ["cup3"] and final["never_tracked"] == ["cup3"]
    assert final["dirty_elsewhere"] == ["obj5"]   # the latest track of cup4
    assert final["names"] == env.names and final["dirty_total"] == 3
