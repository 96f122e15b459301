"""Tracking across steps on synthetic frames: ids, LIFT/WASH bookkeeping, failed grasps,
objects that appear, vanish, move or hide, and the world model it produces."""

import dataclasses

import numpy as np
import pytest

from planning.actions import Observation
from planning.model import observed_objects, ratio_of
from planning.world import WorldModel
from scene.perception import Tracker
from scene.perception.synthetic import Cylinder, render

CAM = dict(eye=(1.0, 0.0, 0.55), target=(0.6, 0.0, 0.0), fov_y_deg=43.0, width=320, height=240)
FRONT = Cylinder("front", 0.62, 0.0)
BACK = Cylinder("back", 0.51, 0.0, dirt_towards=0.0)     # its dirt faces the camera, behind FRONT
SIDE = Cylinder("side", 0.50, -0.22, dirt_towards=np.pi)  # dirt facing away: seen clean


def frame(*objs):
    return render(list(objs), **CAM)


@pytest.fixture(scope="module")
def frames():
    return {
        "start": frame(FRONT, BACK, SIDE),
        "lifted": frame(dataclasses.replace(FRONT, base=0.17), BACK, SIDE),
        "washed": frame(BACK, SIDE),
        "side-moved": frame(FRONT, BACK, dataclasses.replace(SIDE, x=0.58, y=-0.25)),
        "side-gone": frame(FRONT, BACK),
        "new": frame(FRONT, BACK, SIDE, Cylinder("new", 0.45, 0.22)),
    }


def started(frames):
    tr = Tracker(name="synthetic")
    rep = tr.observe(frames["start"])
    ids = {n: i for n, i in zip(("front", "back", "side"), _names(rep))}
    return tr, ids


def _names(rep):
    """Tracker ids of the front, back and side cups of a report, by centroid position."""
    out = {}
    for o, tid in zip(rep.perception.objects, rep.ids):
        x, y = o.centroid[:2]
        name = "side" if y < -0.1 else ("front" if x > 0.58 else "back")
        out[name] = tid
    return [out["front"], out["back"], out["side"]]


def test_first_frame_gives_a_valid_world_model_with_sorted_ids(frames):
    tr, ids = started(frames)
    w = tr.world_model()
    assert isinstance(w, WorldModel) and w.name == "synthetic" and w.step == 0
    assert w.ids == ["obj1", "obj2", "obj3"]
    # ids in x-then-y order of first sighting
    xs = [w.object(i).centroid for i in w.ids]
    assert [c[0] for c in xs] == sorted(c[0] for c in xs)
    back = w.object(ids["back"])
    assert list(back.occluders) == [ids["front"]] and 0 < ratio_of(w, ids["back"]) < 1
    assert back.remembered([ids["front"]]) == "clean"      # the dirt is hidden by the front cup
    assert w.object(ids["front"]).remembered([]) == "clean"
    assert w.object(ids["side"]).remembered([]) == "clean"
    assert observed_objects(w, ids["front"]) == [ids["back"]]
    # the JSON round-trips through the planning core's validation
    assert WorldModel.from_json(w.to_json()).to_json() == w.to_json()


def test_lift_reveals_the_hidden_dirt_and_counts_a_success(frames):
    tr, ids = started(frames)
    step = tr.after_action(f"LIFT:{ids['front']}", frame=frames["start"], lifted_frame=frames["lifted"])
    assert step.grasp is True
    assert step.observation == Observation(True, ("D",))
    assert step.observed == [ids["back"]]
    w = tr.world_model()
    assert w.step == 1
    back = w.object(ids["back"])
    assert back.remembered([]) == "dirty" and back.remembered([ids["front"]]) == "clean"
    front = w.object(ids["front"])
    assert (front.grasp_success, front.grasp_failure, front.location) == (1, 0, "table")
    assert not [e for e in step.events if e["event"] in ("vanished", "appeared")]


def test_an_object_still_at_its_place_means_the_grasp_failed(frames):
    tr, ids = started(frames)
    step = tr.after_action(f"LIFT:{ids['front']}", frame=frames["start"], lifted_frame=frames["start"])
    assert step.grasp is False and step.observation == Observation(False, ("C",))
    assert any(e["event"] == "grasp-failed" for e in step.events)
    step = tr.after_action(f"WASH:{ids['front']}", frame=frames["start"])
    assert step.grasp is False
    front = tr.world_model().object(ids["front"])
    assert (front.grasp_success, front.grasp_failure, front.location) == (0, 2, "table")
    # no lifted frame at all (the arm never lifted): a failure too
    assert tr.after_action(f"LIFT:{ids['front']}", frame=frames["start"]).grasp is False


def test_wash_moves_the_object_to_the_dishwasher_and_frees_what_it_hid(frames):
    tr, ids = started(frames)
    step = tr.after_action(f"WASH:{ids['front']}", frame=frames["washed"])
    assert step.grasp is True and step.observation == Observation(True, ("D",))
    w = tr.world_model()
    assert w.object(ids["front"]).location == "dishwasher"
    assert w.object(ids["front"]).grasp_success == 1
    back = w.object(ids["back"])
    assert w.present_occluders(ids["back"]) == frozenset()
    assert back.remembered([]) == "dirty"
    assert any(e["event"] == "washed" for e in step.events)
    # the next frame keeps it washed: it is not a vanished object
    rep = tr.observe(frames["washed"])
    assert not [e for e in rep.events if e["event"] == "vanished"]
    assert tr.world_model().object(ids["front"]).location == "dishwasher"


