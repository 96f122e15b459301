"""Scenario files: the built-ins load, bad files give one clear line naming file and key."""

import pytest

from planning.errors import InputError
from scene.scenario import ScenarioError, builtin_names, builtin_scenarios, load_scenario, parse_scenario

EXPECTED = {"isolated-cup", "two-dirty-unoccluded", "dirty-behind-clean", "straws", "fallen-cup",
            *(f"robot-{i}" for i in range(1, 5)), *(f"sim-{i}" for i in range(1, 11)),
            "boxed-in", "clutter-10", "corner-cups", "low-friction"}      # issue 11's scenes


def test_builtins_are_the_issue_list():
    assert set(builtin_names()) == EXPECTED


def test_builtins_load_and_match_their_descriptions():
    scs = builtin_scenarios()
    for name, sc in scs.items():
        assert sc.name == name
        assert sc.description
        assert sc.camera.width == 640 and sc.camera.height == 480
    for i in range(1, 11):
        cups = scs[f"sim-{i}"].objects
        assert len(cups) == 8 and all(o.kind == "cup" for o in cups)
        assert sum(o.dirty for o in cups) == 4
    # sim-3: the dirty cups are the front row (nearest the camera, larger x)
    sim3 = scs["sim-3"].objects
    front = max(o.x for o in sim3)
    assert all(o.dirty == (o.x == front) for o in sim3)
    assert any(o.straws for o in scs["straws"].objects)
    assert any(o.lying for o in scs["fallen-cup"].objects)
    assert any(o.kind == "toy" for o in scs["robot-4"].objects)
    assert not any(o.kind == "toy" for n in ("robot-1", "robot-2", "robot-3") for o in scs[n].objects)
    dbc = {o.name: o for o in scs["dirty-behind-clean"].objects}
    assert dbc["back"].dirty and not dbc["front"].dirty and dbc["front"].x > dbc["back"].x


def test_typed_values():
    sc = parse_scenario("name: t\nobjects:\n  - {name: c, x: 0.5, y: 0.1, mass: 0.3}\n", "t.yaml")
    assert sc.objects[0].mass == 0.3 and sc.objects[0].friction == 0.8 and sc.objects[0].kind == "cup"


BAD = [
    ("name: t\nobjects:\n  - {name: c, x: 0.5, colour: red}\n", "objects[0].colour", "unknown key"),
    ("name: t\nobjects:\n  - {name: c, x: abc}\n", "objects[0].x", "expected a number"),
    ("name: t\nobjects:\n  - {name: c, x: 0.5, dirty: maybe}\n", "objects[0].dirty", "true or false"),
    ("name: t\nobjects:\n  - {name: c, x: 2.0}\n", "objects[0].x", "outside the workspace"),
    ("name: t\nobjects:\n  - {name: c, kind: plate}\n", "objects[0].kind", "'plate'"),
    ("name: t\nobjects:\n  - {name: c, kind: toy}\n", "objects[0].shape", "shape"),
    ("name: t\nobjects:\n  - {name: c, x: 0.5}\n  - {name: c, x: 0.6}\n", "objects[1].name", "duplicate"),
    ("name: t\nobjects:\n  - {name: a, x: 0.5}\n  - {name: b, x: 0.52}\n", "objects[1]", "overlaps"),
    ("name: t\nobjects:\n  - {name: a, mass: -1}\n", "objects[0].mass", "kg"),
    ("name: t\nobjects:\n  - {name: a, friction: 0}\n", "objects[0].friction", "[0.05, 2]"),
    ("name: t\nobjects: []\n", "objects", "empty"),
    ("objects:\n  - {name: a}\n", "name", "missing"),
    ("name: t\ncamera: {fov_y_deg: 400}\nobjects:\n  - {name: a}\n", "camera.fov_y_deg", "degrees"),
    ("name: t\ncamera: {position: [1, 2]}\nobjects:\n  - {name: a}\n", "camera.position", "3 numbers"),
    ("name: t\nobjects: {a: 1}\n", "objects", "expected a list"),
    ("name: [t\n", "line", "not valid YAML"),
    ("- 1\n- 2\n", "(top level)", "mapping"),
    ("", None, "empty file"),
]


@pytest.mark.parametrize("text,key,problem", BAD)
def test_bad_files_name_file_and_key(tmp_path, text, key, problem):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert isinstance(e.value, InputError)
    assert msg.startswith(str(f)), msg
    if key:
        assert key in msg, msg
    assert problem in msg, msg
    assert "\n" not in msg


def test_unknown_builtin_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="no built-in scenario"):
        load_scenario("no-such-scene")
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "missing.yaml")
