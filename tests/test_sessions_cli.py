"""`dishbot run --env simulated`, `dishbot replay --headless/--verify` and their errors."""

from __future__ import annotations

import json

import pytest

from console.cli import main
from sessions.reader import read_session
from sessions.recorder import Recorder


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def recorded(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    code, out, err = run_cli(capsys, "run", "eight-cups", "--auto", "--env", "simulated",
                             "--planner", "heuristic-history", "--seed", "3",
                             "--record", str(path))
    assert code == 0, err
    return path, out


def test_run_prints_a_line_per_step_and_a_summary(recorded):
    path, out = recorded
    session = read_session(str(path))
    lines = out.splitlines()
    step_lines = [line for line in lines if line.startswith("step ")]
    assert len(step_lines) == len(session.steps) >= 1
    for line, rec in zip(step_lines, session.steps):
        assert str(rec.action) in line and f"{rec.reward + 0.0:+6.2f}" in line
    assert any(line.startswith("total reward") for line in lines)
    assert "dirty on table" in out


def test_run_json(capsys):
    code, out, err = run_cli(capsys, "run", "eight-cups", "--auto", "--env", "simulated",
                             "--planner", "heuristic", "--seed", "5", "--steps", "6", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert {"total_reward", "steps", "final"} <= set(data)
    assert 1 <= len(data["steps"]) <= 6
    for s in data["steps"]:
        assert {"action", "target", "grasp", "observation", "reward"} <= set(s)
        assert s["action"] in ("LIFT", "WASH", "FINISH")
    assert {"in_dishwasher", "dirty_on_table"} <= set(data["final"])
    assert data["total_reward"] == pytest.approx(sum(s["reward"] for s in data["steps"]))


def test_replay_headless_prints_the_session(recorded, capsys):
    path, run_out = recorded
    code, out, err = run_cli(capsys, "replay", str(path), "--headless")
    assert code == 0, err
    run_steps = [line for line in run_out.splitlines() if line.startswith("step ")]
    replay_steps = [line for line in out.splitlines() if line.startswith("step ")]
    assert replay_steps == run_steps
    assert "heuristic-history" in out and "seed 3" in out


def test_verify_passes_on_a_recording(recorded, capsys):
    path, _ = recorded
    code, out, err = run_cli(capsys, "replay", str(path), "--verify")
    assert code == 0, out + err
    assert "verify: OK" in out


def test_verify_names_the_first_differing_step(recorded, tmp_path, capsys):
    path, _ = recorded
    session = read_session(str(path))
    assert len(session.steps) >= 3
    tampered = tmp_path / "tampered.mcap"
    rec = Recorder(str(tampered), {k: v for k, v in session.meta.items()
                                   if k not in ("format", "version")})
    for r in session.steps:
        if r.index == 2:
            r.reward += 1.0
        rec.write_step(r)
    rec.close(session.summary)
    code, out, err = run_cli(capsys, "replay", str(tampered), "--verify", "--json")
    assert code == 1
    result = json.loads(out)["verify"]
    assert result["ok"] is False
    assert result["difference"]["step"] == 3 and result["difference"]["field"] == "reward"
    code, out, err = run_cli(capsys, "replay", str(tampered), "--verify")
    assert code == 1 and "step 3 differs in reward" in out

    # a different seed in the metadata: the re-run differs at once (or at the first step)
    reseeded = tmp_path / "reseeded.mcap"
    meta = {k: v for k, v in session.meta.items() if k not in ("format", "version")}
    meta["planner"] = {"name": "heuristic", "params": {}}
    rec = Recorder(str(reseeded), meta)
    for r in session.steps:
        rec.write_step(r)
    rec.close(session.summary)
    code, out, err = run_cli(capsys, "replay", str(reseeded), "--verify")
    assert code == 1 and "FAILED" in out


def test_verify_of_a_cut_file_checks_its_prefix(recorded, tmp_path, capsys):
    path, _ = recorded
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    n = len(read_session(str(cut)).steps)
    code, out, err = run_cli(capsys, "replay", str(cut), "--verify", "--headless")
    assert code == 0, out + err
    assert "warning" in err and f"verify: OK, {n} steps" in out


def test_verify_of_a_file_cut_before_its_first_step_verifies_nothing(recorded, tmp_path, capsys):
    """Not "OK, 0 steps": nothing was re-run, so nothing was verified (exit 1, one line)."""
    from sessions.mcap_walk import walk

    path, _ = recorded
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: walk(data).messages()[0].end + 20])   # the /meta, then a few bytes
    assert read_session(str(cut)).steps == []
    code, out, err = run_cli(capsys, "replay", str(cut), "--verify")
    assert code == 1, out + err
    assert out.strip().splitlines() == ["verify: NOT VERIFIED: nothing was verified: the file holds no "
                                        "complete step (it was cut before its first step ended)"]
    code, out, err = run_cli(capsys, "replay", str(cut), "--verify", "--json")
    assert code == 1 and json.loads(out)["verify"]["ok"] is False