def test_moved_vanished_and_appeared_objects_are_reported(frames):
    tr, ids = started(frames)
    rep = tr.observe(frames["side-moved"])
    moved = [e for e in rep.events if e["event"] == "moved"]
    assert [e["id"] for e in moved] == [ids["side"]] and 0.04 <= moved[0]["distance_m"] < 0.15
    assert tr.world_model().object(ids["side"]).centroid[0] > 0.55
    rep = tr.observe(frames["side-gone"])
    assert [e["id"] for e in rep.events if e["event"] == "vanished"] == [ids["side"]]
    assert ids["side"] not in tr.world_model().ids
    rep = tr.observe(frames["new"])
    appeared = [e["id"] for e in rep.events if e["event"] == "appeared"]
    assert len(appeared) == 2 and set(appeared).isdisjoint(ids.values())
    assert len(tr.world_model().ids) == 4
    assert all(isinstance(e["step"], int) for e in tr.events)


def test_a_vanished_occluder_is_forgotten_by_the_objects_it_hid(frames):
    tr, ids = started(frames)
    gone = frame(BACK, SIDE)            # the front cup fell off the table (no WASH)
    rep = tr.observe(gone)
    ev = [e for e in rep.events if e["event"] == "vanished"]
    assert [e["id"] for e in ev] == [ids["front"]] and ev[0]["forgotten_settings"] == 1
    w = tr.world_model()                # valid: nobody names the vanished cup
    assert ids["front"] not in w.ids
    assert w.object(ids["back"]).occluders == {}
    assert w.object(ids["back"]).remembered([]) == "dirty"


def test_a_fully_hidden_object_stays_on_the_table():
    low = dict(CAM, eye=(1.0, 0.0, 0.25), target=(0.5, 0.0, 0.05))   # a low camera
    tr = Tracker(name="hidden")
    rep = tr.observe(render([BACK, SIDE], **low))                  # the back cup seen alone first
    back_id = next(t for o, t in zip(rep.perception.objects, rep.ids) if abs(o.centroid[1]) < 0.05)
    wall = Cylinder("wall", 0.64, 0.0, radius=0.07, height=0.14)   # then hidden completely
    rep = tr.observe(render([BACK, SIDE, wall], **low))
    assert [e["id"] for e in rep.events if e["event"] == "hidden"] == [back_id]
    assert not [e for e in rep.events if e["event"] == "vanished"]
    w = tr.world_model()
    wall_id = next(t for o, t in zip(rep.perception.objects, rep.ids) if o.centroid[0] > 0.6)
    assert back_id in w.ids and list(w.object(back_id).occluders) == [wall_id]
    assert ratio_of(w, back_id) == 1.0
    assert w.object(back_id).remembered([]) == "dirty"


def test_bad_frames_and_unknown_targets_never_crash(frames):
    tr, ids = started(frames)
    bad = dataclasses.replace(frames["start"], depth=np.full(frames["start"].depth.shape, np.nan, np.float32))
    before = tr.world_model().to_json()
    rep = tr.observe(bad)
    assert rep.warnings and [e["event"] for e in rep.events] == ["frame-unusable"]
    assert tr.world_model().to_json() == before          # a frame that shows nothing changes nothing
    step = tr.after_action(f"WASH:{ids['front']}", frame=bad)
    assert step.grasp is False and tr.world_model().object(ids["front"]).on_table
    rep = tr.observe(object())                            # not even a frame
    assert rep.warnings and len(tr.world_model().objects) == 3
    empty = Tracker()
    empty.observe(bad)
    assert empty.world_model().objects == ()
    step = tr.after_action("WASH:obj99", frame=frames["start"])
    assert step.grasp is False and any(e["event"] == "unknown-target" for e in step.events)
    assert tr.after_action("FINISH").observation is None
    tr.world_model()


def test_the_world_model_is_valid_even_after_occlusion_flips(frames):
    tr, ids = started(frames)
    f, b = tr.tracks[ids["front"]], tr.tracks[ids["back"]]
    # as if the objects had swapped places: an old relation meets a new one the other way
    f.occluders[b.id] = 5
    f.memory[frozenset([b.id])] = "clean"
    b.occluders["obj99"] = 3                      # and a reference to an unknown object
    w = tr.world_model()
    assert b.id not in w.object(f.id).occluders    # the larger TOU (front hides back) wins
    assert list(w.object(b.id).occluders) == [f.id]


# ---- the hand decides what was grasped, checked against vision (issue 11) -------------------

HOLDING, EMPTY = {"holding": True}, {"holding": False}


def test_hand_and_vision_agree_on_a_successful_wash(frames):
    tr, ids = started(frames)
    rep = tr.after_action(f"WASH:{ids['side']}", frames["side-gone"], hand=HOLDING)
    assert rep.grasp is True and tr.tracks[ids["side"]].location == "dishwasher"
    assert not {e["event"] for e in rep.events} & {"lost", "hand-vision-mismatch"}


def test_empty_hand_and_target_still_there_is_a_plain_failed_grasp(frames):
    tr, ids = started(frames)
    rep = tr.after_action(f"WASH:{ids['side']}", frames["start"], hand=EMPTY)
    assert rep.grasp is False and tr.tracks[ids["side"]].failure == 1
    assert {e["event"] for e in rep.events} & {"lost", "hand-vision-mismatch"} == set()


def test_empty_hand_and_target_gone_is_lost_not_washed(frames):
    """Vision alone called this a success (the cup is not at its place); the hand knows better:
    a failed grasp, a "lost" fault with where it was last seen, and the object is not in the
    dishwasher of the world model."""
    tr, ids = started(frames)
    rep = tr.after_action(f"WASH:{ids['side']}", frames["side-gone"], hand=EMPTY)
    assert rep.grasp is False
    lost = [e for e in rep.events if e["event"] == "lost"]
    assert len(lost) == 1 and lost[0]["id"] == ids["side"] and len(lost[0]["last_position"]) == 3
    w = tr.world_model()
    assert ids["side"] not in w.ids or w.object(ids["side"]).location != "dishwasher"
    # the vision-only rule, for comparison: the same frames count as a success
    tr2, ids2 = started(frames)
    assert tr2.after_action(f"WASH:{ids2['side']}", frames["side-gone"]).grasp is True


