"""The tracking bench's score (sessions/tracking_bench.py) without Drake: id switches, phantoms
and losses from the tracker's ids matched to the truth."""

import pytest

from sessions.tracking_bench import _per100, score_step


def test_switches_phantoms_and_losses_are_counted_once():
    seen: set = set()
    lost: set = set()
    s0 = score_step({}, {"obj1": "a", "obj2": "b", "obj3": "c"}, {"a", "b", "c"}, seen, lost)
    assert (s0["switches"], s0["phantoms"], s0["losses"]) == (0, 0, 0)
    # b re-identified as a new id, a second id on c, and a track on nothing
    s1 = score_step(s0["now"], {"obj1": "a", "obj4": "b", "obj3": "c", "obj5": "c", "obj6": None},
                    {"a", "b", "c"}, seen, lost)
    assert (s1["switches"], s1["phantoms"], s1["losses"]) == (1, 2, 0)
    assert "id switch: b obj2 -> obj4" in s1["detail"]
    # the same phantoms the next step: not counted again; a lost (obj1 gone while a is on the table)
    s2 = score_step(s1["now"], {"obj4": "b", "obj3": "c", "obj5": "c", "obj6": None}, {"a", "b", "c"}, seen, lost)
    assert (s2["switches"], s2["phantoms"], s2["losses"]) == (0, 0, 1)
    # a still without an id the step after: the same loss, not counted again (gen-0-013: 10
    # "losses" in 6 steps were 2 objects); found again under its old id, then lost again: again
    s2b = score_step(s2["now"], {"obj4": "b", "obj3": "c"}, {"a", "b", "c"}, seen, lost)
    assert s2b["losses"] == 0 and s2b["now"]["a"] == "obj1"
    s2c = score_step(s2b["now"], {"obj1": "a", "obj4": "b", "obj3": "c"}, {"a", "b", "c"}, seen, lost)
    assert (s2c["switches"], s2c["losses"]) == (0, 0)
    s2d = score_step(s2c["now"], {"obj4": "b", "obj3": "c"}, {"a", "b", "c"}, seen, lost)
    assert s2d["losses"] == 1
    # washed (off the table): neither lost nor switched
    s3 = score_step(s2d["now"], {"obj3": "c"}, {"c"}, seen, lost)
    assert (s3["switches"], s3["phantoms"], s3["losses"]) == (0, 0, 0)


def test_rates_are_per_100_steps():
    eps = [{"steps": 10, "switches": 1, "phantoms": 0, "losses": 0},
           {"steps": 30, "switches": 1, "phantoms": 2, "losses": 0}]
    r = _per100(eps)
    assert r["steps"] == 40 and r["switches_per_100"] == 5.0 and r["phantoms_per_100"] == 5.0


