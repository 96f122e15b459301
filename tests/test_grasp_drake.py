"""Reach-aware grasping in the Drake world, end to end (slow): progress reports, the hand's
verdict, a blocked cup freed by washing its neighbour, a cup that leaves the table, objects
that stay put, and closed-loop episodes on cluttered scenes that never step into a knowably
infeasible action."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("pydrake")

from planning.actions import Action  # noqa: E402
from planning.model import legal_actions  # noqa: E402
from scene.scenario import parse_scenario  # noqa: E402
from sessions.drake_env import DrakeEnvironment  # noqa: E402

pytestmark = pytest.mark.slow

PHASES = ("approach", "descend", "close", "lift", "observe", "place", "carry", "release", "retreat", "home")


def scenario(*objects: str, name: str = "t"):
    return parse_scenario(f"name: {name}\nobjects:\n" + "".join(f"  - {o}\n" for o in objects), f"{name}.yaml")


def tracked(env, name):
    """The tracked id of a true object (nearest in the table plane)."""
    return next(t for t, n in env.track_truth().items() if n == name)


def test_progress_reports_every_phase_and_does_not_change_the_physics(drake_world):
    def run(with_progress):
        w = drake_world("isolated-cup", 1)
        events = []
        cb = events.append if with_progress else None
        out = w.execute("LIFT", w.object_centroid("cup1"), observe=lambda f: None, progress=cb)
        return out, events, w.plant.GetPositions(w.plant_context)

    out, events, q = run(True)
    out2, none, q2 = run(False)
    assert out.ok and out2.ok and none == []
    assert np.array_equal(q, q2)                                   # the same bits with or without
    phases = [e.phase for e in events]
    assert all(p in PHASES for p in phases)
    order = list(dict.fromkeys(phases))
    assert order == ["approach", "descend", "close", "lift", "observe", "place", "release", "retreat", "home"]
    times = [e.sim_time for e in events]
    assert all(b - a <= 0.25 + 1e-9 for a, b in zip(times, times[1:])) and times == sorted(times)
    assert events[-1].wall_s >= events[0].wall_s >= 0
    rgb = events[len(events) // 2].render()
    assert rgb.dtype == np.uint8 and rgb.shape == (480, 640, 3)


def test_the_hand_says_empty_when_the_fingers_close_on_nothing(drake_world):
    w = drake_world("isolated-cup", 0)
    out = w.execute("LIFT", np.array([0.40, 0.20, 0.05]))           # nothing there
    assert not out.ok and "closed on nothing" in out.reason
    assert out.hand["holding"] is False and min(out.hand["after_lift"]["fingers_rad"]) > 1.3
    out = w.execute("WASH", w.object_centroid("cup1"))
    assert out.ok and out.hand["holding"] is True
    assert max(out.hand["after_lift"]["fingers_rad"]) < 1.3


def test_blocked_cup_becomes_reachable_after_its_neighbour_is_washed(drake_world):
    """boxed-in in its randomised world (1 cm, 10 degrees, Kinect noise): the dirty cup is
    known infeasible, blocked by a neighbour it names; the operator washes the named blocker
    (in physics) until the re-check frees the cup, which is then washed. World seed 9: two
    blockers washed, the re-check naming the second after the first is gone (seed 0, which
    ran here too, needs three: the same case, one WASH longer)."""
    env = DrakeEnvironment(drake_world("boxed-in"), seed=9, steps=8)
    target = tracked(env, "target")
    w0 = env.world_model()
    assert w0.object(target).infeasible and w0.object(target).infeasible.startswith("blocked by")
    # asked anyway, the environment does not move the arm
    refused = env.execute(Action("WASH", target))
    assert refused.info["infeasible"] == w0.object(target).infeasible and refused.reward == 0.0
    assert refused.observation is None and env.world_model().object(target).grasp_failure == 0
    washed = []
    for _ in range(4):
        reason = env.world_model().object(target).infeasible
        if reason is None:
            break
        blocker = re.match(r"blocked by (\S+?):", reason).group(1)
        name = env.track_truth()[blocker]
        assert name in ("back_left", "back_right", "front_left", "front_right"), reason
        r = env.execute(Action("WASH", blocker))           # wash the named neighbour (operator's choice)
        assert r.grasp and name in r.info["washed"], r.info.get("fault")
        washed.append(name)
    assert washed and env.world_model().object(target).infeasible is None, washed    # re-checked: free now
    r = env.execute(Action("WASH", target))
    assert r.grasp and "target" in r.info["washed"], r.info.get("fault")
    assert r.info["grasp"]["clearance_m"] >= 0.005


def test_out_of_reach_object_is_known_infeasible_and_far_corners_need_a_tilted_hand():
    env = DrakeEnvironment("corner-cups", seed=0, steps=3)
    world = env.world_model()
    beyond = tracked(env, "beyond")                           # `reachable: false` in the scenario
    assert world.object(beyond).infeasible.startswith("out of reach"), world.object(beyond)
    assert Action("WASH", beyond) not in legal_actions(world)
    far = tracked(env, "far_right")
    assert world.object(far).infeasible is None
    assert env._plans[far].candidate.tilt_deg == 30.0
    r = env.execute(Action("WASH", far))
    assert r.grasp and "far_right" in r.info["washed"], r.info.get("fault")
    assert r.info["grasp"]["tilt_deg"] == 30.0


def test_a_cup_that_slides_off_the_table_is_reported_with_where_it_went():
    from scene.perception.tracker import Tracker  # noqa: F401 - the tracker records the events
    sc = scenario("{name: slippery, kind: cup, x: 0.6, y: -0.2, dirty: true, friction: 0.05}")
    env = DrakeEnvironment(sc, seed=0, steps=3)
    w = env.sim
    body = w.h.bodies["slippery"]
    from pydrake.multibody.math import SpatialVelocity
    # a push towards the table's side edge (y = -0.8): on friction 0.05 it slides off
    w.plant.SetFreeBodySpatialVelocity(w.plant_context, body, SpatialVelocity([0, 0, 0], [0.0, -1.4, 0.0]))
    tid = tracked(env, "slippery")
    r = env.execute(Action("LIFT", tid))
    truth = {o["name"]: o for o in r.info["truth"]}
    assert truth["slippery"]["location"] == "floor"
    assert "slippery" in r.info["left_table"] and r.info["left_table"]["slippery"]["location"] == "floor"
    assert "left the table" in r.info["fault"] and tid in r.info["fault"]
    events = {e["event"] for e in r.info["events"]}
    assert events & {"vanished", "lost"}
    assert r.grasp is False and tid not in env.world_model().ids


@pytest.mark.parametrize("seed", [0, 4])
def test_put_back_toys_stay_put_in_randomised_worlds(seed, drake_world):
    """The randomised world (scene/variation.py: 1 cm, 10 degrees, friction and mass, arm
    gains). Before the put-down sensed the table (seeds 0 and 4), the duck, slipped down in
    the hand, was pushed into the table, a fingertip jammed under its head and the retreat
    dragged it over: "fell over when put back; duck still moving". (Seed 3, which passed
    then too, ran here as well; so did the duck alone, seed 0, for the put-down's stop on
    contact, which both worlds here show.)"""
    sc = scenario("{name: duck, kind: toy, shape: duck, x: 0.52, y: 0.0}",
                  "{name: lying, kind: cup, x: 0.48, y: 0.15, lying: true, yaw_deg: 90}")
    assert sc.variation.object_position_m == 0.01 and sc.variation.friction_fraction > 0
    for name in ("duck", "lying"):
        w = drake_world(sc, seed)
        X0 = {t.name: t.pose for t in w.ground_truth()}
        out = w.execute("LIFT", w.object_centroid(name), observe=lambda f: None)
        assert out.ok and not out.moving, (name, out.reason)           # nothing still moving at the end
        if name == "duck":
            # the wrist senses the table take it: the hand stops above the put pose (the duck
            # slipped down in the hand, 1.8 and 2.3 cm here), not pushing it in
            put = out.hand["put_down"]
            assert put["stopped_on_contact"], out.hand
            assert put["grasp_point_dz_m"] > 0.005 and put["load_n"] < put["held_load_n"] - 6.0, put
        assert max(out.hand["after_release"]["fingers_rad"]) < 0.6, out.hand   # every finger opened
        w.simulator.AdvanceTo(w.time + 1.0)
        X = {t.name: t.pose for t in w.ground_truth()}
        assert np.linalg.norm(X[name][:2, 3] - X0[name][:2, 3]) < 0.05, (name, out.reason)
        assert X[name][:3, 2] @ X0[name][:3, 2] > np.cos(np.radians(20)), name   # stands (lies) as before


@pytest.mark.parametrize("seed", [3, 8])
def test_a_lying_cup_is_grasped_along_its_axis_and_put_back_as_it_lay(seed, drake_world):
    """`python -m scripts.put_back --cases lying` (a lying cup alone, yaw 18 degrees x seed,
    randomised world), seeds 3 and 8, through perception as sessions/drake_env.py plans: squeezed
    across its round wall (the family's first turn), 2 cm above its axis, the cup rolled in the
    hand during the lift and was put down turned 71 degrees (its axis 28) and 23 degrees, still
    rolling ("cup1 still moving"). Closing along its perceived axis, on its bottom and its rim,
    it lies as it lay."""
    from scene.grasp_bench import perceived_target
    from scene.grasping import ALONG_TOL_DEG, closing_line

    sc = scenario(f"{{name: cup1, kind: cup, x: 0.50, y: 0.0, lying: true, yaw_deg: {18 * seed}}}",
                  name=f"lying{seed}")
    w = drake_world(sc, seed)
    X0 = w.ground_truth()[0].pose
    point, obstacles, _, tid, along = perceived_target(w, w.render(), "cup1")
    a0 = X0[:2, 2] / np.linalg.norm(X0[:2, 2])
    assert along is not None and abs(along @ a0) > np.cos(np.radians(10))      # the axis as perceived
    plan = w.plan_grasp(point, obstacles, exclude=tid, along=along)
    line = closing_line(plan.grasp_point[:2], w.grasp_planner.camera_xy, plan.candidate)
    assert abs(line @ along) >= np.cos(np.radians(ALONG_TOL_DEG)), plan.candidate
    out = w.execute("LIFT", point, plan=plan, observe=lambda f: None)
    assert out.ok and not out.moving, out.reason
    w.simulator.AdvanceTo(w.time + 1.0)
    X = w.ground_truth()[0].pose
    turned = np.degrees(np.arccos(np.clip((np.trace(X0[:3, :3].T @ X[:3, :3]) - 1) / 2, -1, 1)))
    assert np.linalg.norm(X[:2, 3] - X0[:2, 3]) < 0.02 and turned < 10, (X[:3, 3], turned)


def test_a_put_down_that_meets_a_neighbour_above_the_table_comes_down_beside_it(drake_world):
    """While the hand holds a cup up (LIFT's observe), a second cup is moved to stand 6.5 cm
    from where the first was picked, under the held cup's edge (as a neighbour in clutter is
    under a held cup that shifted in the hand). The put-down meets its rim 10 cm above the put
    pose: before, the hand opened there and the cup fell over ("cup1 fell over when put back").
    A contact that high is not the table: the hand backs up, moves 3 cm away from where the
    wrist felt it and comes down again; the cup stands on the table beside the neighbour, and
    the outcome says where it was put (docs/drake-world.md, "Putting an object back")."""
    from pydrake.math import RigidTransform, RotationMatrix

    from scene.grasp_bench import perceived_target
    from scene.motion import PUT_HIGH_M

    sc = scenario("{name: cup1, kind: cup, x: 0.50, y: 0.0}", "{name: cup2, kind: cup, x: 0.40, y: 0.22}",
                  name="moved-in")
    w = drake_world(sc, 0)
    X0 = {t.name: t.pose for t in w.ground_truth()}
    point, obstacles, _, tid, along = perceived_target(w, w.render(), "cup1")
    plan = w.plan_grasp(point, obstacles, exclude=tid, along=along)
    st = w.station

    def move_in(frame):                  # the neighbour arrives while cup1 is held up
        X = RigidTransform(RotationMatrix(X0["cup1"][:3, :3]), X0["cup1"][:3, 3] + [0.0, 0.065, 0.0])
        st.plant.SetFreeBodyPose(st.plant_context, st.h.bodies["cup2"], X)

    out = w.execute("LIFT", point, plan=plan, observe=move_in)
    w.simulator.AdvanceTo(w.time + 1.0)
    X = {t.name: t.pose for t in w.ground_truth()}
    tries = out.hand["put_down"]["tries"]
    assert tries[0]["grasp_point_dz_m"] > PUT_HIGH_M and tries[-1]["grasp_point_dz_m"] < PUT_HIGH_M, tries
    assert "beside where it was picked" in out.reason, out.reason       # ("pushed cup2": the move-in)
    for name in ("cup1", "cup2"):
        assert X[name][2, 2] > np.cos(np.radians(10)) and abs(X[name][2, 3]) < 0.01, name     # standing, on the table
    assert np.linalg.norm(X["cup1"][:2, 3] - X0["cup1"][:2, 3]) < 0.05
    assert np.linalg.norm(X["cup1"][:2, 3] - X["cup2"][:2, 3]) > 0.075                       # beside, not on it


def test_a_duck_is_grasped_by_its_neck_and_put_back_standing(drake_world):
    """gen-1-000's duck (`dishbot scenes generate --seed 1`, scene 0) alone, in that scene's
    world (its camera, the world seed of its run) and grasped as that run's planner did, with
    the hand turned -90 degrees. At its centroid's height (5 cm) the fingers pressed the body
    sphere's upper half: the duck slipped and turned in the hand, the put-down met the table
    3.5 cm above the put pose and released it tilted - "toy3 fell over when put back" (4 of 8
    duck LIFTs of generated scenes). Grasped by its neck (`grasp_target`), it stands."""
    from planning.seeds import child_seeds
    from scene.grasping import Candidate, grasp_target

    sc = parse_scenario("name: duck1\nseed: 558555015\n"
                        "camera: {position: [1.1384, -0.2167, 0.2623], target: [0.5165, 0.0721, 0.0]}\n"
                        "objects:\n  - {name: toy3, kind: toy, shape: duck, x: 0.5635, y: -0.0719, yaw_deg: 10.3}\n",
                        "duck1.yaml")
    w = drake_world(sc, int(child_seeds(sc.seed)[0]))
    X0 = w.ground_truth()[0].pose
    target = grasp_target(w.object_centroid("toy3"), "duck")
    assert target[2] == pytest.approx(0.055)                       # the neck sphere's equator
    planner = w.grasp_planner
    family, planner.candidates = planner.candidates, (Candidate(0.0, -90.0),)
    try:
        plan = w.plan_grasp(target)
    finally:
        planner.candidates = family
    out = w.execute("LIFT", target, observe=lambda f: None, plan=plan)
    assert out.ok and not out.moving, out.reason
    assert out.hand["put_down"]["grasp_point_dz_m"] < 0.02, out.hand   # it did not slip far
    w.simulator.AdvanceTo(w.time + 1.0)
    X = w.ground_truth()[0].pose
    assert X[:3, 2] @ X0[:3, 2] > np.cos(np.radians(10)) and np.linalg.norm(X[:2, 3] - X0[:2, 3]) < 0.05


@pytest.fixture(scope="module")
def clutter_run(drake_world):
    """`dishbot run clutter-10 --auto --seed 0` with the default planner (horizon 2): its first
    three steps wash cup5, cup7 and cup8; then the operator lifts the tower. One episode for the
    two tests below (each ran these three WASHes in the same world before)."""
    from sessions.setup import open_episode

    episode = open_episode(env="drake", source="clutter-10", planner="pomdp", params={"horizon": 2},
                           seed=0, steps=5, record=None, world=drake_world("clutter-10"))
    with episode:
        env = episode.env
        start = {"blocked_seen": any(o.infeasible for o in episode.world.objects), "tracked": env.track_truth()}
        planned = [episode.step() for _ in range(3)]
        start["back_right"] = tracked(env, "back_right")
        lift = episode.step(Action("LIFT", tracked(env, "tower")), chooser="operator")
    return start, planned, lift


def test_closed_loop_on_clutter_never_steps_into_a_knowably_infeasible_action(clutter_run):
    """The pre-check against the physics, in a closed loop of the default planner. (That no
    planner chooses a known infeasible action is tests/test_feasibility.py's, for every planner;
    `heuristic` ran here too, but took the same actions on clutter-10 seed 0 - `dishbot run
    clutter-10 --auto --planner heuristic --horizon 2 --steps 4 --seed 0` - so the same Drake
    episode twice.)"""
    start, planned, _ = clutter_run
    assert start["blocked_seen"]                          # the scene has a known-infeasible cup
    for r in planned:
        before = {o["id"]: o for o in r.world_before["objects"]}
        assert r.chooser == "planner" and r.action.kind != "FINISH", r.summary_line()
        assert "infeasible" not in before[r.action.target], r.summary_line()
        assert "infeasible" not in r.info, r.summary_line()
        out = r.info["outcome"]
        # no attempt the pre-check could have known: no IK failure, the arm touched no object
        # the robot had perceived as separate from the target (objects merged with the
        # target by perception's merge rule are beyond the check), none pushed over
        assert out["collided_tracked"] == [] and "no IK solution" not in out["reason"], r.summary_line()
        pushed = re.match(r"collision while descending: (?:pushed|knocked over) (\S+)", out["reason"])
        assert not pushed or pushed.group(1) not in out["tracked_separately"], r.summary_line()


def test_low_friction_washes_that_slip_are_not_believed_washed():
    """Issue 11's case: on friction 0.05 the cups slip out of the fingers. The hand senses it,
    so no WASH is a success the simulator does not confirm, no cup is believed in the
    dishwasher unless it is, and a cup that went missing is a fault."""
    from sessions.setup import open_episode

    episode = open_episode(env="drake", source="low-friction", planner="pomdp", params={"horizon": 2},
                           seed=0, steps=3, record=None)
    with episode:
        episode.run_auto()
    attempts = [r for r in episode.records if r.action.kind == "WASH"]
    assert attempts
    for r in attempts:
        truth = {o["name"]: o["location"] for o in r.info["truth"]}
        hand_target = r.info["outcome"]["hand_target"]
        assert r.grasp == bool(r.info["hand"]["holding"] and truth.get(hand_target) == "dishwasher"), r.summary_line()
        if not r.grasp and truth.get(hand_target) != "table":
            assert r.fault, r.summary_line()                     # where it went is reported
    # the robot believes in the dishwasher exactly what the WASHes the simulator confirmed put there
    believed = {o.id for o in episode.world.objects if o.location == "dishwasher"}
    assert believed == {r.action.target for r in attempts if r.grasp}, believed


def test_a_descent_the_straws_stop_is_felt_and_not_tried_again_the_same_way(monkeypatch):
    """Issue 24, item 3, at its smallest: one cup with straws. Seen, its straws are an obstacle
    of its own grasp: every top grasp's palm comes down on them, so the cup is known infeasible
    before the arm moves, "blocked by its own straws". Unseen (perception misses a cup's straws
    in 10 of the 94 straws cups tracked on the 200 generated bench frames; here its straw
    finder is switched off), the palm lands on them; the wrist's wrench says where; the failure
    is shown but not counted, and the next grasp of the cup keeps clear of what was felt - here
    no candidate does, so it is known infeasible and no planner chooses it."""
    from scene.perception import shape

    sc = scenario("{name: straws, kind: cup, x: 0.52, y: 0.12, dirty: true, straws: true}")
    env = DrakeEnvironment(sc, seed=0, steps=3)
    tid = tracked(env, "straws")
    cup = env.world_model().object(tid)
    assert cup.infeasible is not None and cup.infeasible.startswith("blocked by its own straws")
    assert Action("WASH", tid) not in legal_actions(env.world_model())
    r = env.execute(Action("WASH", tid))
    assert r.info["infeasible"] == cup.infeasible and r.grasp is None      # the arm did not move

    monkeypatch.setattr(shape, "_add_straws", lambda out, frame, z0: None)
    env = DrakeEnvironment(sc, seed=0, steps=3)
    tid = tracked(env, "straws")
    first = env._plans[tid].candidate
    r = env.execute(Action("WASH", tid))
    assert r.grasp is False and "stopped" in r.info["fault"]
    sensed = r.info["sensed"]
    assert sensed["localised"] and sensed["force_n"] > 20 and "short" in sensed["cause"]
    failed = [e for e in r.info["events"] if e["event"] == "grasp-failed"]
    assert failed and failed[0]["sensed"] == sensed["cause"]
    cup = env.world_model().object(tid)
    assert (cup.grasp_success, cup.grasp_failure) == (0, 0)          # not the chance the counts estimate
    if cup.infeasible is None:                                       # another candidate avoids it
        assert env._plans[tid].candidate != first
    else:
        assert cup.infeasible.startswith("blocked by what the hand felt in step 1")
        assert Action("WASH", tid) not in legal_actions(env.world_model())


def test_a_cup_beside_the_held_one_keeps_its_id_through_a_lift():
    """Issue 24, item 4: in clutter-10 (seed 0) the LIFT of the cup behind the tower holds it up
    beside the back row; perception does not segment back_right apart in that frame. It was
    'vanished' and came back as a new id (its memory restarted); the camera still sees
    something where it was, so it is hidden, and keeps its id."""
    env = DrakeEnvironment("clutter-10", seed=0, steps=3)
    before = env.track_truth()
    right = next(t for t, n in before.items() if n == "back_right")
    r = env.execute(Action("LIFT", tracked(env, "behind_tower")))
    assert not [e for e in r.info["events"] if e["event"] in ("vanished", "appeared")], r.info["fault"]
    assert r.info["tracked"].get(right) == "back_right"
    assert {n: t for t, n in r.info["tracked"].items()} == {n: t for t, n in before.items()}


def test_a_cup_cut_in_two_in_a_lift_frame_keeps_one_id(clutter_run):
    """Issue 24, item 4: `dishbot run clutter-10 --auto --seed 0` washes cup5, cup7 and cup8,
    then lifts the tower: in the frame taken while it is held up the tower and the arm cut
    back_right in two (467 and 307 pixels, neither a small fragment of a neighbour). The track
    took the nearer piece and the other became 'obj11 appeared', hidden behind back_right for
    the rest of the episode (two ids for one cup). It is a piece of back_right now, and the
    tracked objects stay one per cup."""
    start, planned, r = clutter_run
    before = start["tracked"]
    for rec, name in zip(planned, ("cup5", "cup7", "cup8")):
        assert before[rec.action.target] == name and rec.action.kind == "WASH", rec.summary_line()
        assert rec.grasp and name in rec.info["washed"], rec.fault
    right = start["back_right"]
    assert r.grasp, r.fault
    events = r.info["events"]
    assert not [e for e in events if e["event"] in ("appeared", "vanished")], r.fault
    assert any(e["event"] == "fragment" and e["id"] == right for e in events), events
    names = [n for n in r.info["tracked"].values()]
    assert len(names) == len(set(names)) and r.info["tracked"].get(right) == "back_right"
    assert set(r.info["tracked"]) <= set(before)                   # no new id for anyone
