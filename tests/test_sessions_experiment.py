"""`dishbot experiment robot`'s machinery: jobs, seeds, analysis, table and plot (no Drake here)."""

from __future__ import annotations

from pathlib import Path

import pytest
from scipy.stats import mannwhitneyu

from console.cli import main
from sessions.experiment_robot import (
    analyse,
    box_plot,
    make_jobs,
    parse_scenes,
    run_job,
    run_seed,
    table_markdown,
)
from sessions.reader import read_session
from planning.errors import UsageError


def test_jobs_pair_methods_on_the_same_seed(tmp_path):
    jobs = make_jobs([1, 3], 2, tmp_path, seed=5)
    assert len(jobs) == 2 * 2 * 2
    by_run = {}
    for j in jobs:
        by_run.setdefault((j.scene, j.run), []).append(j)
    for (scene, run), pair in by_run.items():
        assert {j.method for j in pair} == {"simple", "pomdp"}
        assert len({j.seed for j in pair}) == 1 and pair[0].seed == run_seed(5, scene, run)
        assert all(j.source == f"robot-{scene}" for j in pair)
    pomdp = next(j for j in jobs if j.method == "pomdp")
    assert pomdp.planner == "pomdp" and pomdp.params.get("horizon") == 3
    simple = next(j for j in jobs if j.method == "simple")
    assert simple.planner == "heuristic" and simple.params == {}
    assert len({j.session for j in jobs}) == len(jobs)
    assert len({j.seed for j in jobs}) == 4  # distinct per (scene, run)


def test_run_job_records_a_session(tmp_path):
    job = make_jobs([1], 1, tmp_path, env="simulated", source="eight-cups")[0]
    (tmp_path / "sessions").mkdir()
    result = run_job(job)
    session = read_session(result["session"])
    assert result["total_reward"] == pytest.approx(session.summary["total_reward"])
    assert result["steps"] == len(session.steps) == len(result["plan_s_per_step"])
    assert session.meta["seed"] == job.seed


def _fake_results():
    rewards = {(1, "simple"): [-9, -10, -8], (1, "pomdp"): [11, 12, 10],
               (2, "simple"): [-15, -15, -14], (2, "pomdp"): [-4, -5, -3]}
    return [{"scene": s, "run": i + 1, "method": m, "total_reward": float(r),
             "plan_s_per_step": [0.002] * 3 if m == "simple" else [2.0, 3.0]}
            for (s, m), rs in rewards.items() for i, r in enumerate(rs)]


def test_analysis_table_and_plot(tmp_path):
    results = _fake_results()
    a = analyse(results, [1, 2])
    assert [row["scene"] for row in a["table"]] == [1, 2]
    assert a["table"][0]["simple_mean"] == pytest.approx(-9.0)
    assert a["table"][1]["pomdp_mean"] == pytest.approx(-4.0)
    ref = mannwhitneyu([11, 12, 10, -4, -5, -3], [-9, -10, -8, -15, -15, -14], alternative="two-sided")
    assert a["mann_whitney"]["p_value"] == pytest.approx(ref.pvalue)
    assert a["plan_time_per_step"]["pomdp"]["mean_s"] == pytest.approx(2.5)
    text = table_markdown(a)
    assert "| #1 | -9.0 | 11.0 | -9.1 | 11.6 |" in text and "p = " in text
    png = tmp_path / "box.png"
    box_plot(results, [1, 2], png, "test")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scene_list_errors(capsys):
    assert parse_scenes("1,2,4") == [1, 2, 4]
    for bad in ("", "1,x", "0", "1,1"):
        with pytest.raises(UsageError):
            parse_scenes(bad)
    assert main(["experiment", "robot", "--scenes", "a,b"]) == 2
    assert "--scenes" in capsys.readouterr().err


def test_experiment_needs_a_subcommand(capsys):
    assert main(["experiment"]) == 2
    assert "dishbot experiment: error:" in capsys.readouterr().err


def test_a_failed_run_is_reported_not_counted(tmp_path):
    results = _fake_results()
    results.append({"scene": 1, "run": 4, "method": "pomdp", "total_reward": None,
                    "plan_s_per_step": [], "session": "x.mcap", "error": "WorldModelError: boom"})
    a = analyse(results, [1, 2])
    assert a["table"][0]["pomdp_runs"] == 3 and a["table"][0]["pomdp_mean"] == pytest.approx(11.0)
    assert a["failed_runs"][0]["error"] == "WorldModelError: boom"
    assert "1 runs stopped with an error" in table_markdown(a)
    box_plot(results, [1, 2], tmp_path / "b.png", "t")


def test_run_job_catches_an_episode_error(tmp_path):
    job = make_jobs([1], 1, tmp_path, env="simulated", source="no-such-world")[0]
    (tmp_path / "sessions").mkdir()  # as run_experiment makes it
    result = run_job(job)
    assert result["total_reward"] is None and "no-such-world" in result["error"]


def test_table_of_an_experiment_without_results():
    from sessions.records import to_jsonable

    a = to_jsonable(analyse([{"scene": 1, "run": 1, "method": "pomdp", "total_reward": None,
                              "plan_s_per_step": [], "session": "x", "error": "E: x"}], [1]))
    text = table_markdown(a)
    assert "| #1 | - | - | -9.1 | 11.6 |" in text and "1 runs stopped" in text