def test_holding_hand_but_target_still_there_is_a_mismatch(frames):
    tr, ids = started(frames)
    rep = tr.after_action(f"LIFT:{ids['side']}", frames["start"], lifted_frame=frames["start"], hand=HOLDING)
    assert rep.grasp is False
    assert [e["event"] for e in rep.events if e["event"] == "hand-vision-mismatch"] == ["hand-vision-mismatch"]


def test_a_failure_whose_cause_was_sensed_is_reported_but_not_counted(frames):
    """Issue 24, item 3: a blocked descent (the hand felt it) is not the chance the grasp
    counts estimate; the session log still shows it."""
    tr, ids = started(frames)
    hand = {"holding": False}
    step = tr.after_action(f"WASH:{ids['front']}", frame=frames["start"], hand=hand,
                           sensed="the descent stopped 5 cm short (tilt 0 deg, turn +0 deg)")
    assert step.grasp is False
    failed = [e for e in step.events if e["event"] == "grasp-failed"]
    assert failed and failed[0]["sensed"].startswith("the descent stopped")
    front = tr.world_model().object(ids["front"])
    assert (front.grasp_success, front.grasp_failure) == (0, 0)
    # an unexplained failure still counts
    tr.after_action(f"WASH:{ids['front']}", frame=frames["start"], hand=hand)
    assert tr.world_model().object(ids["front"]).grasp_failure == 1


def test_an_undetected_object_has_gone_only_when_the_camera_sees_past_it():
    """Issue 24, item 4: an object perception did not segment apart (beside a held one) is
    still there by the depth at its place; it vanishes only when the camera sees past it."""
    from types import SimpleNamespace

    from scene.perception.tracker import GONE_BEYOND_M, Track

    K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    X = np.eye(4)                                   # the camera at the origin looking along +z
    t = Track("obj1", np.array([0.0, 0.0, 0.8]), 0.8, 100)
    tr = Tracker(name="synthetic")

    def at(d):
        depth = np.full((240, 320), 2.0)
        depth[115:126, 155:166] = d
        return SimpleNamespace(K=K, X_WC=X, depth=depth)

    assert tr._covered(t, at(0.78))                               # its own surface: still there
    assert tr._covered(t, at(0.5))                                # something in front: covered
    assert tr._covered(t, at(np.nan))                             # no depth (a shadow): cannot tell
    assert not tr._covered(t, at(0.8 + GONE_BEYOND_M + 0.05))      # the table behind: gone


def test_a_small_piece_beside_a_tracked_object_is_not_a_new_object(frames):
    """Issue 24, item 4: a toy's foot perception cut off (126 pixels beside a 4500-pixel block
    in robot-4) became a phantom second object; a segment touching a tracked one with a tenth
    of its pixels or less is a piece of it."""
    from scene.perception.tracker import FRAGMENT_FRACTION

    tr, ids = started(frames)
    # a small low stub right against SIDE, on the camera's side (a segment of its own)
    stub = Cylinder("stub", SIDE.x + 0.058, SIDE.y, radius=0.01, height=0.02)
    rep = tr.observe(frame(FRONT, BACK, SIDE, stub))
    big = {o.index: o.pixels for o in rep.perception.objects}
    assert len(rep.perception.objects) == 4, "the stub must be a segment of its own for this test"
    piece = min(big, key=big.get)
    assert big[piece] < FRAGMENT_FRACTION * big[rep.ids.index(ids["side"])]
    assert rep.ids[piece] is None and sorted(i for i in rep.ids if i) == sorted(ids.values())
    ev = [e for e in rep.events if e["event"] == "fragment"]
    assert ev and ev[0]["id"] == ids["side"] and not [e for e in rep.events if e["event"] == "appeared"]
    assert set(tr.world_model().ids) == set(ids.values())
    # a separate object of the stub's size, away from everything, is a new object
    rep = tr.observe(frame(FRONT, BACK, SIDE, dataclasses.replace(stub, x=0.45, y=0.2)))
    assert [e for e in rep.events if e["event"] == "appeared"]


def test_a_vanished_object_seen_again_at_its_place_keeps_its_id(frames):
    tr, ids = started(frames)
    tr.tracks[ids["side"]].memory[frozenset()] = "dirty"          # what it was seen as, to keep
    rep = tr.observe(frames["side-gone"])
    assert any(e["event"] == "vanished" and e["id"] == ids["side"] for e in rep.events)
    rep = tr.observe(frames["start"])
    assert any(e["event"] == "reappeared" and e["id"] == ids["side"] for e in rep.events)
    assert not [e for e in rep.events if e["event"] == "appeared"]
    assert sorted(tr.world_model().ids) == sorted(ids.values())
    assert tr.world_model().object(ids["side"]).remembered([]) == "dirty"


