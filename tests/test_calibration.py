"""Calibration: the fit (known theta recovered from synthetic Bernoulli trials), the params
file, the report, the scene generator, the grasp label, and `dishbot calibrate` end to end
with resume (Drake, marked slow)."""

from __future__ import annotations

import csv
import json
from types import SimpleNamespace

import numpy as np
import pytest

from planning.experiments import calibration as cal
from planning.stats import bootstrap_fit, fit_link, link_probability
from planning.world import ModelParams, read_params


def synthetic(theta, n, seed):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.0, 1.0, n)
    return r, (rng.random(n) < link_probability(theta, r)).astype(float)


@pytest.mark.parametrize("theta", [ModelParams().theta_grasp, ModelParams().theta_clean, (-2.0, -0.3)])
def test_fit_recovers_known_theta_within_its_intervals(theta):
    r, y = synthetic(theta, 400, seed=3)
    f = bootstrap_fit(r, y, seed=0, n_boot=200)
    for j in range(2):
        lo, hi = f["ci"][j]
        assert lo <= theta[j] <= hi, (j, f["theta"], f["ci"])
        assert hi - lo < 1.5  # informative, not a trivially wide interval
    assert f["converged"] and len(f["boot"]) == 200
    # a clearly different curve is outside the interval of the slope
    assert not (f["ci"][0][0] <= theta[0] + 1.5 <= f["ci"][0][1])


def test_fit_is_deterministic_and_handles_all_successes():
    r, y = synthetic((-0.9, -0.1), 100, seed=1)
    assert bootstrap_fit(r, y, seed=4, n_boot=30)["ci"] == bootstrap_fit(r, y, seed=4, n_boot=30)["ci"]
    f = fit_link(np.linspace(0, 1, 20), np.ones(20))
    assert f["theta"] == pytest.approx([0.0, 0.0], abs=1e-6)  # p = 1 everywhere, no invented slope
    assert fit_link([], [])["n"] == 0


def _rows(family, theta, n, seed):
    r, y = synthetic(theta, n, seed)
    return [{"family": family, "trial": str(i), "ratio": repr(float(a)), "label": str(int(b)), "excluded": ""}
            for i, (a, b) in enumerate(zip(r, y))] + [
        {"family": family, "trial": str(n), "ratio": "", "label": "", "excluded": "target not perceived"}]


def test_report_params_and_figures_from_rows(tmp_path):
    rows = _rows("grasp", (-1.2, -0.1), 150, 1) + _rows("dirty", (-0.9, -0.05), 150, 2)
    settings = {"trials": 151, "seed": 0, "noise": "none", "generator": "test", "bootstrap": 50}
    obj = cal.write(rows, tmp_path, ["grasp", "dirty"], settings, {"command": "test"})
    params, record = read_params(tmp_path / "params.json")  # the file is a valid --params file
    assert list(params.theta_grasp) == pytest.approx(obj["calibration"]["grasp"]["theta"], abs=1e-4)
    assert params.theta_clean == ModelParams().theta_clean  # not calibrated: the paper's
    data = json.loads((tmp_path / "params.json").read_text())
    assert data["trials"]["grasp"] == {"trials": 151, "used": 150, "successes": obj["calibration"]["grasp"]["successes"],
                                       "excluded": {"target not perceived": 1}}
    assert len(data["intervals"]["theta_dirty"]) == 2 and data["provenance"]["command"] == "test"
    md = (tmp_path / "report.md").read_text()
    assert "![grasp](grasp.png)" in md and "| 0 |" not in md.split("## grasp")[0]
    assert "Wilson 95%" in md and "likelihood ratio" in md
    for fam in ("grasp", "dirty"):
        assert (tmp_path / f"{fam}.png").read_bytes()[:4] == b"\x89PNG"
        assert sum(b["n"] for b in obj["calibration"][fam]["bins"]) == 150
    json.loads((tmp_path / "results.json").read_text())  # strict JSON


def test_scene_generator_is_deterministic_and_sweeps_occlusion():
    pytest.importorskip("pydrake")
    from sessions.calibrate import TARGET, scene_yaml

    counts = []
    for trial in range(20):
        text, objects = scene_yaml(7, "dirty", trial, "kinect")
        assert scene_yaml(7, "dirty", trial, "kinect")[0] == text
        assert objects[0]["name"] == TARGET and objects[0]["dirty"] is True
        counts.append(len(objects) - 1)
    assert counts[:10].count(0) == 1 and max(counts) == 2  # level 0 in plain view, then 1 or 2 occluders
    assert scene_yaml(8, "dirty", 3, "kinect")[0] != scene_yaml(7, "dirty", 3, "kinect")[0]
    assert scene_yaml(7, "clean", 0, "kinect")[1][0]["dirty"] is False


def test_grasp_label_comes_from_the_hand_outcome():
    from sessions.calibrate import grasp_held

    def result(**outcome):
        return SimpleNamespace(info={"outcome": outcome})

    assert grasp_held(result(held=True, hand_target="target"))
    assert not grasp_held(result(held=False, hand_target="target"))
    assert not grasp_held(result(held=True, hand_target="occluder1"))  # picked up a neighbour


def test_bad_arguments_exit_2(tmp_path, capsys):
    from console.cli import main

    for argv, msg in ((["--trials", "0"], "--trials must be at least 1"),
                      (["--families", "grasp,sweep"], "unknown family 'sweep'"),
                      (["--executor", "dask"], "--executor dask needs --scheduler")):
        assert main(["calibrate", *argv, "--out", str(tmp_path)]) == 2
        assert msg in capsys.readouterr().err


@pytest.mark.slow
def test_calibrate_runs_and_resumes(tmp_path, capsys):
    from console.cli import main

    argv = ["calibrate", "--families", "dirty,clean", "--trials", "2", "--workers", "1", "--bootstrap", "20",
            "--noise", "none", "--out", str(tmp_path), "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["ran"] == 4 and set(first["calibration"]) == {"dirty", "clean"}
    runs = (tmp_path / "runs.csv").read_text()
    rows = list(csv.DictReader(open(tmp_path / "runs.csv")))
    assert all(r["perceived"] == "1" and r["label"] in ("0", "1") for r in rows)
    assert {r["observed"] for r in rows if r["family"] == "clean"} <= {"clean", "dirty"}
    # an interrupted calibration: the last row lost; the rerun runs that trial only, same bytes
    (tmp_path / "runs.csv").write_text("".join(runs.splitlines(keepends=True)[:-1]))
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["ran"] == 1 and again["reused"] == 3
    assert (tmp_path / "runs.csv").read_text() == runs
    params, _ = read_params(tmp_path / "params.json")
    assert params.theta_grasp == ModelParams().theta_grasp  # no grasp trials: the paper's value kept
    # the camera model recorded as a session's /meta.sensor records it
    assert json.loads((tmp_path / "params.json").read_text())["provenance"]["sensor"] == {"model": "none"}
