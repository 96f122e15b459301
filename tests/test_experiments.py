"""The simulated-dynamics experiment (planning/experiments/simulated.py, `dishbot experiment simulated`).

The heuristics and tiny run counts keep the file fast; the experiment's outputs must not
depend on the executor, the number of workers or interruptions."""

import json
from argparse import Namespace

import pytest

from console.cli import main
from planning.experiments import simulated as E
from planning.experiments import simulated_spec as S
from planning.stats import paired_compare
from planning.errors import UsageError

SMALL = ["--configs", "eight-cups,worked-example", "--runs", "6", "--methods", "heuristic,heuristic-history",
         "--reward-scenarios", "--history-study", "--history-config", "eight-cups", "--history-runs", "60",
         "--seed", "7"]


def cli(*argv):
    return main(["experiment", "simulated", *argv])


def args(**kw):
    base = dict(configs="eight-cups", runs=4, horizons="2", width=3, particles=None, methods="heuristic",
                reward_scenarios=False, history_study=False, history_config="3", history_runs=10,
                pomcp_simulations=None, steps=10, seed=0, executor="local", scheduler=None, workers=1,
                out="unused", json=True)
    base.update(kw)
    return Namespace(**base)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    assert cli(*SMALL, "--workers", "1", "--out", str(out), "--json") == 0
    return out


def test_outputs_and_json(reference, capsys):
    text = (reference / "runs.csv").read_text().splitlines()
    assert text[0].split(",") == S.RUN_COLUMNS
    # main 2 configs x 2 heuristics x 6 + rewards 6 scenarios x 2 configs x 6 (heuristic only; the default
    # scenario's runs are the main study's) + history 2 x 60 (its first 6 runs are the main study's)
    n_main, n_rew, n_hist = 2 * 2 * 6, 5 * 2 * 6, 2 * (60 - 6)
    assert len(text) - 1 == n_main + n_rew + n_hist
    obj = json.loads((reference / "results.json").read_text())
    assert set(obj) >= {"results", "wall_s"}
    for r in obj["results"]:
        assert set(r) >= {"config", "method", "horizon", "runs", "mean", "ci_low", "ci_high"}
        assert r["ci_low"] <= r["mean"] <= r["ci_high"]
    hist = [r for r in obj["results"] if r["study"] == "history"]
    assert [r["runs"] for r in hist] == [60, 60]
    scen = {r["scenario"] for r in obj["results"] if r["study"] == "rewards"}
    assert len(scen) == 6 and "wash_clean=-5 lift=-0.25" in scen
    for name in ("results.md", "configs.png", "reward-scenarios.png", "history-study.png", "timings.csv"):
        assert (reference / name).stat().st_size > 0
    md = (reference / "results.md").read_text()
    assert "| eight-cups |" in md and "heuristic-history" in md


def test_common_random_numbers_and_scenarios_change_rewards(reference):
    import csv

    rows = list(csv.DictReader((reference / "runs.csv").open()))
    seeds = {}
    for r in rows:
        seeds.setdefault(r["run"], set()).add((r["env_seed"], r["planner_seed"]))
    assert all(len(s) == 1 for s in seeds.values())  # run r has the same seeds everywhere
    # a cheaper LIFT/failed grasp never lowers the heuristic's reward in the same run (same truth)
    by = {(r["config"], r["scenario"], r["method"], r["run"]): float(r["total_reward"]) for r in rows}
    a = [by[("eight-cups", "wash_clean=-10 lift=-0.25", "heuristic", str(i))] for i in range(6)]
    b = [by[("eight-cups", "wash_clean=-10 lift=-1", "heuristic", str(i))] for i in range(6)]
    assert all(x >= y for x, y in zip(a, b)) and sum(a) > sum(b)


def test_two_workers_same_csv(reference, tmp_path, capsys):
    assert cli(*SMALL, "--workers", "2", "--out", str(tmp_path), "--json") == 0
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    assert json.loads(capsys.readouterr().out)["results"] == json.loads((reference / "results.json").read_text())["results"]