def test_an_object_cut_in_two_by_something_in_front_keeps_one_id(frames):
    """Issue 24, item 4: in clutter-10 (seed 0) the held tower and the arm cut back_right in
    two in the LIFT's frame (467 and 307 pixels); the piece the track did not take became a
    phantom second object, hidden behind back_right ever after. A thin post between the camera
    and SIDE cuts it in two pieces of similar size (neither a small fragment): one is SIDE, the
    other a piece of it; only the post is new. (Perception itself joins such pieces now, when
    the post hides part of both: `PerceptionParams.join_fragments`, off here so that the
    tracker's own rule, for pieces perception leaves apart, is what is tested.)"""
    from scene.perception.params import PerceptionParams
    from scene.perception.synthetic import Box
    from scene.perception.tracker import FRAGMENT_FRACTION

    tr = Tracker(PerceptionParams(join_fragments=False), name="synthetic")
    rep = tr.observe(frames["start"])
    ids = {n: i for n, i in zip(("front", "back", "side"), _names(rep))}
    post = Box("post", (0.695, -0.14, 0.0), (0.705, -0.128, 0.3))
    rep = tr.observe(frame(FRONT, BACK, SIDE, post))
    side = [o for o in rep.perception.objects if o.centroid[1] < -0.15]
    assert len(side) == 2, "the post must cut SIDE in two segments for this test"
    a, b = sorted(o.pixels for o in side)
    assert a >= FRAGMENT_FRACTION * b * 5                         # both sizeable: not a fragment
    side_ids = [rep.ids[o.index] for o in side]
    assert sorted(side_ids, key=str) == sorted([ids["side"], None], key=str)
    assert [e["id"] for e in rep.events if e["event"] == "fragment"] == [ids["side"]]
    appeared = [e for e in rep.events if e["event"] == "appeared"]
    assert len(appeared) == 1 and appeared[0]["centroid"][0] > 0.65    # the post, nothing else
    assert len(tr.world_model().ids) == 4
    # the post taken away: SIDE is whole again under its id, the post has vanished, and no
    # phantom is left hidden behind SIDE
    rep = tr.observe(frames["start"])
    assert ids["side"] in rep.ids and set(tr.world_model().ids) == set(ids.values())
    from scene.perception.perceive import perceive

    assert len([o for o in perceive(frame(FRONT, BACK, SIDE, post)).objects if o.centroid[1] < -0.15]) == 1


def test_a_stale_relation_closing_an_occlusion_cycle_is_dropped():
    """Issue 24, item 4 (generated scene gen-0-002 of seed 0, step 4): a cup (B) that hid the
    side of C moved behind A after a failed grasp; C kept B as an occluder at TOU 0 (a setting
    of C names it), and the frame measured A hiding B and C hiding A: C -> B -> A -> C, a
    world model the planner refused, ending the episode. The weakest relation (the stale one)
    goes with the settings naming it; the measured ones stay."""
    from scene.perception.tracker import Track

    tr = Tracker(name="cycle")
    p = np.zeros(3)
    tr.tracks = {"a": Track("a", p, 0.6, 300, occluders={"c": 119}, memory={frozenset({"c"}): "clean"}),
                 "b": Track("b", p, 0.64, 200, occluders={"a": 90}),
                 "c": Track("c", p, 0.53, 300, occluders={"b": 0, "d": 40},
                            memory={frozenset({"b"}): "dirty", frozenset({"d"}): "clean"}),
                 "d": Track("d", p, 0.45, 300)}
    w = tr.world_model()            # raised "occlusion cycle 'c' -> 'b' -> 'a' -> 'c'" before
    occ = {o.id: dict(o.occluders) for o in w.objects}
    assert occ == {"a": {"c": 119}, "b": {"a": 90}, "c": {"d": 40}, "d": {}}
    assert tr.tracks["c"].memory == {frozenset({"d"}): "clean"}


# ------------------------------------------------------------------ stable identities (issue 24, item 4)

WHITE, RED = (242, 242, 237), (200, 40, 30)          # a cup's wall, a block's red (shape.kind_codes)


def test_a_track_never_takes_a_segment_of_another_colour_kind():
    """gen-0-006 step 3 (12 objects): a lying cup fell 7 cm towards a toy and pushed it 4 cm;
    matched by position only, the toy's track took the cup's segment (2.5 cm from where the toy
    was) and the cup's track the toy's: two id switches. A track keeps the kind it was seen as."""
    cup, toy = Cylinder("cup", 0.50, 0.12), Cylinder("toy", 0.50, 0.0, colour=RED)
    tr = Tracker(name="synthetic")
    rep = tr.observe(frame(cup, toy))
    start = {("cup" if o.centroid[1] > 0.06 else "toy"): tid for o, tid in zip(rep.perception.objects, rep.ids)}
    rep = tr.observe(frame(dataclasses.replace(cup, y=0.025), dataclasses.replace(toy, y=-0.06)))
    now = {("cup" if o.centroid[1] > -0.02 else "toy"): tid for o, tid in zip(rep.perception.objects, rep.ids)}
    cup_seg = next(o for o in rep.perception.objects if o.centroid[1] > -0.02)
    # the cup now lies within match_distance of where the toy was: position alone swaps them
    assert np.linalg.norm(cup_seg.centroid[:2] - tr.gone.get(start["toy"], tr.tracks[start["toy"]]).position[:2]) \
        < 0.15 and abs(cup_seg.centroid[1] - 0.0) < tr.match_distance
    assert now == start
    assert sorted(e["id"] for e in rep.events if e["event"] == "moved") == sorted(start.values())
    assert not [e for e in rep.events if e["event"] in ("appeared", "vanished")]
    assert {tr.tracks[t].kind for t in start.values()} == {"cup", "block"}
    # the world model names the block a toy (which the planners know is never dirty)
    kinds = {o["id"]: o["kind"] for o in tr.world_json()["objects"]}
    assert (kinds[start["cup"]], kinds[start["toy"]]) == ("cup", "toy")
    assert tr.world_model().object(start["toy"]).can_be_dirty is False


