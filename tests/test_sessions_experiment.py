"""`dishbot experiment robot`'s machinery: tasks, seeds, the store and resume, --params, the
analysis, table and plot. Episodes run in the simulated dynamics here (env="simulated"), so
no Drake world is built; the Drake episode is the same task function with env="drake"."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from console.cli import main
from planning.errors import UsageError
from planning.experiments.robot import analyse, box_plot, markdown
from sessions.experiment_robot import (
    KEY_COLUMNS, RobotSpec, Theta, make_chunks, parse_scenes, parse_thetas, run_seed, run_spec, run_task,
)
from sessions.reader import read_session


def sim_spec(out: Path, **kw) -> RobotSpec:
    base = dict(scenes=[1, 3], out=out, runs=2, seed=5, env="simulated", source="eight-cups", horizon=1)
    base.update(kw)
    return RobotSpec(**base)


def test_tasks_pair_methods_on_the_same_seed(tmp_path):
    spec = sim_spec(tmp_path)
    chunks = make_chunks(spec)
    assert len(chunks) == 2 * 2 * 2
    by_run = {}
    for c in chunks:
        by_run.setdefault((c["key"]["scene"], c["key"]["run"]), []).append(c)
    for (scene, run), pair in by_run.items():
        assert {c["key"]["method"] for c in pair} == {"simple", "pomdp"}
        assert {c["key"]["seed"] for c in pair} == {"5"}
    pomdp = next(c for c in chunks if c["key"]["method"] == "pomdp")
    assert pomdp["key"]["planner"] == "pomdp" and json.loads(pomdp["key"]["planner_params"]) == {"horizon": 1}
    simple = next(c for c in chunks if c["key"]["method"] == "simple")
    assert simple["key"]["planner"] == "heuristic" and json.loads(simple["key"]["planner_params"]) == {}
    assert len({c["session"] for c in chunks}) == len(chunks)
    seeds = {run_seed(5, int(s), int(r) - 1) for s, r in by_run}
    assert len(seeds) == 4  # distinct per (scene, run)
    # run-major: the first chunks cover every scene before the second run starts
    assert [c["key"]["run"] for c in chunks[:4]] == ["1"] * 4


def test_run_task_records_a_session(tmp_path):
    chunk = make_chunks(sim_spec(tmp_path, scenes=[1], runs=1))[0]
    row = run_task(chunk)[0]
    assert not row["error"]
    assert not Path(row["session"]).is_absolute()  # relative to the experiment's folder
    session = read_session(tmp_path / row["session"])
    assert float(row["total_reward"]) == pytest.approx(session.summary["total_reward"])
    assert int(row["n_steps"]) == len(session.steps) == len(row["plan_s_per_step"].split())
    assert session.meta["seed"] == int(row["run_seed"]) == run_seed(5, 1, 0)
    # the same task gives the same row (the timing columns aside)
    again = run_task(chunk)[0]
    assert {k: again[k] for k in KEY_COLUMNS + ["total_reward", "actions"]} == \
           {k: row[k] for k in KEY_COLUMNS + ["total_reward", "actions"]}


def test_resume_and_retry(tmp_path):
    spec = sim_spec(tmp_path, scenes=[1], runs=3)
    first = run_spec(spec, lines=False)
    assert first["ran"] == 6 and first["reused"] == 0
    runs_csv = (tmp_path / "runs.csv").read_text()
    # drop two rows (an interrupted run) and mark one as failed: a rerun does exactly those three
    rows = list(csv.DictReader(open(tmp_path / "runs.csv")))
    rows[1]["error"] = "RuntimeError: boom"
    with open(tmp_path / "runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows[:-2])
        f.write("1,eight-cups,half a ro")  # and a row cut short by a crash
    again = run_spec(spec, lines=False)
    assert again["ran"] == 3 and again["reused"] == 3
    assert (tmp_path / "runs.csv").read_text() == runs_csv
    assert run_spec(spec, lines=False)["ran"] == 0
    for name in ("results.json", "table.md", "boxplot.png", "timings.csv", "progress.log"):
        assert (tmp_path / name).stat().st_size > 0
    obj = json.loads((tmp_path / "results.json").read_text())
    assert obj["runs"][0]["rerun"].startswith("dishbot run eight-cups --auto --planner ")
    # no path of the machine that ran it: everything relative to the results' folder
    assert str(tmp_path) not in json.dumps(obj)


def test_params_file_is_used_and_recorded(tmp_path):
    params = tmp_path / "calib.json"
    params.write_text(json.dumps({"theta_grasp": [-3.0, -0.2], "trials": {"grasp": 5}}))
    thetas = parse_thetas(["paper", str(params)])
    assert [t.label for t in thetas] == ["paper", "calib"] and thetas[0].params_file is None
    spec = sim_spec(tmp_path / "o", scenes=[1], runs=1, thetas=thetas)
    chunks = make_chunks(spec)
    assert {c["key"]["theta"] for c in chunks} == {"paper", "calib"}
    calib = next(c for c in chunks if c["key"]["theta"] == "calib" and c["key"]["method"] == "pomdp")
    row = run_task(calib)[0]
    meta = read_session(tmp_path / "o" / row["session"]).meta
    assert meta["params_file"]["sha256"] == thetas[1].params_file["sha256"] and len(meta["params_file"]["sha256"]) == 64
    assert meta["initial_world"]["params"]["theta_grasp"] == [-3.0, -0.2]
    assert row["params_sha"] == thetas[1].sha
    obj = run_spec(spec, lines=False)
    assert set(obj["thetas"]) == {"paper", "calib"} and obj["theta_comparison"]
    assert any("--params" in r["rerun"] for r in obj["runs"] if r["theta"] == "calib")
    with pytest.raises(UsageError):
        parse_thetas(["paper", "paper"])


def _fake_rows():
    rewards = {(1, "simple"): [-9, -10, -8], (1, "pomdp"): [11, 12, 10],
               (2, "simple"): [-15, -15, -14], (2, "pomdp"): [-4, -5, -3]}
    return [{"scene": str(s), "run": str(i + 1), "theta": "paper", "method": m, "total_reward": repr(float(r)),
             "error": "", "session": "x.mcap"}
            for (s, m), rs in rewards.items() for i, r in enumerate(rs)]


def _fake_timings():
    return [{"method": "simple", "plan_s_per_step": "0.002 0.002"}, {"method": "pomdp", "plan_s_per_step": "2.0 3.0"}]


def test_analysis_table_and_plot(tmp_path):
    from scipy.stats import mannwhitneyu    # here, not at the top: scipy.stats costs every worker ~1.5 s to collect

    rows = _fake_rows()
    a = analyse(rows, [1, 2], ["paper"], timings=_fake_timings())
    t = a["thetas"]["paper"]
    assert [row["scene"] for row in t["table"]] == [1, 2]
    assert t["table"][0]["simple"]["mean"] == pytest.approx(-9.0)
    assert t["table"][1]["pomdp"]["mean"] == pytest.approx(-4.0)
    assert t["table"][0]["diff"]["mean"] == pytest.approx(20.0)  # paired by run
    lo, hi = t["table"][0]["pomdp"]["ci_low"], t["table"][0]["pomdp"]["ci_high"]
    assert 10 <= lo <= 11 <= hi <= 12
    ref = mannwhitneyu([11, 12, 10, -4, -5, -3], [-9, -10, -8, -15, -15, -14], alternative="two-sided")
    assert t["overall"]["mann_whitney"]["p_value"] == pytest.approx(ref.pvalue)
    assert t["table"][0]["mann_whitney"]["p_value"] == pytest.approx(
        mannwhitneyu([11, 12, 10], [-9, -10, -8], alternative="two-sided").pvalue)
    # paired: the six differences 20 22 18 11 10 11 are all positive
    from scipy.stats import wilcoxon

    w = t["overall"]["wilcoxon"]
    assert (w["pairs"], w["nonzero"], w["positive"]) == (6, 6, 6)
    assert w["p_value"] == pytest.approx(wilcoxon([20, 22, 18, 11, 10, 11], method="approx").pvalue)
    assert a["plan_time_per_step"]["pomdp"]["mean_s"] == pytest.approx(2.5)
    text = markdown(a, {"scenes": [1, 2], "runs": 3, "steps": 10, "simple": "heuristic", "horizon": 3, "seed": 0})
    assert "| #1 | -9.0 [" in text and "| -9.1 | 11.6 |" in text and "p = 0.00059" in text
    png = tmp_path / "box.png"
    box_plot(rows, [1, 2], ["paper"], png, "test")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scene_list_errors(capsys):
    assert parse_scenes("1,2,4") == [1, 2, 4]
    for bad in ("", "1,x", "0", "1,1"):
        with pytest.raises(UsageError):
            parse_scenes(bad)
    assert main(["experiment", "robot", "--scenes", "a,b"]) == 2
    assert "--scenes" in capsys.readouterr().err


def test_bad_params_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"theta_dirty": [-1.0, "high"]}))
    assert main(["experiment", "robot", "--scenes", "1", "--params", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"dishbot experiment: error: {bad}: theta_dirty[1]: expected a number, got 'high'"


def test_experiment_needs_a_subcommand(capsys):
    assert main(["experiment"]) == 2
    assert "dishbot experiment: error:" in capsys.readouterr().err


def test_a_failed_run_is_reported_not_counted(tmp_path):
    rows = _fake_rows()
    rows.append({"scene": "1", "run": "4", "theta": "paper", "method": "pomdp", "total_reward": "",
                 "session": "x.mcap", "error": "WorldModelError: boom"})
    a = analyse(rows, [1, 2], ["paper"])
    assert a["thetas"]["paper"]["table"][0]["pomdp"]["runs"] == 3
    assert a["thetas"]["paper"]["table"][0]["pomdp"]["mean"] == pytest.approx(11.0)
    assert a["failed_runs"][0]["error"] == "WorldModelError: boom"
    text = markdown(a, {"scenes": [1, 2], "runs": 4, "steps": 10, "simple": "heuristic", "horizon": 3, "seed": 0})
    assert "1 runs stopped with an error" in text
    box_plot(rows, [1, 2], ["paper"], tmp_path / "b.png", "t")


def test_run_task_catches_an_episode_error(tmp_path):
    chunk = make_chunks(sim_spec(tmp_path, scenes=[1], runs=1))[0]
    chunk["key"]["source"] = "no-such-world"
    row = run_task(chunk)[0]
    assert row["total_reward"] == "" and "no-such-world" in row["error"]


def test_table_of_an_experiment_without_results():
    from sessions.records import to_jsonable

    a = to_jsonable(analyse([{"scene": "1", "run": "1", "theta": "paper", "method": "pomdp", "total_reward": "",
                              "session": "x", "error": "E: x"}], [1], ["paper"]))
    text = markdown(a, {"scenes": [1], "runs": 1, "steps": 10, "simple": "heuristic", "horizon": 3, "seed": 0})
    assert "| #1 | - | - | - | - | - | 0 / 0 | -9.1 | 11.6 |" in text and "1 runs stopped" in text


def test_wilcoxon_of_paired_runs():
    from scipy.stats import wilcoxon

    from planning.stats import wilcoxon_paired

    a = {1: 5.0, 2: 3.0, 3: 0.0, 4: 9.0, 5: 1.0}
    b = {1: 1.0, 2: 4.0, 3: 0.0, 4: 2.0, 5: -1.0, 6: 7.0}  # key 6 is unpaired, key 3 a tie
    w = wilcoxon_paired(a, b)
    assert (w["pairs"], w["nonzero"], w["positive"]) == (5, 4, 3)
    assert w["p_value"] == pytest.approx(wilcoxon([4.0, -1.0, 7.0, 2.0], method="exact").pvalue)
    same = wilcoxon_paired({1: 2.0, 2: 3.0}, {1: 2.0, 2: 3.0})
    assert same["p_value"] == 1.0 and same["nonzero"] == 0
    assert wilcoxon_paired({}, {1: 1.0})["pairs"] == 0