def test_generated_rows_split_by_size_and_list_every_event_with_its_rerun():
    from scene.generate import SIZES, size_class
    from sessions.tracking_bench import _format_generated

    assert [size_class(n) for n in (2, 5, 6, 10, 11, 16)] == ["2-5", "2-5", "6-10", "6-10", "11-16", "11-16"]
    assert [s[0] for s in SIZES] == ["2-5", "6-10", "11-16"]
    ev = [{"step": 0, "kind": "phantoms", "what": "phantom obj6 (no object there)"},
          {"step": 2, "kind": "switches", "what": "id switch: cup3 obj3 -> obj9"}]
    eps = [{"scene": "gen-0-002", "steps": 4, "switches": 1, "phantoms": 1, "losses": 0, "events": ev, "objects": 13,
            "size": "11-16", "layout": "rows", "low_camera": True, "seed": 7, "untracked_at_start": ["toy4"],
            "rerun": "dishbot run generated-scenes/gen-0-002.yaml --auto --seed 7 --steps 10"},
           {"scene": "gen-0-007", "steps": 6, "switches": 0, "phantoms": 0, "losses": 0, "events": [], "objects": 2,
            "size": "2-5", "layout": "pairs", "low_camera": False, "seed": 3, "untracked_at_start": [],
            "rerun": "dishbot run generated-scenes/gen-0-007.yaml --auto --seed 3 --steps 10"}]
    clutter = _per100([eps[0]])
    assert clutter["phantoms_first_frame"] == 1 and clutter["switches_first_frame"] == 0
    assert clutter["switches_per_100"] == 25.0
    r = {"planner": "pomdp", "steps": 10, "generated": {"count": 2, "seed": 0, "command": "dishbot scenes generate "
                                                          "--count 2 --seed 0 --out generated-scenes"},
         "overall": _per100(eps),          # keys sorted as `--json` writes them: "11-16" first
         "by_size": dict(sorted((s, _per100([e for e in eps if e["size"] == s])) for s, _, _ in SIZES)),
         "episodes": eps}
    text = _format_generated(r)
    assert text.index("\n2-5 ") < text.index("\n6-10 ") < text.index("\n11-16 (clutter)")   # in size order
    assert "dishbot scenes generate --count 2 --seed 0 --out generated-scenes" in text
    assert "`dishbot run generated-scenes/gen-0-002.yaml --auto --seed 7 --steps 10`" in text
    assert "step 2: id switch: cup3 obj3 -> obj9" in text and "gen-0-007" not in text   # only scenes with events
    assert "6-10" in text and "-" in text.split("6-10")[1].split("\n")[0]           # no scene of that size
    assert "without an id at the start (merged or hidden; not scored): 1" in text


