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


# ---- the corpus of generated tables (`dishbot bench beliefs --record --generated 20`) ---------


def test_the_generated_corpus_is_what_the_bench_promises():
    """Beliefs of cluttered generated tables: more objects than the built-ins, toys, both theta
    sets and both recording planners, each with the command that replays its episode."""
    data = bb.load_corpus(bb.GENERATED_CORPUS)
    beliefs = data["beliefs"]
    sizes = [len(b["world"]["objects"]) for b in beliefs]
    assert max(sizes) > 12 and sum(n >= 9 for n in sizes) >= 30
    assert {b["theta"] for b in beliefs} == {"paper", "calibrated"}
    assert {b["planner"] for b in beliefs} == {"pomdp", "heuristic"}
    assert len({b["scene"] for b in beliefs}) >= 15
    assert any(o.get("kind") == "toy" for b in beliefs for o in b["world"]["objects"])
    assert data["settings"]["generated"]["command"] == "dishbot scenes generate --count 20 --seed 0 --out generated-scenes"
    for b in beliefs:
        assert b["command"].startswith(f"dishbot run {b['scene']} --auto ") and b["scene"].startswith("generated-scenes/gen-0-")


def test_a_generated_corpus_records_its_scenes_as_the_files_it_replays_from(tmp_path):
    from sessions.belief_corpus import command, generated_spec, make_chunks

    spec = generated_spec(tmp_path / "run", tmp_path / "c.json", 2, 0, runs=1, thetas=("paper",))
    chunks = make_chunks(spec)
    assert [c["key"]["scene"] for c in chunks] == ["generated-scenes/gen-0-000.yaml"] * 2 + ["generated-scenes/gen-0-001.yaml"] * 2
    assert all(c["yaml"].startswith("# generated: `dishbot scenes generate --seed 0`") for c in chunks)
    assert command(chunks[0]).startswith("dishbot run generated-scenes/gen-0-000.yaml --auto --planner pomdp --seed ")


@pytest.fixture(scope="module")
def generated_slice():
    return bb.measure(corpus=bb.GENERATED_CORPUS, planners=("pomdp",), seeds=1, limit=10,
                      oracle_path=bb.oracle_file(bb.GENERATED_CORPUS), save=False)


def test_the_planner_is_optimal_on_a_slice_of_the_generated_tables(generated_slice):
    r = generated_slice
    assert r["unsolved"] == 0 and r["beliefs"] == 10
    assert any(int(n) > 12 for n in r["objects"])     # the graph's value checked beyond the enumeration
    p = r["planners"]["pomdp"]
    assert p["optimal_share"] == 1.0 and p["max_regret"] < 1e-9
    assert p["value_error_max"] < 1e-6 and p["shown_error_max"] < 0.1


@pytest.mark.parametrize("bid", ["generated-scenes/gen-0-010.yaml/calibrated/heuristic/r0/s0",
                                 "generated-scenes/gen-0-006.yaml/paper/pomdp/r0/s1"])
def test_the_default_width_holds_the_optimal_plan_where_width_5_could_not(bid):
    """Two beliefs of the generated tables (6 and 12 objects) whose optimal 3-step plan needs more
    than 5 nodes a layer: at W = 5, the default until 24 Dec 2026, the planner's first action
    was 0.34 and 0.005 below the optimum and the values shown for other LIFTs up to 0.4 off;
    at the default W = 8 it is optimal and every value it shows is exact."""
    from planning.planner import make_planner
    from planning.pomdp_planner import EXACT_WIDTH

    b = next(b for b in bb.load_corpus(bb.GENERATED_CORPUS)["beliefs"] if b["id"] == bid)
    world = WorldModel.from_json(b["world"])
    sol = bb.load_oracle(bb.oracle_file(bb.GENERATED_CORPUS))[bb.belief_key(b["world"], 3)]
    assert sol["solved"]

    def decide(width):
        p = make_planner("pomdp", horizon=3, width=width, seed=0, workers=1)
        p.reset(world, 0)
        return str(p.choose().action), {str(a): v[0] if isinstance(v, tuple) else v for a, v in p.action_values().items()}

    narrow, _ = decide(5)
    assert sol["q"][narrow] < sol["value"] - 1e-3
    action, shown = decide(None)
    assert EXACT_WIDTH == 8 and sol["q"][action] == pytest.approx(sol["value"], abs=1e-9)
    assert max(abs(v - sol["q"][a]) for a, v in shown.items()) < 1e-6
