"""`DrakeWorld`: the simulated robot the planner acts through (docs/architecture.md).

One world = one episode: a fresh diagram, simulator and context, the objects settled on the
table, the arm in its home pose (out of the camera's view). `render()` gives RGB-D + label
frames; `execute()` runs a LIFT, WASH or FINISH as a physical grasp chosen among candidates
before the arm moves (scene/grasping.py, scene/motion.py) and reports the outcome that the
physics produced.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from scene.scenario import CUP_HEIGHT, Scenario, load_scenario

SETTLE_S = 0.25                      # simulated time the objects get to settle at start

# Finger command values (rad): open, and "closed" = past any object so the torque saturates.
FINGER_OPEN = 0.3
FINGER_CLOSED = 1.5

# The grasp point (where the closed distal links press) goes this far above the target point:
# 0 = the paper's "close the fingers around the centroid". The camera sees an object's top
# and near side, so the centroid lies high: for a standing cup about 7.5 cm up (the tapered
# wall wedges it into the hand), for a cup lying on its side above its axis, where the squeeze
# pushes it down and out of the fingers - which is why lying cups are harder to grasp.
GRASP_ABOVE_TARGET = 0.0
# The camera sees only the near side of an object, so the centroid of its points lies about
# this far nearer the camera than the object's axis (1.9 cm measured for a cup seen from the
# default camera): the hand's axis goes this far behind the centroid, away from the camera.
CENTROID_BIAS = 0.018
GRASP_MIN_Z = 0.03                   # never command the fingertips below this height
APPROACH_HEIGHT = 0.14               # pre-grasp: this far above the grasp point
LIFT_HEIGHT = 0.20                   # LIFT raises the object this much (issue: 15-20 cm; 20 cm
                                     # clears the view of a cup standing 12 cm behind)
CARRY_Z = 0.30                       # grasp-point height while carrying to the dishwasher
DISHWASHER_SLOTS = ((0.045, 0.045), (-0.045, -0.045), (0.045, -0.045), (-0.045, 0.045))  # offsets (m)
RELEASE_LAYER = 0.10                 # each round of four releases goes this much higher
RELEASE_ABOVE_FLOOR = 0.025          # lower the object to this gap above the dishwasher floor

# Fault thresholds.
KNOCK_MOVE_M = 0.02                  # a neighbour moved more than this: knocked
TIP_DEG = 30.0                       # an object leaning more than this from its start: tipped
BLOCKED_M = 0.02                     # the hand ended the descent this far from its goal: blocked
DIVERGE_V = 200.0                    # any generalized velocity above this (m/s, rad/s): diverging

# Segment durations (s).
T_APPROACH, T_DESCEND, T_CLOSE, T_RAISE = 1.6, 1.0, 0.6, 0.9
T_CARRY, T_LOWER, T_OPEN, T_RETREAT, T_HOME = 1.6, 0.8, 0.4, 0.6, 1.4
T_HOLD = 0.3


@dataclasses.dataclass
class Frame:
    rgb: np.ndarray            # (H, W, 3) uint8
    depth: np.ndarray          # (H, W) float32 metres, inf where nothing returns
    label: np.ndarray          # (H, W) int32 ground truth: body index (see label_to_object)
    K: np.ndarray              # (3, 3)
    X_WC: np.ndarray           # (4, 4) camera pose in world
    time: float


@dataclasses.dataclass
class ActionOutcome:
    ok: bool
    reason: str
    held: bool                 # truth: the object was held off the table by the fingers at some point
    frame_lifted: Frame | None
    sim_s: float
    wall_s: float
    target: str | None = None  # truth: the object nearest the target point (what the hand went for)
    infeasible: bool = False   # known infeasible before moving: the arm did not move (reason says why)
    grasp: dict | None = None  # the chosen grasp candidate (GraspPlan.summary()) or why none passed
    hand: dict | None = None   # what the hand sensed: finger positions and verdicts (scene/motion.py)
    collided: list = dataclasses.field(default_factory=list)    # truth: objects the arm touched in the descent
    left_table: dict = dataclasses.field(default_factory=dict)  # truth: name -> {location, position}
    moving: dict = dataclasses.field(default_factory=dict)      # truth: name -> speed (m/s) at the end


@dataclasses.dataclass
class Progress:
    """One motion progress report (contract 2, docs/architecture.md): `phase` (scene.motion
    phases), `sim_time` (s, simulated), `wall_s` (s since the action started); `render()`
    renders the camera's RGB now (uint8 HxWx3, no perception, no sensor noise draw)."""

    phase: str
    sim_time: float
    wall_s: float
    _render: object = dataclasses.field(default=None, repr=False)

    def render(self) -> np.ndarray:
        return self._render()