def _perception(rects):
    """A hand-made Perception and colour frame (no depth: nothing is judged covered) from
    rects [(x0, y0, x1, y1, centroid (x, y[, z]), colour, occluders {index: TOU})] on a 200 x 200
    image: what perception would report, for the tracker's association rules alone."""
    from scene.perception.perceive import PerceivedObject, Perception

    h = w = 200
    labels = np.zeros((h, w), np.int32)
    rgb = np.zeros((h, w, 3), np.uint8)
    objs = []
    for i, (x0, y0, x1, y1, xy, colour, occ) in enumerate(rects):
        labels[y0:y1 + 1, x0:x1 + 1] = i + 1
        rgb[y0:y1 + 1, x0:x1 + 1] = colour
    for i, (x0, y0, x1, y1, xy, colour, occ) in enumerate(rects):
        mask = labels == i + 1
        objs.append(PerceivedObject(i, mask, np.array([xy[0], xy[1], xy[2] if len(xy) > 2 else 0.05]),
                                    2 * (x1 - x0 + y1 - y0), dict(occ),
                                    0.1, 0, "clean", int(mask.sum()), (x0, y0, x1, y1), 1.0, 0.09))
    return Perception(objs, [], labels, None, {}, (h, w)), type("Frame", (), {"rgb": rgb})()


def test_an_object_cut_in_two_keeps_one_id_though_the_far_piece_is_beyond_match_distance():
    """gen-0-006 step 2 and gen-0-013 (12 and 16 objects): a cup cut in two by a nearer object,
    its farther piece's centroid 5.1 (a lying cup's: 6.4) cm from where the cup's track was,
    beyond the 4 cm of the split-piece rule, became a phantom. A piece of the object's kind that
    a nearer object touching both cuts off, joined to the rest where the object was seen, is a
    piece of it; the track is where both pieces' points are."""
    tr = Tracker(name="synthetic")
    p, f = _perception([(20, 20, 59, 69, (0.50, 0.0), WHITE, {})])
    (cup,) = tr.update(p, f).ids
    # a post in front (index 1) cuts it: 1200 pixels 1.5 cm to one side, 400 pixels 5 cm to the other
    p, f = _perception([(20, 20, 59, 49, (0.50, -0.015), WHITE, {1: 20}),
                        (60, 10, 64, 90, (0.56, 0.01), (90, 90, 90), {}),
                        (20, 60, 59, 69, (0.50, 0.05), WHITE, {1: 20})])
    rep = tr.update(p, f)
    assert rep.ids[0] == cup and rep.ids[2] is None and rep.ids[1] not in (None, cup)
    assert [e["id"] for e in rep.events if e["event"] == "fragment"] == [cup]
    assert np.linalg.norm(tr.tracks[cup].position[:2] - (0.50, -0.015 * 0.75 + 0.05 * 0.25)) < 1e-9
    assert len(tr.world_model().ids) == 2                                  # the cup and the post
    # not a piece: another kind, or a whole neighbour (the joined centroid far off)
    for colour, rows in ((RED, (60, 69)), (WHITE, (60, 99))):
        tr = Tracker(name="synthetic")
        tr.update(*_perception([(20, 20, 59, 49, (0.50, 0.0), WHITE, {})]))
        rep = tr.update(*_perception([(20, 20, 59, 49, (0.50, 0.0), WHITE, {1: 20}),
                                      (60, 10, 64, 110, (0.56, 0.01), (90, 90, 90), {}),
                                      (20, rows[0], 59, rows[1], (0.50, 0.07), colour, {1: 20})]))
        assert rep.ids[2] is not None and rep.ids[2] != rep.ids[0]


def test_a_track_not_found_at_its_place_does_not_take_a_piece_of_another_object():
    """gen-0-013 step 1 (16 objects): an unmoved cup not segmented at its place, its track took
    (the "moved" rule, up to 15 cm) a piece of a lying cup 10 cm away that a nearer object cut
    off: a phantom and a loss. The pieces of the objects found at their places go first."""
    tr = Tracker(name="synthetic")
    ids = tr.update(*_perception([(20, 20, 59, 69, (0.50, 0.0), WHITE, {}),
                                  (120, 20, 159, 69, (0.50, 0.15), WHITE, {})])).ids
    # the post in front is a toy (red): a grey one would be of the cups' colour kind, and the
    # one new cup segment with the one cup not found (the far cup, gone from this hand-made
    # frame) would be that cup knocked 15 cm (`KNOCKED_M`)
    rep = tr.update(*_perception([(20, 20, 59, 49, (0.50, -0.015), WHITE, {1: 20}),
                                  (60, 10, 64, 90, (0.56, 0.01), RED, {}),
                                  (20, 60, 59, 69, (0.50, 0.05), WHITE, {1: 20})]))
    assert rep.ids[0] == ids[0] and rep.ids[2] is None
    assert not [e for e in rep.events if e["event"] == "moved"]


def test_a_piece_the_arm_cuts_off_in_a_lifted_frame_is_no_new_object():
    """gen-0-013 step 5 (16 objects): in the frame taken while a toy was held up, the arm (no
    segment) cut a cup: a 700-pixel piece 6.5 cm from the cup's place, touching nothing,
    became a phantom. Held up, the target reveals objects only near its own place."""
    start = [(20, 20, 59, 69, (0.50, 0.0), WHITE, {}), (150, 150, 189, 189, (0.80, -0.2), RED, {})]
    cut = [(20, 20, 59, 49, (0.50, -0.02), WHITE, {}), (20, 55, 59, 64, (0.50, 0.065), WHITE, {})]
    for held, piece in ((True, None), (False, "new")):
        tr = Tracker(name="synthetic")
        cup, toy = tr.update(*_perception(start)).ids
        rep = tr.update(*_perception(cut), held=toy if held else None)
        assert rep.ids[0] == cup
        assert (rep.ids[1] is None) == (piece is None)
        assert rep.lifted == (toy if held else None)


