"""What the hand felt (issue 24, item 3) without running the physics: the contact line from the
wrist's wrench (scene.motion.felt_contact) and when the environment forgets what was felt
(sessions/drake_env.py)."""

from types import SimpleNamespace

import numpy as np
import pytest

from scene.motion import FELT_RADIUS, FELT_STEP, HAND_RADIUS, felt_contact
from sessions.drake_env import FELT_CARRY_M, FELT_MOVED_M, DrakeEnvironment


class FakeRobot:
    """A wrist at `w` with the hand pointing straight down; `load(F_c, p_c)` applies a contact
    force F_c at p_c on the hand (the joint then carries its opposite)."""

    def __init__(self, w, grasp_point):
        self.w, self.gp = np.asarray(w, float), np.asarray(grasp_point, float)
        self.F, self.T = np.array([0.0, 0.0, 8.0]), np.array([0.01, -0.02, 0.0])   # the hand's own load

    def free(self):
        return self.F.copy(), self.T.copy(), self.w.copy()

    def load(self, F_c, p_c):
        F_c = np.asarray(F_c, float)
        self.F = self.F - F_c
        self.T = self.T - np.cross(np.asarray(p_c, float) - self.w, F_c)

    def wrist_wrench(self):
        return self.F.copy(), self.T.copy(), self.w.copy()

    def grasp_point(self):
        return self.gp.copy()


def plan_down():
    return SimpleNamespace(axis=np.array([0.0, 0.0, -1.0]), candidate="tilt 0 deg, turn +0 deg")


def _dist_to_segment(p, a, b):
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(a + t * (b - a) - p))


@pytest.mark.parametrize("F_c", [(0.0, 0.0, 80.0), (25.0, 14.0, 84.0), (-10.0, 5.0, 40.0)])
def test_the_felt_line_passes_through_the_contact(F_c):
    robot = FakeRobot([0.5, 0.1, 0.30], [0.5, 0.1, 0.16])
    free = robot.free()
    p_c = np.array([0.45, 0.07, 0.21])           # a straw under the palm's edge, 6 cm off the axis
    robot.load(F_c, p_c)
    felt = felt_contact(robot, plan_down(), free, 0.05)
    assert felt["localised"] and felt["force_n"] == pytest.approx(np.linalg.norm(F_c), abs=0.1)
    rings = felt["points"].reshape(-1, felt["ring"], 3)   # rings of FELT_RADIUS along the line
    centres = rings.mean(axis=1)
    ends = centres[[0, -1]]
    assert _dist_to_segment(p_c, *ends) < 1e-6
    assert np.allclose(np.linalg.norm(rings - centres[:, None], axis=2), FELT_RADIUS)
    steps = np.linalg.norm(np.diff(centres, axis=0), axis=1)      # FELT_STEP apart at most, evenly
    assert steps.max() <= FELT_STEP + 1e-9 and np.allclose(steps, steps[0])
    assert max(_dist_to_segment(c, *ends) for c in centres) < 1e-9
    # the stretch lies within the hand's length (wrist to past the open fingertips)
    assert ends[:, 2].max() <= 0.30 + 1e-6 and ends[:, 2].min() >= 0.16 - 0.03 - 1e-6
    assert "5 cm short" in felt["cause"]


def test_a_weak_touch_localises_nothing_and_the_whole_hand_front_is_felt():
    robot = FakeRobot([0.5, 0.1, 0.30], [0.5, 0.1, 0.16])
    free = robot.free()
    robot.load((0.0, 0.0, 2.0), (0.45, 0.07, 0.21))
    felt = felt_contact(robot, plan_down(), free, 0.03)
    assert not felt["localised"]
    radial = np.linalg.norm(felt["points"][:, :2] - [0.5, 0.1], axis=1)
    assert np.allclose(radial, HAND_RADIUS)


def _env_with_felt(objects):
    env = DrakeEnvironment.__new__(DrakeEnvironment)
    env._felt, env._felt_events, env.step_count, env._axes, env._centres = {}, [], 1, {}, {}
    world = SimpleNamespace(objects=[SimpleNamespace(id=i, centroid=c, on_table=True, kind="cup")
                                     for i, c in objects.items()])
    env._record_felt("obj2", {"points": np.zeros((16, 3))}, env._felt_scene("obj2", world))
    return env


