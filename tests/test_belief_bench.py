"""`dishbot bench beliefs` on a quick slice of the shipped corpus of beliefs the robot met in Drake
episodes: the planner against the exact optimum (the oracle cache holds the optima, so this is
fast), and the corpus itself (what issue 22 asks of it). The whole corpus is the bench's
(docs/planner.md), not a test's."""

from __future__ import annotations

import json

import pytest

from planning import belief_bench as bb
from planning.errors import InputError
from planning.actions import Action
from planning.world import WorldModel


def test_the_shipped_corpus_is_what_the_bench_promises():
    data = bb.load_corpus()
    beliefs = data["beliefs"]
    sizes = [len(b["world"]["objects"]) for b in beliefs]
    assert sum(4 <= n <= 8 for n in sizes) >= 300
    assert {b["theta"] for b in beliefs} >= {"paper", "calibrated"}
    assert {b["planner"] for b in beliefs} >= {"pomdp", "heuristic"}
    scenes = {b["scene"] for b in beliefs}
    assert {"robot-1", "robot-2", "robot-3", "robot-4", "straws", "clutter-10"} <= scenes and len(scenes) >= 10
    assert len({b["id"] for b in beliefs}) == len(beliefs)


@pytest.fixture(scope="module")
def quick():
    """The default planner and the heuristic on an evenly spread slice, 2 seeds, oracle from the cache."""
    return bb.measure(planners=("pomdp", "heuristic"), seeds=2, limit=12, save=False)


def test_the_planner_is_optimal_and_honest_on_a_quick_slice(quick):
    assert quick["unsolved"] == 0 and quick["beliefs"] == 12
    p = quick["planners"]["pomdp"]
    assert p["plans"] == 24
    assert p["optimal_share"] == 1.0 and p["max_regret"] < 1e-9
    assert p["uninformative_lifts"] == 0 and p["worse_than_heuristic"] == 0
    assert p["value_error_max"] < 1e-6          # the value it reports is its graph's exact value
    assert p["shown_error_max"] < 0.1           # the root values the operator sees
    # the slice is not trivial: the heuristic is measurably worse on it
    assert quick["planners"]["heuristic"]["mean_regret"] > 0.01


def test_every_plan_names_its_belief_and_time(quick):
    for r in quick["results"]:
        assert r["oracle"]["solved"] and set(r["oracle"]["q"]) >= {"FINISH"}
        for plan in r["plans"]:
            assert plan["action"] in r["oracle"]["q"] and plan["cpu_s"] >= 0


def test_a_lift_that_can_reveal_nothing_is_flagged():
    """The issue's blunder: on a certain belief (P(dirty) and P(grasp) all 0 or 1) a LIFT of an
    object that hides nothing leaves the belief unchanged - the bench counts it, the planner never
    does it (test above)."""
    data = bb.load_corpus()
    world = next(WorldModel.from_json(b["world"]) for b in data["beliefs"] if bb.certain(WorldModel.from_json(b["world"])))
    on_table = [o.id for o in world.objects if o.on_table]
    assert on_table
    assert any(bb.lift_uninformative(world, Action("LIFT", i)) for i in on_table)
    assert not bb.lift_uninformative(world, Action("WASH", on_table[0]))


def test_a_damaged_corpus_is_named(tmp_path):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"format": bb.CORPUS_FORMAT, "beliefs": [{"id": "x", "world": {"objects": 3}}]}))
    with pytest.raises(InputError, match="beliefs\\[0\\]"):
        bb.load_corpus(bad)
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(InputError, match="format"):
        bb.load_corpus(bad)
