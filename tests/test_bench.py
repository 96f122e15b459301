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
    assert main(["bench", "planner", "--quick", "--json"]) == 0
    out = capsys.readouterr().out
    r = json.loads(out)  # exactly one JSON object
    assert KEYS <= set(r)
    assert (r["objects"], r["horizon"], r["width"], r["rounds"]) == (8, 3, 3, 4)
    for k in ("online_step_s_median", "offline_init_s", "heuristic_step_s_median", "pomcp_step_s_median"):
        assert isinstance(r[k], float) and r[k] > 0
    assert {(e["objects"], e["horizon"]) for e in r["sweep"]} == {(8, 2), (16, 2)}
    assert all(e["online_step_s_median"] > 0 for e in r["sweep"])
    json.dumps(r, allow_nan=False)
    text = format_bench(r)
    assert "online step" in text and "sweep" in text and "16 |" in text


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
