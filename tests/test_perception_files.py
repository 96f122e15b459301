"""`--perception FILE` (docs/perception.md, "Perception parameters from a file"): the reader
(scene.perception.params_file.read_perception_params), its one-line errors on every command that
perceives Drake frames, the parameters reaching the tracker of `dishbot run`, the session's
record and `replay`, and the run stores of the Drake experiments. (The option's bad paths are
in tests/test_adversarial.py's INPUT_COMMANDS and its hand-edited metas.)"""

from __future__ import annotations

import hashlib
import json

import pytest

from console.cli import main
from planning.errors import UsageError
from scene.perception.params import RULES, PerceptionParams
from scene.perception.params_file import perception_params, read_perception_params

PAPER_DIRT = {"dirty_pixels": 100, "description": "the paper's dirt rule"}


@pytest.fixture
def paper_dirt(tmp_path):
    p = tmp_path / "paper-dirt.json"
    p.write_text(json.dumps(PAPER_DIRT))
    return p


def test_a_perception_file_round_trips(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"dirty_pixels": 100, "dirt_max_distance": 50, "join_fragments": False,
                             "workspace_min": [0.1, -0.4], "dirt_colours": [[30, 170, 40], [15, 90, 20]],
                             "clean_colours": []}))
    params, record = read_perception_params(f)
    assert params == PerceptionParams(dirty_pixels=100, dirt_max_distance=50.0, join_fragments=False,
                                      workspace_min=(0.1, -0.4), dirt_colours=((30, 170, 40), (15, 90, 20)),
                                      clean_colours=())
    assert record["path"] == str(f) and record["sha256"] == hashlib.sha256(f.read_bytes()).hexdigest()
    assert record["params"]["dirt_colours"] == [[30, 170, 40], [15, 90, 20]]
    assert record["params"]["dirt_max_distance"] == 50.0 and "seed" not in record["params"]
    # the record, as a session stores it (JSON), stands for the same parameters, with the command's seed
    again = json.loads(json.dumps(record))
    assert perception_params(again, seed=7) == PerceptionParams(seed=7, **{
        k: getattr(params, k) for k in record["params"]})
    assert perception_params(None, seed=3) == PerceptionParams(seed=3)
    assert set(RULES) <= set(PerceptionParams.__dataclass_fields__)