def test_generated_refuses_the_options_of_the_built_in_scenes(capsys):
    from console.cli import main

    for argv, option in ((["tracking", "--generated", "2", "--scenes", "straws"], "--scenes"),
                         (["tracking", "--generated", "2", "--seeds", "2"], "--seeds"),
                         (["inheritance", "--generated", "2", "--runs", "3"], "--runs"),
                         (["inheritance", "--generated", "2", "--noise", "none"], "--noise")):
        assert main(["bench", *argv]) == 2
        err = capsys.readouterr().err
        assert f"--generated does not take {option}" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_generated_tracking_bench_runs_the_scene_its_rerun_command_runs(tmp_path, monkeypatch, capsys):
    """One generated scene (generator seed 14, scene 0: two dirty cups and a duck; a WASH and
    FINISH), --quick: the episode is the one the printed commands give (write the scenes,
    `dishbot run` the file)."""
    import json

    from console.cli import main
    from scene.generate import generate_one

    monkeypatch.chdir(tmp_path)
    assert main(["bench", "tracking", "--generated", "1", "--seed", "14", "--quick", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    (e,) = r["episodes"]
    g = generate_one(14, 0)
    assert e["scene"] == "gen-14-000" and e["seed"] == g.scenario.seed and e["objects"] == 3
    assert 2 <= e["steps"] <= 3 and e["actions"][0] != "FINISH" and e["error"] is None
    assert r["by_size"]["2-5"]["steps"] == e["steps"] == r["overall"]["steps"]
    assert e["switches"] + e["phantoms"] + e["losses"] + e["false_moves"] == len(e["events"])
    assert main(r["generated"]["command"].split()[1:]) == 0
    capsys.readouterr()
    assert main([*e["rerun"].split()[1:], "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert [s["action"] if s["target"] is None else f"{s['action']}:{s['target']}" for s in run["steps"]] == e["actions"]
    assert run["total_reward"] == e["total_reward"] and run["seed"] == e["seed"]


@pytest.mark.slow
def test_generated_inheritance_bench_scores_a_generated_scene(capsys):
    import json

    from console.cli import main

    # gen-14-000 (3 objects): cup2 hides a part of cup1 (the label image's relation too). The
    # scene used before, gen-20-000, had a false relation (a cup and a block that do not touch in
    # the label image), gone with the table in the projector's shadow (depthfilter.py)
    assert main(["bench", "inheritance", "--generated", "1", "--seed", "14", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["generated"]["command"] == "dishbot scenes generate --count 1 --seed 14 --out generated-scenes"
    (p,) = r["per_scene"]
    assert p["scenario"] == "gen-14-000" and p["objects"] == 3 and r["noise"] == "kinect"
    assert r["removals"] == len(p["removals"]) >= 1        # cup2 removed, with cup1 behind it


def test_a_lying_cup_is_matched_at_the_middle_of_its_body():
    """Generated scenes gen-0-000 and gen-0-004 of seed 0: a lying cup's track 6.5 cm from its
    pose's origin (its base; its middle lies 4.7 cm along the table from it, and the seen side's
    centroid nearer the camera) was scored a phantom, and the cup as having no id."""
    import numpy as np

    from scene.datatypes import ObjectTruth
    from scene.perception.tracker import Track, Tracker
    from scene.shapes import rest_pose
    from sessions.drake_env import track_truth

    lying = ObjectTruth("cup1", "cup", False, rest_pose(0.5, 0.0, 0.0, lying=True), "table", lying=True)
    standing = ObjectTruth("cup2", "cup", False, rest_pose(0.5, 0.2, 30.0), "table")
    assert abs(lying.centre()[0] - 0.547) < 0.003 and np.allclose(standing.centre()[:2], (0.5, 0.2))
    tr = Tracker(name="lying")
    tr.tracks = {"obj1": Track("obj1", np.array([0.565, 0.0, 0.05]), 0.6, 300),
                 "obj2": Track("obj2", np.array([0.52, 0.21, 0.07]), 0.6, 300),
                 "obj3": Track("obj3", np.array([0.5, -0.2, 0.05]), 0.6, 300)}
    assert track_truth(tr, [lying, standing]) == {"obj1": "cup1", "obj2": "cup2", "obj3": None}


def test_a_toy_knocked_over_is_matched_at_the_middle_of_its_body():
    """gen-1-000 step 3 (6 objects): a duck knocked over lay with its base 7 cm from the track
    that followed it: its middle lies half its height (4.75 cm) along the table from its base,
    as a lying cup's does; scored at the base it was a phantom and a loss."""
    import numpy as np

    from scene.datatypes import ObjectTruth
    from scene.shapes import HEIGHT

    down = np.eye(4)
    down[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]       # its axis along -y: fallen over
    down[:3, 3] = (0.34, -0.32, 0.03)
    duck = ObjectTruth("toy3", "toy:duck", False, down, "table")
    assert np.allclose(duck.centre(), (0.34, -0.32 - HEIGHT["duck"] / 2, 0.03))
    up = ObjectTruth("toy6", "toy:duck", False, np.eye(4), "table")
    assert np.allclose(up.centre()[:2], (0.0, 0.0))


def test_a_moved_report_for_an_object_that_stayed_is_a_false_move():
    """gen-1-124 step 5: cup3, hidden by the held cup, reported moved 12 cm and back (it never
    moved): two false moves; a "moved" report of an object that did move is none."""
    from sessions.tracking_bench import _per100, false_moves

    prev = {"cup3": "obj1", "cup4": "obj5"}
    before = {"cup3": (0.342, -0.072), "cup4": (0.42, 0.11)}
    now = {"cup3": (0.342, -0.0715), "cup4": (0.44, 0.05)}
    events = [{"event": "moved", "id": "obj1", "distance_m": 0.118}, {"event": "hidden", "id": "obj1"},
              {"event": "moved", "id": "obj5", "distance_m": 0.06}, {"event": "moved", "id": "obj1", "distance_m": 0.118},
              {"event": "moved", "id": "obj9", "distance_m": 0.05}]           # an id no true object had: not scored
    out = false_moves(events, prev, before, now)
    assert out == ["false move: obj1 (cup3) reported moved 12 cm, truly 0.1 cm"] * 2
    r = _per100([{"steps": 8, "switches": 0, "phantoms": 0, "losses": 0, "false_moves": 2}])
    assert r["false_moves"] == 2 and r["false_moves_per_100"] == 25.0
