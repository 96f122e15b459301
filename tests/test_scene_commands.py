"""`dishbot scenes` and `dishbot act`: output contract and clear errors (exit status 2)."""

import json

import pytest

from console.cli import main


def test_scenes_lists_every_builtin(capsys):
    assert main(["scenes"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    from scene.scenario import builtin_names
    assert len(lines) == len(builtin_names()) >= 22
    assert any(line.startswith("isolated-cup ") for line in lines)
    assert main(["scenes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [s["name"] for s in data["scenarios"]]
    assert "sim-10" in names and names.index("sim-2") < names.index("sim-10")


@pytest.mark.parametrize("argv,needle", [
    (["act", "no-such-scene", "WASH:cup1"], "no built-in scenario"),
    (["act", "isolated-cup", "WASH:cup9"], "no object 'cup9'"),
    (["act", "isolated-cup", "GRAB:cup1"], "expected LIFT:<object>"),
    (["act", "isolated-cup", "WASH"], "expected LIFT:<object>"),
    (["act", "isolated-cup", "WASH:cup1", "--noise-mm", "-1"], "--noise-mm"),
])
def test_act_bad_input_exits_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("dishbot act: error: ") and needle in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_act_json_reports_outcomes_and_objects(capsys):
    assert main(["act", "two-dirty-unoccluded", "WASH:cup1", "FINISH", "--json", "--seed", "1"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [s["action"] for s in data["steps"]] == ["WASH:cup1", "FINISH"]
    assert data["steps"][0]["ok"], data["steps"][0]["reason"]
    where = {o["name"]: o["location"] for o in data["objects"]}
    assert where == {"cup1": "dishwasher", "cup2": "table"}


@pytest.mark.slow
def test_bench_sim_quick_json_keys(capsys):
    assert main(["bench", "sim", "--quick", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("realtime_factor", "wash_wall_s", "lift_wall_s", "render_s"):
        assert data[key] > 0, key
    assert data["wash_ok"] == 1 and data["lift_ok"] == 1


@pytest.mark.slow
def test_act_saves_a_standalone_meshcat_recording(tmp_path, capsys):
    out = tmp_path / "wash.html"
    assert main(["act", "isolated-cup", "WASH:cup1", "--html", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["steps"][0]["ok"]
    html = out.read_text()
    assert 0 < len(html) < 5_000_000
    assert "set_animation" in html and "<script src=\"http" not in html


def test_an_action_on_a_robot_id_that_does_not_exist_is_refused():
    """The rule `act` applies before any action runs (one line: the id, the ids there are,
    the scenario's names)."""
    from planning.errors import UsageError

    from console.commands.act import check_targets, parse_actions

    actions = parse_actions(["LIFT:obj2", "WASH:back", "FINISH"], {"front", "back"})
    check_targets(actions, ["obj1", "obj2"], {"front", "back"})  # all known: nothing said
    with pytest.raises(UsageError) as exc:
        check_targets(parse_actions(["LIFT:obj1", "LIFT:obj9"], {"front", "back"}), ["obj2", "obj1"],
                      {"front", "back"})
    assert str(exc.value) == ("action 'LIFT:obj9': no object obj9 here: the robot's ids are obj1, obj2 "
                              "(what perception sees in the first frame); the scenario's names work "
                              "too: back, front")


@pytest.mark.slow
def test_act_on_an_unknown_id_exits_2_before_anything_moves(capsys):
    assert main(["act", "dirty-behind-clean", "WASH:obj1", "LIFT:obj9"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # not even the first action ran
    assert captured.err.strip().splitlines() == [
        "dishbot act: error: action 'LIFT:obj9': no object obj9 here: the robot's ids are obj1, obj2 "
        "(what perception sees in the first frame); the scenario's names work too: back, front"]