def _world(objects, off_table=()):
    return SimpleNamespace(objects=[SimpleNamespace(id=i, centroid=c, on_table=i not in off_table, kind="cup")
                                    for i, c in objects.items()])


def test_what_was_felt_holds_while_the_scene_there_is_the_same():
    objs = {"obj1": (0.50, 0.0, 0.07), "obj2": (0.52, 0.12, 0.07), "obj3": (0.9, 0.3, 0.07)}
    env = _env_with_felt(objs)
    assert set(env._felt["obj2"][0]["scene"]) == {"obj1", "obj2"}        # obj3 is far: not part of it
    env._forget_felt(_world(dict(objs, obj3=(0.7, 0.3, 0.07))))          # far away: no matter
    assert "obj2" in env._felt and env._felt_events == []
    jitter = dict(objs, obj2=(0.52 + FELT_MOVED_M / 2, 0.12, 0.07))
    env._forget_felt(_world(jitter))
    assert "obj2" in env._felt
    env._forget_felt(_world(objs, off_table=("obj1",)))                  # a neighbour was washed
    assert "obj2" not in env._felt
    assert env._felt_events[0]["event"] == "felt-forgotten" and "obj1 left the table" in env._felt_events[0]["detail"]


def test_what_was_felt_moves_with_the_object_the_hand_pushed():
    """The straws' cup slides 3-4 cm under the pressing hand: the straws go with it."""
    objs = {"obj1": (0.50, 0.0, 0.07), "obj2": (0.52, 0.12, 0.07)}
    env = _env_with_felt(objs)
    env._forget_felt(_world(dict(objs, obj2=(0.50, 0.09, 0.07))))
    assert np.allclose(env._felt["obj2"][0]["points"], [-0.02, -0.03, 0.0])
    assert env._felt_events[0]["event"] == "felt-moved"
    env._forget_felt(_world(dict(objs, obj2=(0.50, 0.09, 0.07))))       # and then holds there
    assert np.allclose(env._felt["obj2"][0]["points"], [-0.02, -0.03, 0.0]) and env._felt_events == []


@pytest.mark.parametrize("kind, lying", [("toy", False), ("cup", True)])
def test_what_was_felt_on_a_toy_or_a_lying_cup_is_forgotten_when_it_is_pushed(kind, lying):
    """A lying cup or a toy has no straws: what the hand felt over its own extent was its body,
    which the camera showed in part. Pushed by the hand, it is seen elsewhere now: what was felt
    does not move with it (gen-1-000: moved with a pushed lying cup, it blocked every grasp of
    the cup, seen dirty, and the robot finished with it on the table)."""
    objs = {"obj1": (0.50, 0.0, 0.07), "obj2": (0.52, 0.12, 0.07)}
    env = _env_with_felt(objs)
    env._axes = {"obj2": np.array([1.0, 0.0, 0.0])} if lying else {}
    world = _world(dict(objs, obj2=(0.50, 0.09, 0.07)))
    for o in world.objects:
        o.kind = kind if o.id == "obj2" else "cup"
    env._forget_felt(world)
    assert "obj2" not in env._felt
    assert env._felt_events[0]["event"] == "felt-forgotten" and "its own body" in env._felt_events[0]["detail"]