def test_an_object_knocked_far_keeps_its_id_when_it_is_the_one_of_its_kind():
    """gen-1-000 step 4 (8 objects): a toy the arm knocked over rolled 33 cm, beyond the 15 cm
    of the moved rule: it was lost and came back as a phantom under a new id. The one track of
    a kind not found, whose place the camera sees past, and the one new segment of that kind
    are the same object knocked far; with two of a kind, or the action's own target, no guess."""
    toy, cup = (20, 20, 59, 59, (0.50, 0.0), RED, {}), (120, 20, 159, 69, (0.50, 0.20), WHITE, {})
    tr = Tracker(name="synthetic")
    ids = tr.update(*_perception([toy, cup])).ids
    rolled = (20, 120, 59, 159, (0.62, -0.31), RED, {})
    rep = tr.update(*_perception([rolled, cup]))
    assert rep.ids == [ids[0], ids[1]]
    assert [(e["id"], e["distance_m"]) for e in rep.events if e["event"] == "moved"] == [(ids[0], 0.332)]
    assert not [e for e in rep.events if e["event"] in ("appeared", "vanished")]
    # beyond KNOCKED_M, another kind, two of the kind, or the target: a new object
    far = (20, 120, 59, 159, (0.50, 0.50), RED, {})
    other = (20, 120, 59, 159, (0.62, -0.31), WHITE, {})
    second = (100, 120, 139, 159, (0.45, -0.25), RED, {})
    for after, target in (([far, cup], None), ([other, cup], None), ([rolled, second, cup], None),
                          ([rolled, cup], "toy")):
        tr = Tracker(name="synthetic")
        ids = tr.update(*_perception([toy, cup])).ids
        rep = tr.update(*_perception(after), washed=ids[0] if target else None)
        assert ids[0] not in rep.ids and not [e for e in rep.events if e["event"] == "moved"]


def test_a_cup_the_hand_dropped_in_the_carry_keeps_its_id_wherever_it_fell():
    """gen-5-011 step 2: the hand held cup3 through the lift and had lost it by the end of the
    carry; it fell 48 cm from its place, beyond `KNOCKED_M`, and came back as a new object, so
    its "dirty" was forgotten and the robot finished with it on the table (-10.5). A WASH's
    target dropped in the carry is the one new segment of its kind at any distance ("moved",
    its id and memory kept); not without the drop, nor with a second new cup."""
    cup, toy = (20, 20, 59, 69, (0.50, 0.06), WHITE, {}), (120, 20, 159, 59, (0.60, 0.15), RED, {})
    fell = (20, 120, 69, 159, (0.35, -0.40), WHITE, {})
    second = (100, 120, 139, 169, (0.40, -0.20), WHITE, {})
    for after, dropped, kept in (([fell, toy], True, True), ([fell, toy], False, False),
                                 ([fell, second, toy], True, False)):
        tr = Tracker(name="synthetic")
        ids = tr.update(*_perception([cup, toy])).ids
        rep = tr.update(*_perception(after), dropped=ids[0] if dropped else None)
        assert (rep.ids[0] == ids[0]) is kept, (after, dropped, rep.ids)
        if kept:
            assert [(e["id"], e["distance_m"]) for e in rep.events if e["event"] == "moved"] == [(ids[0], 0.484)]
    # after_action says "dropped" when the hand held it through the lift and not at the end
    seen = []
    tr = Tracker(name="synthetic")
    ids = tr.update(*_perception([cup, toy])).ids
    tr.observe = lambda frame, **kw: (seen.append(kw), tr.update(*_perception([fell, toy]), **kw))[1]
    hand = {"after_lift": {"holding": True}, "after_carry": {"holding": False}, "holding": False}
    rep = tr.after_action(f"WASH:{ids[0]}", object(), hand=hand)
    assert seen == [{"washed": None, "dropped": ids[0]}] and rep.grasp is False
    assert ids[0] in tr.world_model().ids and tr.world_model().object(ids[0]).location == "table"


def test_a_toy_mostly_hidden_behind_a_cup_is_no_piece_of_it():
    """gen-1-001 (13 objects), the first frame: a tower behind a cup with straws showed 1064
    pixels beside the cup's 13740, under FRAGMENT_FRACTION and touching it: taken for a piece
    of the cup, it had no id. A piece is of its object's colour kind; a white piece still is."""
    for colour, piece in ((RED, False), (WHITE, True)):
        tr = Tracker(name="synthetic")
        rep = tr.update(*_perception([(20, 20, 139, 139, (0.55, -0.12), WHITE, {}),
                                      (140, 60, 149, 149, (0.47, -0.16), colour, {0: 20})]))
        assert rep.ids[0] is not None and (rep.ids[1] is None) == piece
        assert [e["id"] for e in rep.events if e["event"] == "fragment"] == ([rep.ids[0]] if piece else [])