def test_dask_local_cluster_same_csv(reference, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        assert cli(*SMALL, "--executor", "dask", "--scheduler", cluster.scheduler_address,
                   "--out", str(tmp_path), "--json") == 0
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()


def test_resume_after_interruption(reference, tmp_path, monkeypatch, capsys):
    calls = {"n": 0}
    real = E.run_chunk

    def flaky(chunk):
        calls["n"] += 1
        if calls["n"] > 3:
            raise KeyboardInterrupt
        return real(chunk)

    monkeypatch.setattr(E, "run_chunk", flaky)
    assert cli(*SMALL, "--workers", "1", "--out", str(tmp_path), "--json") == 130
    partial = (tmp_path / "runs.csv").read_text().splitlines()
    assert 1 < len(partial) < len((reference / "runs.csv").read_text().splitlines())
    # a crash in the middle of a row leaves half a line: resume drops it
    with open(tmp_path / "runs.csv", "a") as f:
        f.write("eight-cups,abc,half a ro")
    monkeypatch.setattr(E, "run_chunk", real)
    capsys.readouterr()
    assert cli(*SMALL, "--workers", "1", "--out", str(tmp_path), "--json") == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["reused"] == len(partial) - 1 and obj["ran"] == obj["tasks"] - obj["reused"]
    assert (tmp_path / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    # a finished experiment rerun does nothing
    assert cli(*SMALL, "--workers", "1", "--out", str(tmp_path), "--json") == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0


def test_changed_world_is_run_again(tmp_path, capsys):
    from planning.world import load_world, save_world
    from dataclasses import replace

    w = tmp_path / "w.json"
    save_world(load_world("eight-cups"), w)
    assert cli("--configs", str(w), "--runs", "3", "--methods", "heuristic", "--out", str(tmp_path / "o"),
               "--workers", "1", "--json") == 0
    world = load_world(w)
    save_world(replace(world, rewards=replace(world.rewards, wash_dirty=6.0)), w)
    capsys.readouterr()
    assert cli("--configs", str(w), "--runs", "3", "--methods", "heuristic", "--out", str(tmp_path / "o"),
               "--workers", "1", "--json") == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 3


def test_pomcp_fixed_simulations_recorded(tmp_path, capsys):
    assert cli("--configs", "worked-example", "--runs", "2", "--horizons", "2", "--methods", "pomcp",
               "--pomcp-simulations", "64", "--out", str(tmp_path), "--workers", "1", "--json") == 0
    import csv

    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert [r["simulations"] for r in rows] == ["64", "64"] and {r["horizon"] for r in rows} == {"2"}


@pytest.mark.parametrize("argv, message", [
    (["--methods", "heuristic,greedy"], "unknown method 'greedy'"),
    (["--horizons", "2,0"], "--horizons: 0 is below the minimum 1"),
    (["--horizons", "two"], "--horizons: expected comma-separated whole numbers"),
    (["--runs", "0"], "argument --runs: must be a whole number in 1..100000, got '0'"),
    (["--workers", "0"], "argument --workers: must be a whole number in 1..256, got '0'"),
    (["--executor", "dask"], "--executor dask needs --scheduler"),
    (["--executor", "dask", "--scheduler", "bogus::addr"], "--scheduler: invalid address 'bogus::addr'"),
    (["--scheduler", "tcp://127.0.0.1:8786"], "--scheduler is for --executor dask"),
    (["--configs", "no-such-world"], "no-such-world: no such file or built-in world"),
    (["--configs", "eight-cups,eight-cups"], "configuration 'eight-cups' given twice"),
])
def test_bad_arguments_exit_2(argv, message, tmp_path, capsys):
    base = ["--configs", "eight-cups", "--runs", "2", "--methods", "heuristic", "--out", str(tmp_path / "o")]
    assert cli(*base, *argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("dishbot experiment: error: ") and message in err and "Traceback" not in err
    assert not (tmp_path / "o" / "runs.csv").exists()


def test_unreadable_world_models(tmp_path, capsys):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"name": "x", "objects": [')
    assert cli("--configs", str(bad_json), "--out", str(tmp_path / "o")) == 2
    assert f"{bad_json}: line 1 column" in capsys.readouterr().err
    bad_field = tmp_path / "field.json"
    bad_field.write_text(json.dumps({"name": "x", "objects": [{"id": "a", "location": "sink"}]}))
    assert cli("--configs", str(bad_field), "--out", str(tmp_path / "o")) == 2
    err = capsys.readouterr().err
    assert str(bad_field) in err and "location" in err


def test_configs_all_names_the_missing_capture(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(S, "WORLDS_DIR", tmp_path)
    from planning.world import load_world, save_world

    for n in (1, 2):
        save_world(load_world("eight-cups"), tmp_path / f"sim-{n}.json")
    assert cli("--configs", "all", "--out", str(tmp_path / "o")) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'sim-3.json'}: no such file" in err and "sim-3, sim-4" in err and "sim-10" in err
    assert cli("--configs", "1,5", "--out", str(tmp_path / "o")) == 2
    assert "sim-5.json: no such file" in capsys.readouterr().err
    # the numbered configurations that exist load as sim-N
    spec = E.spec_from_args(args(configs="2,1", out=str(tmp_path / "o")))
    assert [c.label for c in spec.configs] == ["sim-2", "sim-1"]


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    spec = E.spec_from_args(args(executor="dask", scheduler="tcp://127.0.0.1:9", out=str(tmp_path / "o")))
    from dataclasses import replace

    spec.executor = replace(spec.executor, connect_timeout_s=0.5)
    with pytest.raises(UsageError, match=r"--scheduler tcp://127.0.0.1:9: cannot connect to a Dask scheduler"):
        E.run_spec(spec, progress=False)


def test_foreign_csv_in_out_dir_is_refused(tmp_path, capsys):
    (tmp_path / "runs.csv").write_text("a,b\n1,2\n")
    assert cli("--configs", "eight-cups", "--runs", "1", "--methods", "heuristic", "--out", str(tmp_path)) == 2
    assert "runs.csv: header: not this program's experiment CSV" in capsys.readouterr().err


def test_pomcp_calibrated_to_pomdp_time_and_reused(tmp_path, capsys):
    argv = ["--configs", "worked-example", "--runs", "2", "--horizons", "1", "--methods", "pomdp,pomcp,pomcp-heuristic",
            "--particles", "50", "--out", str(tmp_path), "--workers", "1", "--json"]
    assert cli(*argv) == 0
    first = json.loads(capsys.readouterr().out)
    cal = json.loads((tmp_path / "calibration.json").read_text())["T=1"]
    assert cal["pomdp_step_source"].startswith("median over the experiment's pomdp runs")
    assert cal["pomdp_step_s"] > 0 and cal["simulations"] >= 1
    assert first["pomcp_simulations"]["pomcp"] == {"1": cal["simulations"]}
    # the heuristic-rollout POMCP is calibrated on its own (its simulations cost differently)
    cal_h = json.loads((tmp_path / "calibration.json").read_text())["pomcp-heuristic T=1"]
    assert first["pomcp_simulations"]["pomcp-heuristic"] == {"1": cal_h["simulations"]}
    assert cal_h["pomdp_step_s"] == cal["pomdp_step_s"]
    import csv

    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert {r["simulations"] for r in rows if r["method"] == "pomcp"} == {str(cal["simulations"])}
    assert {r["simulations"] for r in rows if r["method"] == "pomcp-heuristic"} == {str(cal_h["simulations"])}
    before = (tmp_path / "runs.csv").read_bytes()
    assert cli(*argv) == 0  # the rerun reuses the calibration, so the POMCP rows' keys match
    assert json.loads(capsys.readouterr().out)["ran"] == 0
    assert (tmp_path / "runs.csv").read_bytes() == before


def test_pomcp_without_pomdp_runs_calibrates_on_one_episode(tmp_path, capsys):
    assert cli("--configs", "worked-example", "--runs", "1", "--horizons", "1", "--methods", "pomcp",
               "--particles", "50", "--out", str(tmp_path), "--workers", "1", "--json") == 0
    cal = json.loads((tmp_path / "calibration.json").read_text())["T=1"]
    assert cal["pomdp_step_source"] == "median over one calibration episode on worked-example"


def test_compare_and_claim_verdicts():
    same = {("c", "s", r): float(r % 3) for r in range(40)}
    c = paired_compare(same, same, seed=0)
    assert c["overlap"] and c["diff"] == (0.0, 0.0, 0.0) and c["runs"] == 40
    better = {k: v + 2.0 for k, v in same.items()}
    c = paired_compare(better, same, seed=0)
    assert not c["overlap"] and c["diff"][1] == pytest.approx(2.0)
    # only the runs both sides have are compared
    assert paired_compare(better, dict(list(same.items())[:10]), seed=0)["runs"] == 10


def test_claims_section_in_results(reference):
    md = (reference / "results.md").read_text()
    assert "## The paper's claims" in md
    obj = json.loads((reference / "results.json").read_text())
    names = [c["claim"] for c in obj["claims"]]
    assert any(n.startswith("The history heuristic not significantly above") for n in names)
    assert any("over 60 runs on eight-cups" in n for n in names)
    for c in obj["claims"]:
        assert c["verdict"].split(" ")[0].rstrip(":") in {"holds", "partly", "does"}


def test_behaviour_table_counts_the_runs(reference):
    import csv

    obj = json.loads((reference / "results.json").read_text())
    items = {e["variant"]: e for e in obj["behaviour"]}
    assert set(items) == {"heuristic", "heuristic-history"}
    main_cfgs = {"eight-cups", "worked-example"}
    rows = [r for r in csv.DictReader((reference / "runs.csv").open())
            if r["method"] == "heuristic" and r["scenario"] == "wash_clean=-10 lift=-0.5"
            and r["config"] in main_cfgs and int(r["run"]) < 6]
    e = items["heuristic"]
    assert e["runs"] == len(rows) == 12
    assert e["lift_per_run"] == 0  # the heuristics never lift
    assert e["wash_per_run"] == sum(a.startswith("WASH:") for r in rows for a in r["actions"].split()) / 12
    assert e["dirty_left_per_run"] == sum(len(r["dirty_on_table"].split()) for r in rows) / 12
    assert 0 <= e["clean_washed_share"] <= 1 and 0 <= e["finished_share"] <= 1
    assert "## What the runs did" in (reference / "results.md").read_text()


def test_committed_results_reproduce():
    """Rows of docs/experiments-simulated/runs.csv run again give the same numbers (the seeds
    and the simulated dynamics; a sample of heuristic rows across configurations and reward
    scenarios - the planner rows take seconds each and were checked by hand: see the docs)."""
    import csv
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "experiments-simulated" / "runs.csv"
    rows = [r for r in csv.DictReader(path.open()) if r["method"] in S.HEURISTICS]
    sample = rows[:: max(1, len(rows) // 40)][:40]
    assert len({r["config"] for r in sample}) >= 5 and len({r["scenario"] for r in sample}) >= 3
    assert E.rerun_rows(sample) == [], ("the committed simulated results no longer reproduce with this code: "
                                        "rerun the command in docs/experiments-simulated.md")


def test_cluster_bootstrap_resamples_whole_clusters():
    import numpy as np

    from planning.stats import bootstrap_ci, cluster_bootstrap_ci

    x = np.random.default_rng(1).normal(size=40)
    # one value per cluster: the plain bootstrap, draw for draw
    assert cluster_bootstrap_ci(x, np.arange(40), seed=3) == bootstrap_ci(x, seed=3)
    # ten configurations sharing each run's random numbers: the same 40 values repeated
    # 10 times are 40 draws, not 400, so the interval is that of the 40 (not sqrt(10) narrower)
    rep, runs = np.tile(x, 10), np.tile(np.arange(40), 10)
    m, lo, hi = cluster_bootstrap_ci(rep, runs, seed=3)
    m1, lo1, hi1 = bootstrap_ci(x, seed=3)
    naive = bootstrap_ci(rep, seed=3)
    assert m == pytest.approx(m1)
    assert hi - lo == pytest.approx(hi1 - lo1, rel=0.15)
    assert naive[2] - naive[1] < 0.5 * (hi - lo)