@dataclasses.dataclass
class ObjectTruth:
    name: str
    kind: str
    dirty: bool
    pose: np.ndarray           # (4, 4) X_WO
    location: str              # 'table' | 'dishwasher' | 'floor' | 'hand'
    straws: bool = False
    lying: bool = False

    def to_json(self) -> dict:
        return {"name": self.name, "kind": self.kind, "dirty": self.dirty, "location": self.location,
                "position": [round(float(v), 4) for v in self.pose[:3, 3]],
                "upright": bool(self.pose[2, 2] > math.cos(math.radians(TIP_DEG))),
                "straws": self.straws, "lying": self.lying}


class DrakeWorld:
    """The Drake world of one scenario and seed (architecture.md, "Drake world")."""

    def __init__(self, scenario: Scenario | str, seed: int = 0, meshcat=None, settle_s: float = SETTLE_S):
        """The world of `scenario` randomised by `seed` (scene.variation: object poses, friction,
        mass, camera pose, arm tracking, light) and seen through the scenario's camera model
        (`camera.noise`: scene.sensor's Kinect model, or exact images)."""
        from pydrake.systems.analysis import Simulator

        from scene.controllers import arm_position_indices
        from scene.diagram import HOME_Q, build_diagram, object_pose
        from scene.sensor import make_sensor
        from scene.variation import sample_world

        if isinstance(scenario, str):
            scenario = load_scenario(scenario)
        self.scenario = scenario
        self.seed = int(seed)
        self.meshcat = meshcat
        self.sample = sample_world(scenario, self.seed)
        self.sensor = make_sensor(scenario.camera, self.seed)   # None: exact images
        self.h = build_diagram(scenario, meshcat, self.sample)
        self.plant = self.h.plant
        self.simulator = Simulator(self.h.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self._idx = arm_position_indices(self.plant, self.h.arm)
        self.home_q = np.concatenate([HOME_Q, np.full(3, FINGER_OPEN)])
        q = self.plant.GetPositions(self.plant_context, self.h.arm)
        q[:] = self.home_q + self.h.command.offset   # the arm starts where its offset puts it
        self.plant.SetPositions(self.plant_context, self.h.arm, q)
        self.h.command.set_hold(self.home_q)
        from pydrake.math import RigidTransform, RollPitchYaw
        for o in scenario.objects:
            X = object_pose(o)
            drawn = self.sample.object(o.name)
            dyaw = math.radians(drawn.dyaw_deg)
            X = RigidTransform(RollPitchYaw(0, 0, dyaw).ToRotationMatrix() @ X.rotation(),
                               X.translation() + np.array([drawn.dx, drawn.dy, 0.0]))
            self.plant.SetFreeBodyPose(self.plant_context, self.h.bodies[o.name], X)
        self.label_to_object: dict[int, str] = {int(b.index()): n for n, b in self.h.bodies.items()}
        self._kinds = {o.name: o for o in scenario.objects}
        self._kin = None                   # ArmKinematics, built on first use
        self._washed = 0                   # objects released over the dishwasher so far
        from scene.pose_log import PoseLog
        self.robot_log = PoseLog(self, self.h.pose_logger)   # poses + joints on the sim clock
        if meshcat is not None:
            # Record the whole episode (for --html) and keep publishing the poses live, so the
            # live page shows the scene as it is and as it moves.
            self.h.visualizer.StartRecording(set_transforms_while_recording=True)
        self.simulator.Initialize()
        if settle_s > 0:
            self.simulator.AdvanceTo(settle_s)
        self.start_poses = self._poses()

    # ------------------------------------------------------------------ observation

    @property
    def time(self) -> float:
        return self.context.get_time()

    def render(self, noise: bool = True) -> Frame:
        """The camera frame now: through the scenario's sensor model (`camera.noise`), or the
        renderer's exact images with `noise=False` (ground truth, for tests and benchmarks).
        `X_WC` is the camera pose the robot believes in (the nominal one; a randomised world
        renders from a slightly different true pose, `self.sample.X_WC_true`)."""
        cam = self.h.camera
        cc = cam.GetMyContextFromRoot(self.context)
        rgb = np.array(cam.color_image_output_port().Eval(cc).data[:, :, :3], dtype=np.uint8)
        depth = np.array(cam.depth_image_32F_output_port().Eval(cc).data[:, :, 0], dtype=np.float32)
        depth[~np.isfinite(depth) | (depth <= 0)] = np.inf
        label = np.array(cam.label_image_output_port().Eval(cc).data[:, :, 0], dtype=np.int32)
        if noise and self.sensor is not None:
            rgb, depth = self.sensor.apply(rgb, depth, self.h.K, self.time)
        return Frame(rgb=rgb, depth=depth, label=label, K=self.h.K.copy(), X_WC=self.h.X_WC.copy(),
                     time=self.time)

    def _poses(self) -> dict[str, np.ndarray]:
        return {n: self.plant.EvalBodyPoseInWorld(self.plant_context, b).GetAsMatrix4()
                for n, b in self.h.bodies.items()}

    def _grasp_point(self) -> np.ndarray:
        from scene.controllers import P_L6_GRASP
        l6 = self.plant.GetFrameByName("link_6", self.h.arm)
        return l6.CalcPoseInWorld(self.plant_context).multiply(P_L6_GRASP)

    def _location(self, name: str, X: np.ndarray) -> str:
        from scene.diagram import DISHWASHER_INNER, DISHWASHER_WALL, DISHWASHER_XY
        p = X[:3, 3]
        # Inside the box's footprint and below 2.5 wall heights (objects heap up in it).
        if (abs(p[0] - DISHWASHER_XY[0]) < DISHWASHER_INNER / 2 and abs(p[1] - DISHWASHER_XY[1]) < DISHWASHER_INNER / 2
                and p[2] < 2.5 * DISHWASHER_WALL and not self._touching_fingers(name)):
            return "dishwasher"
        if p[2] < -0.03 or not (-0.25 < p[0] < 1.15 and -0.8 < p[1] < 0.8):
            return "floor"
        if p[2] > 0.03 and np.linalg.norm(p - self._grasp_point()) < 0.12 and self._touching_fingers(name):
            return "hand"
        return "table"

    def _touching_fingers(self, name: str) -> bool:
        body = self.h.bodies[name]
        results = self.plant.get_contact_results_output_port().Eval(self.plant_context)
        fingers = {int(self.plant.GetBodyByName(f"finger_{i}{s}", self.h.arm).index())
                   for i in (1, 2, 3) for s in ("", "_tip")}
        n = 0
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if (a == int(body.index()) and b in fingers) or (b == int(body.index()) and a in fingers):
                n += 1
        return n >= 2

    def ground_truth(self) -> list[ObjectTruth]:
        out = []
        for n, X in self._poses().items():
            o = self._kinds[n]
            out.append(ObjectTruth(name=n, kind=o.kind if o.kind == "cup" else f"toy:{o.shape}", dirty=o.dirty,
                                   pose=X, location=self._location(n, X), straws=o.straws, lying=o.lying))
        return out

    def object_centroid(self, name: str, frame: Frame | None = None) -> np.ndarray | None:
        """Centroid (world) of the object's visible points from the label and depth images:
        the stand-in for perception's centroid in tests. None when the object is not seen."""
        pw = self.object_points(name, frame)
        return None if pw is None else pw.mean(axis=0)

    def object_points(self, name: str, frame: Frame | None = None) -> np.ndarray | None:
        """The object's visible points (world, (N, 3)) from the label and depth images: the
        stand-in for perception's segment in tests and `dishbot act`. None when not seen."""
        frame = frame or self.render()
        label = next(k for k, v in self.label_to_object.items() if v == name)
        vs, us = np.nonzero((frame.label == label) & np.isfinite(frame.depth))
        if len(us) == 0:
            return None
        z = frame.depth[vs, us].astype(float)
        K = frame.K
        pc = np.stack([(us - K[0, 2]) * z / K[0, 0], (vs - K[1, 2]) * z / K[1, 1], z], axis=1)
        return pc @ frame.X_WC[:3, :3].T + frame.X_WC[:3, 3]

    # ------------------------------------------------------------------ actions

    def _arm_q(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context)[self._idx]

    def _ik(self, p, q_seed, yaw=None):
        """IK on a separate arm-only plant (see ArmKinematics)."""
        q6 = self.grasp_planner.kin.solve(p, q_seed, yaw=yaw)
        return np.concatenate([q6, q_seed[6:]])

    def _with_fingers(self, q, f):
        q = q.copy()
        q[6:] = f
        return q

    def _nearest_object(self, p) -> str | None:
        best, bd = None, 0.08
        for n, X in self._poses().items():
            c = X[:3, 3].copy()
            if self._kinds[n].kind == "cup" and not self._kinds[n].lying:
                c[2] += CUP_HEIGHT / 2
            d = np.linalg.norm((c - p)[:2])
            if d < bd:
                best, bd = n, d
        return best

    def _disturbed(self, before: dict, exclude: str | None) -> str | None:
        now = self._poses()
        for n, X0 in before.items():
            if n == exclude or self._location(n, now[n]) == "dishwasher":
                continue
            X = now[n]
            moved = np.linalg.norm(X[:2, 3] - X0[:2, 3])
            lean = math.degrees(math.acos(np.clip(X[:3, 2] @ X0[:3, 2], -1, 1)))
            if lean > TIP_DEG:
                return f"knocked over {n}"
            if moved > KNOCK_MOVE_M:
                return f"pushed {n} {moved * 100:.0f} cm"
        return None

    def execute(self, kind: str, target_xyz: np.ndarray | None = None, observe=None, *,
                obstacles: dict | None = None, plan=None, progress=None) -> ActionOutcome:
        """Run LIFT, WASH or FINISH at `target_xyz` (world, m; the perceived centroid).

        The grasp is `plan` (a `scene.grasping.GraspPlan`) or, when None, the best candidate
        among the perceived `obstacles` (name -> (N, 3) points of the other objects; None =
        none known). A grasp known infeasible is not attempted: `ok=False, infeasible=True`
        and the arm does not move. Otherwise approach, descend, close, lift; LIFT holds the
        object up while `observe(frame)` is called and puts it back, WASH carries it over the
        dishwasher, lowers and releases it (scene/motion.py). `progress(Progress)` is called
        at every phase start and every 0.25 s of simulated time. Every fault (collisions,
        knocked or dropped objects, an empty hand, divergence) ends the action with ok=False
        and a reason; the arm then opens and returns home."""
        from scene.motion import execute_action

        return execute_action(self, kind, target_xyz, observe, obstacles=obstacles, plan=plan, progress=progress)

    @property
    def grasp_planner(self):
        """The world's `scene.grasping.GraspPlanner` (built on first use)."""
        gp = getattr(self, "_grasp_planner", None)
        if gp is None:
            from scene.grasping import GraspPlanner
            from scene.reach import DEFAULT_CAMERA_XY, shipped_map
            # the shipped reach map was measured for the default camera (it sets the centroid bias)
            same_camera = np.allclose(self.h.X_WC[:2, 3], DEFAULT_CAMERA_XY)
            gp = self._grasp_planner = GraspPlanner(self.home_q, self.h.X_WC[:2, 3], centroid_bias=CENTROID_BIAS,
                                                    min_z=GRASP_MIN_Z, finger_open=FINGER_OPEN,
                                                    reach_map=shipped_map() if same_camera else None)
        return gp

    def plan_grasp(self, target_xyz, obstacles: dict | None = None, exclude: str | None = None):
        """The best grasp candidate for `target_xyz` among the perceived `obstacles` (name ->
        (N, 3) points; `exclude` names the target's own), a `GraspPlan`, or
        `Infeasible(reason)`; the arm does not move."""
        return self.grasp_planner.plan(np.asarray(target_xyz, float), obstacles or {}, exclude=exclude)

    def _carry_waypoints(self, plan):
        """(via, over, release) joint waypoints of a WASH after `plan`'s lift, or a reason."""
        from scene.controllers import IKFailure
        from scene.diagram import DISHWASHER_XY
        # Release spots: the four quarters of the dishwasher in turn (the robot remembers where
        # it put things); from the fifth on, one layer higher. A tilted hand holds the object
        # tilted: release a little higher (its low side hangs lower).
        slot, layer = self._washed % 4, self._washed // 4
        dx, dy = DISHWASHER_SLOTS[slot]
        dw = np.array([DISHWASHER_XY[0] + dx, DISHWASHER_XY[1] + dy, 0.0])
        over = dw + [0, 0, CARRY_Z]
        g = plan.grasp_point
        mid = (g + [0, 0, LIFT_HEIGHT] + over) / 2
        mid[2] = CARRY_Z
        tilt = math.radians(plan.candidate.tilt_deg)
        rel_z = 0.01 + RELEASE_ABOVE_FLOOR + g[2] + RELEASE_LAYER * min(layer, 1) + 0.04 * math.sin(tilt)
        try:
            q_via = self._ik(mid, plan.q["up"])
            q_over = self._ik(over, q_via)
            q_low = self._ik(dw + [0, 0, rel_z], q_over)
        except IKFailure as exc:
            return f"carry to the dishwasher: {exc}"
        return q_via, q_over, q_low

    def _finger_q(self) -> np.ndarray:
        return self._arm_q()[6:]

    def _hand_reading(self) -> dict:
        """What the hand senses now: finger joint positions (rad); holding = not every finger
        has run past FINGER_EMPTY (a finger closing on nothing goes to its stop)."""
        from scene.motion import FINGER_EMPTY
        f = self._finger_q()
        return {"fingers_rad": [round(float(v), 3) for v in f], "holding": bool(np.any(f < FINGER_EMPTY)),
                "sim_time": round(self.time, 3)}

    def _wrist_load(self) -> float:
        """What the wrist senses now: the vertical force (N, world z) the arm carries at its
        last joint, the hand and whatever it holds, as a Jaco estimates it from its joint
        torque sensors (here the joint's reaction force)."""
        j = getattr(self, "_wrist_joint", None)
        if j is None:
            j = self._wrist_joint = next(self.plant.get_joint(i) for i in self.plant.GetJointIndices(self.h.arm)
                                         if self.plant.get_joint(i).child_body().name() == "link_6")
        F = self.plant.get_reaction_forces_output_port().Eval(self.plant_context)[int(j.index())]
        R = j.frame_on_child().CalcPoseInWorld(self.plant_context).rotation()
        return float(R.multiply(F.translational())[2])

    def _render_rgb(self) -> np.ndarray:
        """The camera's colour image now (uint8 HxWx3): no labels, depth or noise."""
        cam = self.h.camera
        cc = cam.GetMyContextFromRoot(self.context)
        return np.array(cam.color_image_output_port().Eval(cc).data[:, :, :3], dtype=np.uint8)

    def _arm_bodies(self) -> set:
        bodies = getattr(self, "_arm_body_idx", None)
        if bodies is None:
            bodies = self._arm_body_idx = {int(b) for b in self.plant.GetBodyIndices(self.h.arm)}
        return bodies

    def _arm_contacts(self, exclude: str | None = None) -> list[str]:
        """Truth (metrics): the scenario objects other than `exclude` the arm touches now."""
        arm = self._arm_bodies()
        names = {int(b.index()): n for n, b in self.h.bodies.items()}
        results = self.plant.get_contact_results_output_port().Eval(self.plant_context)
        out = set()
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            for x, y in ((a, b), (b, a)):
                if x in arm and y in names and names[y] != exclude:
                    out.add(names[y])
        return sorted(out)

    def _left_table(self, before: dict) -> dict:
        """Truth: objects on the table before that are now on the floor, with where they are."""
        out = {}
        now = self._poses()
        for n, X0 in before.items():
            if self._location(n, X0) == "table" and self._location(n, now[n]) == "floor":
                out[n] = {"location": "floor", "position": [round(float(v), 3) for v in now[n][:3, 3]]}
        return out

    def _still_moving(self) -> dict:
        """Truth: objects on the table still moving faster than STILL_V (m/s)."""
        from scene.motion import STILL_V
        out = {}
        for n, b in self.h.bodies.items():
            v = np.linalg.norm(self.plant.EvalBodySpatialVelocityInWorld(self.plant_context, b).translational())
            if v > STILL_V and self._location(n, self._poses()[n]) == "table":
                out[n] = round(float(v), 3)
        return out

    # ------------------------------------------------------------------ Meshcat

    def publish_recording(self) -> None:
        """Stop recording and send the recorded animation to Meshcat (its live page gets the
        animation controls; `meshcat.StaticHtml()` then holds the whole run)."""
        if self.h.visualizer is not None:
            self.h.visualizer.StopRecording()
            self.h.visualizer.PublishRecording()
