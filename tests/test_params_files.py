"""`--params FILE` (CONTRACTS.md contract 4): the model uses the file's parameters, sessions and
results record the file and its sha256, and a bad file is one line naming the file, the field
and the value. (The robot experiment's --params is in test_sessions_experiment.py.)"""

from __future__ import annotations

import hashlib
import json

import pytest

from console.cli import main
from planning.world import ModelParams, load_params, read_params

# a camera that rarely sees dirt: changes the belief, so the simulated truths and rewards change
BLIND = {"theta_dirty": [-3.0, -1.5], "theta_clean": [0.0, 0.0],
         "description": "test", "provenance": {"command": "hand-written"}}


@pytest.fixture
def params_file(tmp_path):
    p = tmp_path / "blind.json"
    p.write_text(json.dumps(BLIND))
    return p


def test_load_params_keeps_defaults_and_metadata(params_file):
    p, record = read_params(params_file)
    assert p.theta_dirty == (-3.0, -1.5) and p.theta_grasp == ModelParams().theta_grasp
    assert record["sha256"] == hashlib.sha256(params_file.read_bytes()).hexdigest()
    assert record["params"]["theta_dirty"] == [-3.0, -1.5] and load_params(params_file) == p


@pytest.mark.parametrize("content, message", [
    ('{"theta_grasp": [-1, "x"]}', "theta_grasp[1]: expected a number, got 'x'"),
    ('{"theta_grasp": [-1]}', "theta_grasp: expected [theta_1, theta_2], got [-1]"),
    ('{"theta_grsp": [-1, 0]}', "theta_grsp: unknown field"),
    ('{"n_prior": -2}', "n_prior: must be >= 1e-09, got -2"),
    ('{"format": "dishbot-world-model", "theta_grasp": [-1, 0]}', "format: expected 'dishbot-params'"),
    ('{"description": "nothing"}', "no model parameters"),
    ('[1, 2]', "expected a JSON object with model parameters, got list"),
    ('{"theta_grasp": [1,', "line 1 column"),
])
def test_bad_params_files_are_one_line_on_every_command(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    for argv in (["simulate", "eight-cups", "--runs", "1"],
                 ["run", "eight-cups", "--env", "simulated", "--auto"],
                 ["console", "eight-cups", "--env", "simulated"],
                 ["experiment", "simulated", "--configs", "eight-cups", "--runs", "1", "--out", str(tmp_path / "o")]):
        assert main([*argv, "--params", str(bad)]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"dishbot {argv[0]}: error: {bad}: ") and message in err, (argv, err)
        assert "\n" not in err
    assert main(["simulate", "eight-cups", "--params", str(tmp_path / "none.json")]) == 2
    assert "none.json: no such params file" in capsys.readouterr().err


def test_simulate_uses_and_reports_the_params(params_file, capsys):
    assert main(["simulate", "eight-cups", "--planner", "heuristic", "--runs", "20", "--json"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert main(["simulate", "eight-cups", "--planner", "heuristic", "--runs", "20", "--json",
                 "--params", str(params_file)]) == 0
    blind = json.loads(capsys.readouterr().out)
    assert paper["params_file"] is None and blind["params_file"]["path"] == str(params_file)
    assert blind["params_file"]["sha256"] == hashlib.sha256(params_file.read_bytes()).hexdigest()
    assert blind["rewards"] != paper["rewards"]


def test_run_records_the_params_in_the_session_and_replay_verifies(params_file, tmp_path, capsys):
    from sessions.reader import read_session

    session = tmp_path / "s.mcap"
    assert main(["run", "eight-cups", "--env", "simulated", "--auto", "--planner", "pomdp", "--horizon", "1",
                 "--steps", "4", "--params", str(params_file), "--record", str(session), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    meta = read_session(str(session)).meta
    assert out["params_file"]["sha256"] == meta["params_file"]["sha256"]
    assert meta["params_file"]["path"] == str(params_file)
    assert meta["initial_world"]["params"]["theta_dirty"] == [-3.0, -1.5]
    params_file.write_text("{}")  # the recorded parameters re-run the session, not the file's new content
    assert main(["replay", str(session), "--verify"]) == 0, capsys.readouterr()


def test_experiment_simulated_with_params_runs_other_tasks(params_file, tmp_path, capsys):
    argv = ["experiment", "simulated", "--configs", "eight-cups", "--runs", "3", "--methods", "heuristic",
            "--workers", "1", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0
    paper = json.loads(capsys.readouterr().out)
    assert main([*argv, "--params", str(params_file)]) == 0
    blind = json.loads(capsys.readouterr().out)
    assert blind["ran"] == 3 and blind["params_file"]["sha256"] == read_params(params_file)[1]["sha256"]
    assert "params_file" not in paper
    assert blind["results"][0]["mean"] != paper["results"][0]["mean"]
    # a params file equal to the world's own parameters is the same task: reused
    same = tmp_path / "paper.json"
    same.write_text(json.dumps({"theta_grasp": list(ModelParams().theta_grasp)}))
    assert main([*argv, "--params", str(same)]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0
