"""The tracking bench's score (sessions/tracking_bench.py) without Drake: id switches, phantoms
and losses from the tracker's ids matched to the truth."""

from sessions.tracking_bench import _per100, score_step


def test_switches_phantoms_and_losses_are_counted_once():
    seen: set = set()
    s0 = score_step({}, {"obj1": "a", "obj2": "b", "obj3": "c"}, {"a", "b", "c"}, seen)
    assert (s0["switches"], s0["phantoms"], s0["losses"]) == (0, 0, 0)
    # b re-identified as a new id, a second id on c, and a track on nothing
    s1 = score_step(s0["now"], {"obj1": "a", "obj4": "b", "obj3": "c", "obj5": "c", "obj6": None},
                    {"a", "b", "c"}, seen)
    assert (s1["switches"], s1["phantoms"], s1["losses"]) == (1, 2, 0)
    assert "id switch: b obj2 -> obj4" in s1["detail"]
    # the same phantoms the next step: not counted again; a lost (obj1 gone while a is on the table)
    s2 = score_step(s1["now"], {"obj4": "b", "obj3": "c", "obj5": "c", "obj6": None}, {"a", "b", "c"}, seen)
    assert (s2["switches"], s2["phantoms"], s2["losses"]) == (0, 0, 1)
    # washed (off the table): neither lost nor switched
    s3 = score_step(s2["now"], {"obj3": "c"}, {"c"}, seen)
    assert (s3["switches"], s3["phantoms"], s3["losses"]) == (0, 0, 0)


def test_rates_are_per_100_steps():
    eps = [{"steps": 10, "switches": 1, "phantoms": 0, "losses": 0},
           {"steps": 30, "switches": 1, "phantoms": 2, "losses": 0}]
    r = _per100(eps)
    assert r["steps"] == 40 and r["switches_per_100"] == 5.0 and r["phantoms_per_100"] == 5.0