def test_a_knocked_over_cups_straws_are_no_new_object():
    """gen-1-001 step 4 (13 objects): a descent into cup12's straws knocked the cup over, and its
    red straw, lying apart from the cup (338 pixels, 9 mm wide, 7 cm from the cup's middle),
    became a phantom "block"; in gen-0-013 step 2 both straws of a fallen cup, crossed, became
    one. A cup seen holding straws (their red in its segment, taller than a cup) that has moved
    since owns a piece of a straw's colour no thicker than a straw near it; a cup never seen
    with straws, one that has not moved, a piece as thick as a block, or one farther than
    the straws reach is a new object."""
    from scene.perception.tracker import STRAW_FALLEN_M

    K = np.array([[525.0, 0.0, 100.0], [0.0, 525.0, 100.0], [0.0, 0.0, 1.0]])

    def seen(rects, stripe=None, height=0.09):
        p, f = _perception(rects)
        if stripe is not None:      # a red straw standing in the cup's segment
            x0, y0, x1, y1 = stripe
            f.rgb[y0:y1 + 1, x0:x1 + 1] = RED
        p.objects[0] = dataclasses.replace(p.objects[0], height=height)
        f.K = K
        return p, f

    cup = (20, 20, 59, 99, (0.50, 0.0), WHITE, {})
    stripe = (38, 20, 41, 80)
    fallen = (20, 40, 79, 79, (0.55, 0.0), WHITE, {})
    straw = (100, 60, 139, 63, (0.55, 0.07), RED, {})        # 4 px (8 mm at 1 m) by 40 px
    block = (100, 60, 139, 89, (0.55, 0.07), RED, {})        # 30 px: 6 cm
    far = (100, 60, 139, 63, (0.55, STRAW_FALLEN_M + 0.01), RED, {})
    unmoved = (20, 40, 79, 79, (0.51, 0.0), WHITE, {})
    for stripe_, height, lie, piece, ok in ((stripe, 0.15, fallen, straw, True),      # its straws
                                            (None, 0.09, fallen, straw, False),       # never seen with straws
                                            (stripe, 0.09, fallen, straw, False),     # red, no taller than a cup
                                            (stripe, 0.15, unmoved, straw, False),    # it has not moved
                                            (stripe, 0.15, fallen, block, False),     # as thick as a block
                                            (stripe, 0.15, fallen, far, False)):      # beyond their reach
        tr = Tracker(name="synthetic")
        (tid,) = tr.update(*seen([cup], stripe_, height)).ids
        assert tr.tracks[tid].straws == (stripe_ is not None and height > 0.12)
        rep = tr.update(*seen([lie, piece]))
        assert rep.ids[0] == tid
        if ok:
            assert rep.ids[1] is None and [e["id"] for e in rep.events if e["event"] == "fragment"] == [tid]
            assert rep.pieces == {1: tid}
            assert not [e for e in rep.events if e["event"] == "appeared"]
        else:
            assert rep.ids[1] not in (None, tid) and rep.pieces == {}


def test_what_was_seen_behind_an_object_that_moved_stays_evidence_at_the_ratio_it_was_seen_at(frames):
    """gen-1-000: cup1 was seen clean 79 % hidden behind cup2; cup2 was knocked 7 cm aside and
    then touched cup1 with 19 pixels, so the remembered "clean" read as seen almost in plain
    view, and the setting, remembered, kept the dirt seen since from counting: P(dirty) 0.34,
    FINISH with it on the table. A setting an object moved out of becomes evidence at the ratio
    it was seen at, and the setting is observed anew; a setting with no occluder stays."""
    from planning import model as M

    tr, ids = started(frames)
    back = tr.world_model().object(ids["back"])
    r_then = ratio_of(tr.world_model(), ids["back"])
    assert back.remembered([ids["front"]]) == "clean" and r_then > 0.3
    rep = tr.observe(frame(dataclasses.replace(FRONT, y=0.05), BACK, SIDE))   # the front cup pushed aside
    assert [e["id"] for e in rep.events if e["event"] == "moved"] == [ids["front"]]
    w = tr.world_model()
    back = w.object(ids["back"])
    assert 0 < ratio_of(w, ids["back"]) < r_then - 0.1          # it still touches, less
    assert [(round(e.ratio, 4), e.observed) for e in back.evidence] == [(round(r_then, 4), "clean")]
    assert back.remembered([ids["front"]]) == "dirty"            # the dirt it now shows counts
    f_then = M._ratio_factors(back.evidence[0].ratio, False, w.params)
    f_now = M._ratio_factors(ratio_of(w, ids["back"]), True, w.params)
    odds = np.exp(f_then[0] + f_now[0] - f_then[1] - f_now[1])
    assert M.dirty_probability(w)[w.index(ids["back"])] == pytest.approx(odds / (1 + odds)) and odds > 5
    # the moved cup's own plain-view look stays a memory (no second independent look)
    front = w.object(ids["front"])
    assert front.remembered([]) == "clean" and front.evidence == ()
    # the world model carries it through the planning core's validation
    assert WorldModel.from_json(w.to_json()).to_json() == w.to_json()
    assert tr.world_json()["objects"][w.index(ids["back"])]["evidence"] == [{"ratio": round(r_then, 4),
                                                                             "observed": "clean"}]


def test_an_object_that_moved_never_takes_a_segment_held_above_the_table():
    """gen-0-013 step 3 (16 objects): a lying cup put back rolled 13 cm; its id went, as
    "moved", to its neighbour's straws (147 pixels whose mean lies 14.5 cm up, 9 cm from where
    the cup lay) and the cup became a new id: two id switches and a phantom. A segment whose
    points' mean lies above the tallest object's top rests on nothing: no object moved there."""
    start = [(20, 100, 60, 140, (0.54, -0.03), WHITE, {}), (120, 60, 160, 120, (0.62, 0.075), WHITE, {})]
    for z, cup_there in ((0.145, True), (0.05, False)):
        tr = Tracker(name="synthetic")
        rolled, neighbour = tr.update(*_perception(start)).ids
        small = (100, 20, 112, 32, (0.58, 0.06, z), WHITE, {})     # 9.8 cm from where the cup lay
        rects = [start[1], small] + ([(10, 150, 50, 190, (0.50, -0.13), WHITE, {})] if cup_there else [])
        rep = tr.update(*_perception(rects))
        assert rep.ids[0] == neighbour
        assert [e["id"] for e in rep.events if e["event"] == "moved"] == [rolled]
        # held up, the small segment is not the cup (which rolled 10.8 cm); resting, it is
        assert (rep.ids[2] if cup_there else rep.ids[1]) == rolled


