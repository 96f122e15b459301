"""`DrakeWorld`: the simulated robot the planner acts through (docs/architecture.md).

One world = one episode: a fresh diagram, simulator and context, the objects settled on the
table, the arm in its home pose (out of the camera's view). `render()` gives RGB-D + label
frames; `execute()` runs a LIFT, WASH or FINISH as a physical top grasp and reports the
outcome that the physics produced.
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
    held: bool                 # the object was held off the table by the fingers at some point
    frame_lifted: Frame | None
    sim_s: float
    wall_s: float
    target: str | None = None  # the object nearest the target point (what the hand went for)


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
        frame = frame or self.render()
        label = next(k for k, v in self.label_to_object.items() if v == name)
        vs, us = np.nonzero((frame.label == label) & np.isfinite(frame.depth))
        if len(us) == 0:
            return None
        z = frame.depth[vs, us].astype(float)
        K = frame.K
        pc = np.stack([(us - K[0, 2]) * z / K[0, 0], (vs - K[1, 2]) * z / K[1, 1], z], axis=1)
        pw = pc @ frame.X_WC[:3, :3].T + frame.X_WC[:3, 3]
        return pw.mean(axis=0)

    # ------------------------------------------------------------------ actions

    def _arm_q(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context)[self._idx]

    def _run(self, waypoints: list[np.ndarray], durations: list[float]) -> str | None:
        """Track a joint trajectory through `waypoints` from the current command; returns a
        fault reason if the state diverges, else None."""
        from scene.controllers import smooth_trajectory
        start = self.h.command.hold
        traj = smooth_trajectory(self.time, [start] + waypoints, durations)
        self.h.command.set_trajectory(traj)
        try:
            self.simulator.AdvanceTo(traj.end_time())
        except RuntimeError as exc:  # solver failure = diverged physics
            return f"diverging state (simulator: {str(exc).splitlines()[0][:120]})"
        v = self.plant.GetVelocities(self.plant_context)
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > DIVERGE_V:
            return "diverging state (velocities out of bounds)"
        return None

    def _ik(self, p, q_seed, yaw=None):
        """IK on a separate arm-only plant (see ArmKinematics)."""
        if self._kin is None:
            from scene.controllers import ArmKinematics
            self._kin = ArmKinematics()
        q6 = self._kin.solve(p, q_seed, yaw=yaw)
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

    def execute(self, kind: str, target_xyz: np.ndarray | None = None, observe=None) -> ActionOutcome:
        """Run LIFT, WASH or FINISH with a top grasp at `target_xyz` (world, m): approach from
        above, descend, close the fingers, raise; LIFT holds the object up while `observe(frame)`
        is called and puts it back, WASH carries it over the dishwasher, lowers and releases it.
        Every fault (no IK solution, collisions, knocked or dropped objects, divergence) ends
        the action with ok=False and a reason; the arm then opens and returns home."""
        wall0, sim0 = time.perf_counter(), self.time
        kind = kind.upper()

        def done(ok, reason, held=False, frame=None, target=None):
            return ActionOutcome(ok=ok, reason=reason, held=held, frame_lifted=frame,
                                 sim_s=self.time - sim0, wall_s=time.perf_counter() - wall0, target=target)

        if kind == "FINISH":
            return done(True, "finished")
        if kind not in ("LIFT", "WASH"):
            raise ValueError(f"unknown action kind {kind!r}")
        try:
            t = np.asarray(target_xyz, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            t = np.empty(0)
        if target_xyz is None or t.shape != (3,) or not np.all(np.isfinite(t)):
            return done(False, f"no valid target point ({target_xyz!r})")
        target = self._nearest_object(t)
        before = self._poses()
        z_g = max(t[2] + GRASP_ABOVE_TARGET, GRASP_MIN_Z)
        away = t[:2] - self.h.X_WC[:2, 3]
        away /= max(np.linalg.norm(away), 1e-9)
        g = np.array([t[0] + CENTROID_BIAS * away[0], t[1] + CENTROID_BIAS * away[1], z_g])
        from scene.controllers import IKFailure
        from scene.diagram import DISHWASHER_XY
        q0 = self._arm_q()
        q0 = self._with_fingers(q0, FINGER_OPEN)
        # Hand yaw: the thumb (finger_1, on link_6's +y) faces the camera, so the pair of
        # fingers closes from behind; the camera-side bias of a point-cloud centroid then lies
        # along the thumb-pair axis, where closing the fingers re-centres the object.
        to_cam = self.h.X_WC[:2, 3] - t[:2]
        yaw = math.atan2(to_cam[1], to_cam[0]) - math.pi / 2
        try:
            q_pre = self._ik(g + [0, 0, APPROACH_HEIGHT], q0, yaw)
            q_mid = self._ik(g + [0, 0, APPROACH_HEIGHT / 2], q_pre, yaw)
            q_grasp = self._ik(g, q_mid, yaw)
            q_up = self._ik(g + [0, 0, LIFT_HEIGHT], q_grasp, yaw)
            q_put = self._ik(g + [0, 0, 0.005], q_grasp, yaw)
            if kind == "WASH":
                # Release spots: the four quarters of the dishwasher in turn (the robot
                # remembers where it put things); from the fifth on, one layer higher.
                slot, layer = self._washed % 4, self._washed // 4
                dx, dy = DISHWASHER_SLOTS[slot]
                dw = np.array([DISHWASHER_XY[0] + dx, DISHWASHER_XY[1] + dy, 0.0])
                over = dw + [0, 0, CARRY_Z]
                mid = (g + [0, 0, LIFT_HEIGHT] + over) / 2
                mid[2] = CARRY_Z
                q_via = self._ik(mid, q_up)
                q_over = self._ik(over, q_via)
                rel_z = 0.01 + RELEASE_ABOVE_FLOOR + z_g + RELEASE_LAYER * min(layer, 1)
                q_low = self._ik(dw + [0, 0, rel_z], q_over)
        except IKFailure as exc:
            return done(False, str(exc), target=target)

        fault = self._run([q_pre, q_mid, q_grasp], [T_APPROACH, T_DESCEND / 2, T_DESCEND / 2])
        if fault is None:
            fault = self._disturbed(before, exclude=None)
            if fault:
                fault = f"collision while descending: {fault}"
        if fault is None:
            miss = np.linalg.norm(self._grasp_point() - g)
            if miss > BLOCKED_M:
                fault = (f"collision while descending: the hand stopped {miss * 100:.0f} cm short of "
                         f"the grasp point")
        if fault is None:
            closed = self._with_fingers(q_grasp, FINGER_CLOSED)
            fault = self._run([closed], [T_CLOSE])
        held = False
        frame = None
        if fault is None:
            fault = self._run([self._with_fingers(q_up, FINGER_CLOSED)], [T_RAISE])
        if fault is None:
            held = target is not None and self._location(target, self._poses()[target]) == "hand"
            if not held:
                fault = "grasp failed: nothing held after raising"
            else:
                fault = self._disturbed(before, exclude=target)
        if fault is None and kind == "LIFT":
            fault = self._run([self._with_fingers(q_up, FINGER_CLOSED)], [T_HOLD])
            if fault is None and self._location(target, self._poses()[target]) != "hand":
                fault = f"dropped {target}"
            if fault is None:
                frame = self.render()
                if observe is not None:
                    observe(frame)
                # Lower to 5 mm above the start height, then open: the object settles back.
                fault = self._run([self._with_fingers(q_put, FINGER_CLOSED)], [T_RAISE])
            if fault is None:
                fault = self._run([self._with_fingers(q_put, FINGER_OPEN)], [T_OPEN])
        if fault is None and kind == "WASH":
            fault = self._run([self._with_fingers(q_via, FINGER_CLOSED), self._with_fingers(q_over, FINGER_CLOSED)],
                              [T_CARRY / 2, T_CARRY / 2])
            if fault is None and self._location(target, self._poses()[target]) != "hand":
                fault = f"dropped {target} while carrying"
            if fault is None:
                fault = self._run([self._with_fingers(q_low, FINGER_CLOSED)], [T_LOWER])
            if fault is None:
                fault = self._run([self._with_fingers(q_low, FINGER_OPEN)], [T_OPEN])
        # Retreat: open, straight up, home (also after a fault, unless the physics diverged).
        if fault is None or not fault.startswith("diverging"):
            qc = self._arm_q()
            qc = self._with_fingers(qc, FINGER_OPEN)
            try:
                gp = self._grasp_point()
                q_ret = self._ik(gp + [0, 0, 0.12], self._with_fingers(self.h.command.hold, FINGER_OPEN))
                back = self._run([self._with_fingers(self.h.command.hold, FINGER_OPEN), q_ret, self.home_q],
                                 [T_OPEN, T_RETREAT, T_HOME])
            except IKFailure:   # no straight retreat: open and go home in joint space
                back = self._run([qc, self.home_q], [T_OPEN, T_HOME])
            fault = fault or back
        if kind == "WASH" and held:
            self._washed += 1          # that spot is taken, whatever happened after the grasp
        if fault is None and kind == "WASH":
            loc = self._location(target, self._poses()[target])
            if loc != "dishwasher":
                fault = f"{target} ended on the {loc}, not in the dishwasher"
        if fault is None and kind == "LIFT":
            X0, X = before[target], self._poses()[target]
            moved = np.linalg.norm(X[:2, 3] - X0[:2, 3])
            if self._location(target, X) != "table":
                fault = f"{target} not back on the table"
            elif X[2, 2] < math.cos(math.radians(TIP_DEG)):
                fault = f"{target} fell over when put back"
            elif moved > 0.05:
                fault = f"{target} put back {moved * 100:.1f} cm away"
        if fault is None:
            fault2 = self._disturbed(before, exclude=target)
            if fault2:
                return done(False, fault2, held, frame, target)
        return done(fault is None, fault or ("lifted and put back" if kind == "LIFT" else "in the dishwasher"),
                    held, frame, target)

    # ------------------------------------------------------------------ Meshcat

    def publish_recording(self) -> None:
        """Stop recording and send the recorded animation to Meshcat (its live page gets the
        animation controls; `meshcat.StaticHtml()` then holds the whole run)."""
        if self.h.visualizer is not None:
            self.h.visualizer.StopRecording()
            self.h.visualizer.PublishRecording()
