"""`dishbot bench planner --quick`: it runs and reports the keys (numbers are not asserted)."""

import json

import numpy as np
import pytest

from console.cli import main
from planning.bench import format_bench, rows_world
from planning.model import dirty_probability

KEYS = {"online_step_s_median", "offline_init_s", "heuristic_step_s_median", "objects", "horizon",
        "width", "particles", "rounds", "sweep", "pomcp_step_s_median"}



def test_bench_planner_quick_json(capsys):
    assert main(["bench", "planner", "--quick", "--sweep", "--json"]) == 0
    out = capsys.readouterr().out
    r = json.loads(out)  # exactly one JSON object
    assert KEYS <= set(r)
    assert (r["objects"], r["horizon"], r["width"], r["rounds"]) == (8, 3, 3, 4)
    for k in ("online_step_s_median", "offline_init_s", "heuristic_step_s_median", "pomcp_step_s_median",
              "pomcp_heuristic_step_s_median"):
        assert isinstance(r[k], float) and r[k] > 0
    # one core and (on a machine with two) two cores side by side, with the same decisions
    assert r["by_workers"]["1"]["online_step_s_median"] > 0
    assert r["same_results_whatever_workers"] is True
    assert {(e["objects"], e["horizon"]) for e in r["sweep"]} == {(8, 2), (16, 2)}
    assert all(e["online_step_s_median"] > 0 for e in r["sweep"])
    assert all(e["rows_per_step_median"] > 0 and e["us_per_row"] > 0 for e in r["sweep"])
    json.dumps(r, allow_nan=False)
    text = format_bench(r)
    assert "online step" in text and "sweep" in text and "16 |" in text and "cores |" in text
    no_sweep = format_bench({**r, "sweep": []})
    assert "--sweep adds" in no_sweep and "16 |" not in no_sweep


def test_rows_world_is_a_valid_occluded_table():
    w = rows_world(32, seed=1)
    assert len(w.objects) == 32 and len(set(w.ids)) == 32
    hidden = [o for o in w.objects if o.occluders]
    assert len(hidden) == 24  # every cup behind the first row of 8
    assert all(sum(o.occluders.values()) <= o.perimeter for o in hidden)
    assert rows_world(32, seed=1) == w and rows_world(32, seed=2) != w
    p = dirty_probability(w)
    assert np.all((p >= 0) & (p <= 1))
    assert np.sum((p > 0.2) & (p < 0.8)) >= 8  # occluded cups whose dirt may be hidden
    assert len(rows_world(8).objects) == 8


def test_particle_curve_small_run_writes_its_outputs(tmp_path):
    from planning import particle_curve

    args = ["--out", str(tmp_path), "--worlds", "worked-example", "--particles", "5,10", "--runs", "3",
            "--workers", "1", "--timing-steps", "1"]
    assert particle_curve.main(args) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"particles.csv", "particles.runs.csv", "particles.json", "particles.png", "particles.md"} <= names
    runs = (tmp_path / "particles.runs.csv").read_text().splitlines()
    assert len(runs) == 1 + 2 * 3
    md = (tmp_path / "particles.md").read_text()
    assert "python -m planning.particle_curve --out" in md and "| worked-example | 10 |" in md
    first = runs[1:]
    assert particle_curve.main(args + ["--resume"]) == 0  # nothing to redo, same rows
    assert (tmp_path / "particles.runs.csv").read_text().splitlines()[1:] == first


def test_particle_curve_rule_picks_the_smallest_count_no_larger_count_beats():
    from planning.particle_curve import recommend

    def pair(p, q, gain, lo):
        return {"world": "eight-cups", "particles": p, "larger": q, "gain": gain, "gain_ci_low": lo,
                "gain_ci_high": gain + (gain - lo)}

    points = [{"world": "eight-cups", "particles": p, "online_step_s_median": 0.001 * p} for p in (10, 50, 200)]
    pairs = [pair(10, 50, 3.0, 1.0), pair(10, 200, 3.0, 1.0), pair(50, 200, 0.4, 0.1)]  # 0.4: below the margin
    assert recommend(pairs, points, ["eight-cups"], (10, 50, 200)) == 50
    pairs[-1] = pair(50, 200, 1.5, 0.2)
    assert recommend(pairs, points, ["eight-cups"], (10, 50, 200)) == 200
    slow = [{**e, "online_step_s_median": 1.0} for e in points]
    assert recommend(pairs, slow, ["eight-cups"], (10, 50, 200)) is None


def test_particle_curve_bad_arguments_are_one_line_errors(capsys, tmp_path):
    from planning import particle_curve

    assert particle_curve.main(["--out", str(tmp_path), "--particles", "0,x"]) == 2
    assert particle_curve.main(["--out", str(tmp_path), "--worlds", "no-such-world", "--runs", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("particle_curve: error:") for line in err)


def test_bench_sweep_options_are_validated(capsys):
    assert main(["bench", "planner", "--quick", "--objects", "8,x"]) == 2
    assert "--objects: expected comma-separated whole numbers, got '8,x'" in capsys.readouterr().err
    assert main(["bench", "planner", "--quick", "--horizons", "0"]) == 2
    assert "--horizons: 0 is below the minimum 1" in capsys.readouterr().err


def test_bench_grasps_cases_are_validated(capsys):
    assert main(["bench", "grasps", "--cases", "tight row,nope"]) == 2
    assert "unknown case 'nope'" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_grasps_checks_the_targets_own_straws():
    """The grasp bench plans as the robot does (sessions/drake_env.py): the target's own
    straws are an obstacle of its grasp, so the cup with straws is known infeasible before the
    arm moves (it used to leave the target's whole extent out, and the palm landed on them)."""
    from scene.grasp_bench import run_case

    r = run_case("cup with straws", 1)
    assert r["infeasible"] == 1 and r["sensed_failures"] == 0, r
    assert all(k.startswith("infeasible: blocked by its own straws") for k in r["failures"]), r