@pytest.mark.parametrize("content, message", [
    ('{"dirty_pixels": "100"}', "dirty_pixels: expected a whole number, got '100'"),
    ('{"dirty_pixels": 100.0}', "dirty_pixels: expected a whole number, got 100.0"),
    ('{"dirty_pixels": true}', "dirty_pixels: expected a whole number, got True"),
    ('{"dirt_max_distance": false}', "dirt_max_distance: expected a number, got False"),
    ('{"dirt_max_distance": NaN}', "dirt_max_distance: must be finite, got nan"),
    ('{"dirt_max_distance": 1e999}', "dirt_max_distance: must be finite, got inf"),
    ('{"join_fragments": 1}', "join_fragments: expected true or false, got 1"),
    ('{"dirt_colours": [[30, 170]]}', "dirt_colours[0]: expected a colour [r, g, b] (sRGB, 0..255), got [30, 170]"),
    ('{"dirt_colours": [[30, 170, 256]]}', "dirt_colours[0][2]: must be a whole number in 0..255, got 256"),
    ('{"dirt_colours": "green"}', "dirt_colours: expected a list of at most 256 colours"),
    ('{"dirt_colours": []}', "dirt_colours: invalid value () (must be at least one colour)"),
    ('{"workspace_min": [0.1]}', "workspace_min: expected [x, y] (metres), got [0.1]"),
    ('{"dirty_pixels": 0}', "dirty_pixels: invalid value 0 (must be >= 1)"),
    ('{"max_height": 0.001}', "max_height: invalid value 0.001 (must be > min_height = 0.006)"),
    ('{"outline_rounds": 1000}', "outline_rounds: must be a whole number in 0..100, got 1000"),
    ('{"seed": 3}', "seed: not set by a perception file: the command decides perception's seed"),
    ('{"dirty_pixel": 100}', "dirty_pixel: unknown perception parameter; did you mean dirty_pixels?"),
    ('{"colour": 1}', "colour: unknown perception parameter"),
    ('{"description": "nothing"}', "no perception parameters"),
    ('[100]', "expected a JSON object with perception parameters"),
    ('{"dirty_pixels": 1, "dirty_pixels": 2}', "dirty_pixels: appears twice"),
    ('{"dirty_pixels": 1', "line 1 column"),
])
def test_bad_perception_files_are_one_line_naming_file_field_and_value(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    assert main(["run", "isolated-cup", "--auto", "--perception", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"dishbot run: error: {bad}: ") and message in err, err
    assert "\n" not in err and "perception parameters:" not in err  # the file is the source, not the dataclass


def test_every_command_that_perceives_refuses_a_bad_file_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"dirty_pixels": -5}')
    for argv in (["run", "isolated-cup", "--auto"], ["console", "isolated-cup"], ["act", "isolated-cup", "FINISH"],
                 ["perceive", "isolated-cup"], ["capture", "isolated-cup"], ["bench", "perception"],
                 ["bench", "tracking"], ["calibrate", "--out", str(tmp_path / "c")],
                 ["experiment", "robot", "--out", str(tmp_path / "r")]):
        assert main([*argv, "--perception", str(bad)]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err == f"dishbot {argv[0]}: error: {bad}: dirty_pixels: must be a whole number in 0..1000000, got -5", \
            (argv, err)
    assert not (tmp_path / "c").exists() and not (tmp_path / "r").exists()
    # where perception parameters mean nothing: said, not ignored
    good = tmp_path / "good.json"
    good.write_text('{"dirty_pixels": 100}')
    for argv, words in ((["run", "single-cup", "--auto", "--env", "simulated"], "--perception needs the Drake world"),
                        (["bench", "planner"], "--perception is for bench perception and tracking"),
                        (["capture", "--all"], "--perception is for one SCENARIO")):
        assert main([*argv, "--perception", str(good)]) == 2, argv
        assert words in capsys.readouterr().err


def test_run_hands_the_files_parameters_to_the_tracker_and_records_them(paper_dirt, tmp_path, monkeypatch, capsys):
    """The option reaches the Drake environment's perception (no Drake world is built: the
    environment is stopped at its construction, as the session's meta is made after it)."""
    import sessions.drake_env as drake_env

    seen = {}

    class Stop(UsageError):
        pass

    def fake_environment(scenario, seed, **kw):
        seen.update(kw)
        raise Stop("stopped before the Drake world")

    monkeypatch.setattr(drake_env, "DrakeEnvironment", fake_environment)
    assert main(["run", "isolated-cup", "--auto", "--perception", str(paper_dirt)]) == 2
    assert "stopped before the Drake world" in capsys.readouterr().err
    assert seen["perception_params"] == PerceptionParams(dirty_pixels=100)
    seen.clear()
    assert main(["run", "isolated-cup", "--auto"]) == 2
    assert "perception_params" not in seen  # the default: as before the option existed
    capsys.readouterr()


def test_the_session_meta_records_the_file_and_replay_shows_it(paper_dirt, tmp_path, monkeypatch, capsys):
    """open_episode's meta (a simulated episode standing in for the Drake one, which is the
    same code path: sessions.setup) holds the record; `replay --headless` shows it."""
    import sessions.setup as setup
    from sessions.reader import read_session

    record = read_perception_params(paper_dirt)[1]
    real = setup.build_environment

    def environment(env, source, **kw):
        assert kw.pop("perception_file") == record
        return real("simulated", "eight-cups", **kw)

    monkeypatch.setattr(setup, "build_environment", environment)
    session = tmp_path / "s.mcap"
    with setup.open_episode(env="drake", source="isolated-cup", planner="heuristic", params={}, seed=0, steps=1,
                            record=str(session), perception_file=record) as episode:
        episode.run_auto()
    meta = read_session(str(session)).meta
    assert meta["perception_file"] == record
    assert main(["replay", str(session), "--headless"]) == 0
    out = capsys.readouterr().out
    assert f"  perception parameters from {paper_dirt} (sha256 {record['sha256'][:16]}): dirty_pixels=100" in out
    # and without the option, no such key
    monkeypatch.setattr(setup, "build_environment", real)
    plain = tmp_path / "plain.mcap"
    assert main(["run", "eight-cups", "--auto", "--env", "simulated", "--planner", "heuristic", "--steps", "1",
                 "--record", str(plain)]) == 0
    assert "perception_file" not in read_session(str(plain)).meta
    capsys.readouterr()


def test_the_robot_experiment_keys_its_runs_by_the_perception_file(paper_dirt, tmp_path):
    import csv

    from sessions import perception_runs
    from sessions.experiment_robot import KEY_COLUMNS, RobotSpec, make_chunks

    record = read_perception_params(paper_dirt)[1]
    base = dict(scenes=[1], out=tmp_path, runs=1, seed=5, env="simulated", source="eight-cups", horizon=1)
    plain, with_file = make_chunks(RobotSpec(**base)), make_chunks(RobotSpec(**base, perception_file=record))
    assert RobotSpec(**base).key_columns == KEY_COLUMNS                    # the default store: as it was
    assert RobotSpec(**base, perception_file=record).key_columns == [*KEY_COLUMNS, "perception_sha"]
    assert all("perception_sha" not in c["key"] for c in plain)
    assert {c["key"]["perception_sha"] for c in with_file} == {record["sha256"][:16]}
    assert all(c["perception_file"] == record for c in with_file)
    assert not {c["session_rel"] for c in plain} & {c["session_rel"] for c in with_file}  # never overwritten
    # an --out made with the defaults is not resumed with a file, nor the other way round
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        csv.writer(f).writerow(KEY_COLUMNS + ["total_reward"])
    with pytest.raises(UsageError, match="perceived with the default perception parameters"):
        perception_runs.check_store(tmp_path, record)
    perception_runs.check_store(tmp_path, None)
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        csv.writer(f).writerow(KEY_COLUMNS + ["perception_sha", "total_reward"])
    with pytest.raises(UsageError, match="perceived with a --perception file"):
        perception_runs.check_store(tmp_path, None)
    perception_runs.check_store(tmp_path, record)


@pytest.mark.slow
def test_a_drake_session_perceived_with_a_file_verifies_with_the_recorded_parameters(tmp_path, capsys):
    """dirty-behind-clean: the front cup, lifted first, is seen dirty at the default threshold, not
    at 2000 green pixels; `replay --verify` re-runs with the recorded parameters (not the file's
    content now), and without them the re-run differs."""
    from sessions.reader import read_session

    strict = tmp_path / "strict.json"
    strict.write_text('{"dirty_pixels": 2000}')
    session = tmp_path / "s.mcap"
    assert main(["run", "dirty-behind-clean", "--auto", "--steps", "2", "--perception", str(strict),
                 "--record", str(session), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps"][0]["observation"] == "S,C,-" and out["perception_file"]["params"] == {"dirty_pixels": 2000}
    strict.write_text('{"dirty_pixels": 40}')  # the recorded parameters re-run the session, not the file's content
    assert main(["replay", str(session), "--verify"]) == 0, capsys.readouterr()
    capsys.readouterr()
    import copy

    from sessions.recorder import Recorder

    s = read_session(str(session))
    meta = copy.deepcopy(s.meta)
    del meta["perception_file"]
    edited = tmp_path / "edited.mcap"
    rec = Recorder(str(edited), meta, force=True)
    for step in s.steps:
        rec.write_step(step)
    rec.close(s.summary)
    assert main(["replay", str(edited), "--verify"]) == 1
    assert "verify: FAILED" in capsys.readouterr().out