def _looking_down(object_top=None):
    """A frame of a camera 1 m above (0.5, 0) looking straight down at the table (z = 0); with
    `object_top`, an object's top at that height covers (0.45..0.55, -0.05..0.05)."""
    K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    X_WC = np.eye(4)
    X_WC[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_WC[:3, 3] = [0.5, 0.0, 1.0]
    depth = np.ones((480, 640), np.float32)
    if object_top is not None:
        half = int(600 * 0.05 / (1 - object_top))
        depth[240 - half:240 + half, 320 - half:320 + half] = 1 - object_top
    return SimpleNamespace(depth=depth, K=K, X_WC=X_WC)


def test_the_felt_stretch_the_camera_sees_empty_is_left_out():
    """The contact line runs from the wrist (24 cm up) to the fingertips (3 cm); over an object
    whose top is 15 cm up, the camera sees the stretch above it empty: only the part at the
    object's height or below is kept."""
    from sessions.drake_env import felt_not_seen_free

    robot = FakeRobot([0.5, 0.0, 0.24], [0.5, 0.0, 0.06])
    free = robot.free()
    robot.load((0.0, 0.0, 60.0), (0.5, 0.0, 0.12))
    felt = felt_contact(robot, plan_down(), free, 0.02)
    rings = felt["points"].reshape(-1, felt["ring"], 3)
    kept, dropped = felt_not_seen_free(felt["points"], felt["ring"], _looking_down(object_top=0.15))
    z = kept.reshape(-1, felt["ring"], 3).mean(axis=1)[:, 2]
    assert dropped > 0 and len(z) + dropped == len(rings)
    assert z.min() == pytest.approx(rings[:, :, 2].min()) and 0.14 <= z.max() <= 0.17
    # nothing in view but the table: every ring seen empty, nothing says where the contact was
    same, none = felt_not_seen_free(felt["points"], felt["ring"], _looking_down())
    assert none == 0 and np.array_equal(same, felt["points"])


@pytest.mark.parametrize("change, why", [({"obj2": (0.52 + FELT_CARRY_M * 1.2, 0.12, 0.07)}, "it moved"),
                                         ({"obj1": (0.50, 0.07, 0.07)}, "obj1 moved"),
                                         ({"obj4": (0.55, 0.2, 0.07)}, "obj4 appeared near it")])
def test_what_was_felt_is_forgotten_when_the_scene_there_changes(change, why):
    objs = {"obj1": (0.50, 0.0, 0.07), "obj2": (0.52, 0.12, 0.07)}
    env = _env_with_felt(objs)
    env._forget_felt(_world(dict(objs, **change)))
    assert "obj2" not in env._felt and why in env._felt_events[0]["detail"]


def _cloud(x, y, r=0.04):
    """An upright cup's extent: its rim circle of radius r at (x, y), 9 cm high."""
    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.stack([x + r * np.cos(a), y + r * np.sin(a), np.full(16, 0.09)], axis=1)
    return np.vstack([ring, ring * [1, 1, 0]])


def test_a_neighbour_far_from_what_was_felt_is_not_its_cause():
    """gen-0-013 at its smallest: the hand stopped on a cup's own straws (the felt points are
    over the cup itself); washing a cup 18 cm away must not make the robot forget that and
    try the straws again. A neighbour whose extent reaches the felt points may have been it."""
    objs = {"obj1": (0.50, 0.0, 0.07), "obj2": (0.52, 0.12, 0.07), "obj3": (0.62, 0.19, 0.07)}
    env = DrakeEnvironment.__new__(DrakeEnvironment)
    env._felt, env._felt_events, env.step_count, env._axes, env._centres = {}, [], 0, {}, {}
    env._clouds = {"obj1": _cloud(0.50, 0.0), "obj2": _cloud(0.52, 0.12), "obj3": _cloud(0.62, 0.19)}
    world = SimpleNamespace(objects=[SimpleNamespace(id=i, centroid=c, on_table=True) for i, c in objs.items()])
    felt = np.array([[0.53, 0.13, 0.12], [0.54, 0.13, 0.30]])      # over obj2 itself, 6 cm from obj3's rim
    env._record_felt("obj2", {"points": felt}, env._felt_scene("obj2", world))
    assert set(env._felt["obj2"][0]["scene"]) == {"obj2"} and env._felt["obj2"][0]["step"] == 1
    env._forget_felt(_world(objs, off_table=("obj1",)))                 # obj1 washed: not what was felt
    assert "obj2" in env._felt and env._felt_events == []
    env._clouds["obj3"] = _cloud(0.58, 0.16)                            # obj3's extent reaches the felt points
    env._record_felt("obj2", {"points": felt}, env._felt_scene("obj2", world))
    assert set(env._felt["obj2"][1]["scene"]) == {"obj2", "obj3"}
    env._forget_felt(_world(dict(objs, obj3=(0.62, 0.25, 0.07)), off_table=("obj1",)))
    assert [f["step"] for f in env._felt["obj2"]] == [1]                # only the one obj3 may have caused
    assert "obj3 moved" in env._felt_events[0]["detail"]


def test_two_sensed_stops_at_one_object_make_it_known_infeasible():
    """After FELT_MAX_STOPS stops held at an object its grasp is not planned again: the reason
    names the steps, and no planner may choose it."""
    from planning.actions import Action
    from planning.model import legal_actions
    from planning.world import ObjectModel, WorldModel
    from sessions.drake_env import FELT_MAX_STOPS

    model = WorldModel("felt", (ObjectModel("obj1", centroid=(0.5, 0.0, 0.05)),
                                ObjectModel("obj2", centroid=(0.5, 0.12, 0.05))))
    planned = []
    env = DrakeEnvironment.__new__(DrakeEnvironment)
    env._felt, env._felt_events, env.step_count, env._clouds, env._axes, env._centres = {}, [], 3, {}, {}, {}
    env.tracker = SimpleNamespace(world_model=lambda: model, tracks={})
    env.sim = SimpleNamespace(plan_grasp=lambda c, clouds, exclude, felt, along=None:
                              planned.append((exclude, dict(felt))) or "plan")
    scene = {"obj1": np.array([0.5, 0.0]), "obj2": np.array([0.5, 0.12])}
    for step in range(FELT_MAX_STOPS):
        env.step_count = step * 2
        env._record_felt("obj2", {"points": np.array([[0.5, 0.12, 0.2]])}, scene)
    env._update_feasibility(None, None)
    assert [e for e, _ in planned] == ["obj1"]                          # obj2 not planned at all
    reason = env._world.object("obj2").infeasible
    assert reason.startswith(f"the hand was stopped short on {FELT_MAX_STOPS} approaches (steps 1, 3)")
    assert Action("WASH", "obj2") not in legal_actions(env._world)
    assert env._world.object("obj1").infeasible is None


def test_what_the_hand_felt_over_the_object_itself_is_its_own():
    """gen-1-005 (8 objects): the same straws stopped five descents on their cup; each LIFT
    between them moved the duck beside it (its extent within 5 cm of what was felt) or showed
    an object near it, and the robot forgot the straws and tried again. The hand's front was
    over the cup's own extent, nearer to it than to the duck's: a part of the cup itself,
    forgotten only when the cup moves."""
    objs = {"obj2": (0.56, 0.10, 0.07), "obj6": (0.52, 0.16, 0.04)}
    env = DrakeEnvironment.__new__(DrakeEnvironment)
    env._felt, env._felt_events, env.step_count, env._axes, env._centres = {}, [], 0, {}, {}
    disc = np.array([[0.56 + dx, 0.10 + dy, z] for dx in (-0.02, 0, 0.02) for dy in (-0.02, 0, 0.02) for z in (0, 0.09)])
    env._clouds = {"obj2": np.vstack([_cloud(0.56, 0.10), disc]), "obj6": _cloud(0.52, 0.16, r=0.035)}
    world = SimpleNamespace(objects=[SimpleNamespace(id=i, centroid=c, on_table=True) for i, c in objs.items()])
    felt = np.array([[0.562, 0.101, 0.098], [0.565, 0.104, 0.30]])     # the hand's front ring, its back
    env._record_felt("obj2", {"points": felt}, env._felt_scene("obj2", world))
    assert env._felt["obj2"][0]["own"] and set(env._felt["obj2"][0]["scene"]) == {"obj2"}
    env._forget_felt(_world(dict(objs, obj6=(0.67, 0.19, 0.04), obj9=(0.60, 0.15, 0.04))))
    assert "obj2" in env._felt and env._felt_events == []               # the duck moved, a toy appeared
    env._forget_felt(_world(dict(objs, obj2=(0.56 + FELT_CARRY_M * 1.2, 0.10, 0.07))))
    assert "obj2" not in env._felt and "it moved" in env._felt_events[0]["detail"]
    # the hand's front over the gap between them, nearer the duck: not the cup's own
    env._record_felt("obj2", {"points": felt - [0.03, -0.04, 0.0]}, env._felt_scene("obj2", world))
    assert not env._felt["obj2"][0]["own"] and "obj6" in env._felt["obj2"][0]["scene"]