def test_verify_of_a_damaged_file_re_runs_up_to_the_lost_step_and_says_so(recorded, tmp_path, capsys):
    path, _ = recorded
    data = bytearray(path.read_bytes())
    at = data.index(b'"index":2,')
    data[at + 3] ^= 0x01          # step 3's chunk
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    session = read_session(str(bad))
    assert session.lost_steps == [2] and len(session.steps) >= 3
    code, out, err = run_cli(capsys, "replay", str(bad), "--verify")
    assert code == 1
    last = session.steps[-1].index + 1
    assert out.strip().splitlines() == [
        f"verify: NOT VERIFIED: 2 steps re-ran identically; then step 3 is lost (the file is damaged), "
        f"so steps 4{'' if last == 4 else f'-{last}'} cannot be re-run"]
    assert "lost step 3;" in err


def test_bad_input_gives_one_line_and_status_2(tmp_path, capsys):
    code, out, err = run_cli(capsys, "run", "no-such-world", "--auto", "--env", "simulated",
                             "--planner", "heuristic")
    assert code == 2 and err.count("\n") == 1 and "no-such-world" in err
    code, out, err = run_cli(capsys, "run", "eight-cups", "--env", "simulated", "--planner", "heuristic",
                             "--steps", "1")
    assert code == 0, err  # --auto is optional: headless is the only mode of `run`
    code, out, err = run_cli(capsys, "run", "eight-cups", "--auto", "--env", "simulated",
                             "--planner", "oracle")
    assert code == 2 and "oracle" in err
    code, out, err = run_cli(capsys, "run", "eight-cups", "--auto", "--env", "simulated",
                             "--planner", "heuristic", "--steps", "0")
    assert code == 2 and "--steps" in err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    code, out, err = run_cli(capsys, "replay", str(junk), "--headless")
    assert code == 2 and err.count("\n") == 1 and "junk.mcap" in err


def test_first_difference_names_the_path():
    from sessions.verify import first_difference

    a = {"objects": [{"id": "a", "centroid": [0.1, 0.2]}], "step": 1, "flag": True}
    assert first_difference(a, json.loads(json.dumps(a))) is None
    b = json.loads(json.dumps(a))
    b["objects"][0]["centroid"][1] = 0.2 + 1e-12  # below the tolerance
    assert first_difference(a, b) is None
    b["objects"][0]["centroid"][1] = 0.21
    assert first_difference(a, b) == ("objects[0].centroid[1]", 0.2, 0.21)
    assert first_difference({"x": [1, 2]}, {"x": [1]}) == ("x (length)", 2, 1)
    assert first_difference({"g": True}, {"g": 1})[0] == "g"  # a bool is not a number
    assert first_difference({"o": None}, {"o": "S,D,C"}) == ("o", None, "S,D,C")