def test_a_hidden_objects_centroid_swinging_while_its_occluder_is_held_up_moves_nothing():
    """gen-1-000 (6 objects): cup1 stands 60-75 % hidden behind cup2; while cup2 was held up
    cup1's visible centroid lay 4.4 cm from where it was, and 4.2 cm back after the put-back:
    two "moved" events, the settings seen turned into evidence, and the planner LIFTed cup2
    again for a look it had just had. Only an occluder that moved between two frames taken
    with nothing held up makes a setting evidence."""
    front = (100, 60, 140, 120, (0.62, 0.0), WHITE, {})
    tr = Tracker(name="synthetic")
    rep = tr.update(*_perception([front, (60, 70, 99, 110, (0.51, 0.0), WHITE, {0: 30})]))
    fid, bid = rep.ids
    # held up: the back cup seen whole, its centroid 5 cm off
    rep = tr.update(*_perception([(50, 40, 110, 110, (0.51, 0.05), WHITE, {})]), held=fid)
    assert rep.lifted == fid and rep.ids == [bid]
    rep = tr.update(*_perception([front, (60, 70, 99, 110, (0.51, 0.0), WHITE, {0: 30})]))
    back = tr.world_model().object(bid)
    assert back.evidence == () and back.remembered([]) == "clean" and back.remembered([fid]) == "clean"
    # the front cup pushed 5 cm, seen so with nothing held: the setting with it is evidence
    rep = tr.update(*_perception([(100, 60, 140, 120, (0.62, 0.05), WHITE, {}),
                                  (60, 70, 99, 110, (0.51, 0.0), WHITE, {0: 20})]))
    back = tr.world_model().object(bid)
    assert [e.observed for e in back.evidence] == ["clean"] and back.remembered([]) == "clean"


def test_a_part_of_an_object_seen_past_the_arm_in_a_lifted_frame_is_not_the_object_moved():
    """gen-1-124 step 5 (13 objects): cup10 held up hid cup3 from the camera but for its
    straws' tops, a segment 12 cm from the cup's place; the cup was taken for moved there, and
    back after the put-back (two "moved" faults, though it never moved). Held
    up, an object whose place something nearer covers is hidden there, and a segment near it
    that the lift cannot have revealed (far from the held object's place) is a part of it. Seen
    past (the table behind its place), it has moved, as before."""
    from types import SimpleNamespace

    # a camera 1 m above (0.5, 0) looking straight down; image column u = x, row v = -y
    K = np.array([[200.0, 0, 100], [0, 200.0, 100], [0, 0, 1]])
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[:3, 3] = (0.5, 0.0, 1.0)
    start = [(90, 90, 110, 110, (0.50, 0.0), WHITE, {}), (150, 40, 170, 60, (0.80, 0.20), WHITE, {})]
    part = [(90, 60, 96, 70, (0.50, 0.12, 0.09), WHITE, {})]       # 12 cm off, 33 cm from the held cup
    for place_depth, covered in ((0.5, True), (1.0, False)):
        tr = Tracker(name="synthetic")
        cup, held = tr.update(*_perception(start)).ids
        p, f = _perception(part)
        depth = np.full((200, 200), 1.0)                             # the table, 1 m below
        depth[95:106, 95:106] = place_depth                          # the arm over the cup's place, or not
        frame = SimpleNamespace(rgb=f.rgb, K=K, X_WC=X, depth=depth)
        rep = tr.update(p, frame, held=held)
        assert rep.lifted == held
        moved = [e["id"] for e in rep.events if e["event"] == "moved"]
        if covered:
            assert moved == [] and rep.ids == [None] and rep.pieces == {0: cup}
            assert [e["id"] for e in rep.events if e["event"] in ("fragment", "hidden")] == [cup, cup]
            assert np.allclose(tr.tracks[cup].position[:2], (0.50, 0.0))
        else:
            assert moved == [cup] and rep.ids == [cup]
        assert sorted(tr.world_model().ids) == sorted([cup, held])        # no new object either way


def test_what_arrives_nearer_than_before_in_a_lifted_frame_is_the_arm_and_what_it_reveals_an_object():
    """gen-1-124 step 5 (13 objects): the arm's elbow, low beside the cup it held up, reached
    into the height band and became an object that "appeared" and "vanished" in one step. Held
    up, a new segment nearer than what the camera saw there with nothing held (the table) is
    the robot's; one farther than what was there (it was hidden behind the held cup) is an
    object the lift reveals, as before."""
    from types import SimpleNamespace

    start = [(90, 90, 110, 110, (0.50, 0.0), WHITE, {}), (150, 40, 170, 60, (0.80, 0.20), WHITE, {})]
    new = [(150, 40, 170, 60, (0.80, 0.20), WHITE, {}), (20, 20, 40, 40, (0.20, 0.30), (40, 40, 40), {})]
    for before, now, revealed in ((1.0, 0.8, False), (0.5, 0.6, True)):
        tr = Tracker(name="synthetic")
        p, f = _perception(start)
        depth = np.full((200, 200), 1.0, np.float32)                 # the table
        depth[20:41, 20:41] = before                                  # what the camera saw there
        held, other = tr.update(p, SimpleNamespace(rgb=f.rgb, depth=depth)).ids
        p, f = _perception(new)
        depth = np.full((200, 200), 1.0, np.float32)
        depth[20:41, 20:41] = now
        rep = tr.update(p, SimpleNamespace(rgb=f.rgb, depth=depth), held=held)
        assert rep.lifted == held and rep.ids[0] == other
        appeared = [e for e in rep.events if e["event"] == "appeared"]
        if revealed:
            assert len(appeared) == 1 and rep.ids[1] == appeared[0]["id"]
        else:
            assert appeared == [] and rep.ids[1] is None
            assert [e["event"] for e in rep.events if e["event"] == "arm"] == ["arm"]
            assert sorted(tr.world_model().ids) == sorted([held, other])
