"""World-model files: round trip, built-ins, and one clear error line per bad file."""

import json
import subprocess
import sys

import pytest

from planning.errors import WorldModelError
from planning.world import WorldModel, builtin_names, load_world, save_world
from tests.helpers import cup

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def test_builtins_load_and_round_trip(tmp_path):
    assert {"worked-example", "eight-cups", "single-cup"} <= set(builtin_names())
    for name in builtin_names():
        w = load_world(name)
        path = tmp_path / f"{name}.json"
        save_world(w, path)
        assert load_world(path) == w


def test_eight_cups_is_two_rows_with_hidden_dirt():
    w = load_world("eight-cups")
    assert len(w.objects) == 8
    occluded = [o for o in w.objects if o.occluders]
    assert len(occluded) == 4


def _bad(tmp_path, data, name="w.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(WorldModelError) as exc:
        load_world(path)
    return str(exc.value)


@pytest.mark.parametrize("objects, field, words", [
    ([cup("a", occ={"zz": 3})], "objects[a].occluders.zz", "unknown object id"),
    ([cup("a", succ=-1)], "objects[a].grasps.success", ">= 0"),
    ([cup("a", occ={"a": 3})], "objects[a].occluders.a", "itself"),
    ([cup("a", occ={"b": 3}), cup("b", occ={"a": 4})], "objects[a].occluders.b", "mutual occlusion"),
    ([cup("a", mem=[{"occluders": [], "observed": "greenish"}])], "objects[a].memory[0].observed", "unknown symbol"),
    ([{**cup("a"), "ratio": 1.5}], "objects[a].ratio", "<= 1.0"),
    ([{**cup("a"), "evidence": [{"ratio": 1.2, "observed": "dirty"}]}], "objects[a].evidence[0].ratio", "<= 1.0"),
    ([{**cup("a"), "evidence": [{"ratio": 0.5, "observed": "grey"}]}], "objects[a].evidence[0].observed",
     "unknown symbol"),
    ([{**cup("a"), "evidence": [{"observed": "dirty"}]}], "objects[a].evidence[0].ratio", "missing"),
    ([{**cup("a"), "evidence": {"ratio": 0.5}}], "objects[a].evidence", "expected a list"),
    ([{**cup("a"), "perimeter": float("nan")}], "objects[a].perimeter", "finite"),
    ([cup("a"), cup("a")], "objects", "duplicate"),
    ([{**cup("a"), "colour": "red"}], "objects[a].colour", "unknown field"),
])
def test_bad_world_models_name_file_field_and_problem(tmp_path, objects, field, words):
    msg = _bad(tmp_path, {"objects": objects})
    assert msg.startswith(str(tmp_path / "w.json"))
    assert field in msg and words in msg


def test_nan_literal_and_broken_json(tmp_path):
    assert "finite" in _bad(tmp_path, '{"objects": [{"id": "a", "location": "table", "centroid": [0, 0, 0], "perimeter": NaN}]}')
    assert "invalid JSON" in _bad(tmp_path, '{"objects": [', name="broken.json")


def test_cli_bad_file_is_one_line_and_exit_2(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"objects": [cup("a", occ={"b": 1})]}))
    proc = subprocess.run([sys.executable, "-m", "console", "simulate", str(path), "--planner", "heuristic"],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "objects[a].occluders.b" in lines[0] and "bad.json" in lines[0]
    assert "Traceback" not in proc.stderr
