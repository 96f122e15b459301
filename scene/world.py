"""`DrakeWorld`: the simulated robot the planner acts through (docs/architecture.md).

A world is a station (scene/station.py: the diagram, simulator and context of one scenario)
reset to a seed, seen from two sides: `robot` (scene/robot.py: what the robot senses and
commands) and `truth` (scene/truth.py: what only the simulator knows). `render()` gives
RGB-D + label frames; `execute()` runs a LIFT, WASH or FINISH as a physical grasp chosen among
candidates before the arm moves (scene/grasping.py), steered through the robot's side alone
(scene/motion.py), and reports the outcome the physics produced, judged from the truth.
`reset(seed)` makes the same world serve another episode: bit for bit the world a fresh
`DrakeWorld(scenario, seed)` would be.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from scene.grasping import standard_planner
from scene.layout import TIP_DEG
from scene.motion import execute_action
from scene.pose_log import PoseLog
from scene.robot import Robot
from scene.scenario import Scenario
from scene.station import SETTLE_S, Station
from scene.truth import Truth
from scene.datatypes import ActionOutcome, Frame, ObjectTruth


class DrakeWorld:
    """The Drake world of one scenario and seed (architecture.md, "Drake world")."""

    def __init__(self, scenario: Scenario | str, seed: int = 0, meshcat=None, settle_s: float = SETTLE_S):
        """The world of `scenario` randomised by `seed` (scene.variation: object poses, friction,
        mass, camera pose, arm tracking, light) and seen through the scenario's camera model
        (`camera.noise`: scene.sensor's Kinect model, or exact images)."""
        self.station = Station(scenario, meshcat)
        self.scenario = self.station.scenario
        self.meshcat = meshcat
        self.robot = Robot(self.station)
        self.truth = Truth(self.station)
        self.robot_log = PoseLog(self.station, self.station.h.pose_logger)   # poses + joints on the sim clock
        self._grasp_planner = None
        self.reset(seed, settle_s)

    def reset(self, seed: int, settle_s: float = SETTLE_S, scenario: Scenario | None = None) -> None:
        """Start another episode in this world: the seed's randomised world, the arm at home,
        the robot's memory empty (scene/station.py, `Station.reset`); `scenario`: the world's
        scenario through another camera model or variation from now on (the same diagram)."""
        self.station.reset(seed, settle_s, scenario)
        self.scenario = self.station.scenario

    # ---- what sessions, benches and tests reach for ------------------------------------
    @property
    def seed(self) -> int:
        return self.station.seed

    @property
    def sample(self):
        """The seed's draw of the randomised world (scene.variation.WorldSample)."""
        return self.station.sample

    @property
    def sensor(self):
        return self.station.sensor

    @property
    def h(self):
        return self.station.h

    @property
    def plant(self):
        return self.station.plant

    @property
    def simulator(self):
        return self.station.simulator

    @property
    def context(self):
        return self.station.context

    @property
    def plant_context(self):
        return self.station.plant_context

    @property
    def label_to_object(self) -> dict[int, str]:
        return self.station.label_to_object

    @property
    def time(self) -> float:
        return self.station.time

    # ------------------------------------------------------------------ observation

    def render(self, noise: bool = True) -> Frame:
        """The camera frame now: through the scenario's sensor model (`camera.noise`), or the
        renderer's exact images with `noise=False` (ground truth, for tests and benchmarks),
        with the label image (ground truth). `X_WC` is the camera pose the robot believes in
        (the nominal one; a randomised world renders from a slightly different true pose,
        `self.sample.X_WC_true`)."""
        return self._labelled(self.robot.render(noise))

    def _labelled(self, frame: Frame) -> Frame:
        """The robot's `frame` with the renderer's label image of the same instant."""
        return dataclasses.replace(frame, label=self.truth.label_image())

    def ground_truth(self) -> list[ObjectTruth]:
        return self.truth.ground_truth()

    def object_centroid(self, name: str, frame: Frame | None = None) -> np.ndarray | None:
        """Centroid (world) of the object's visible points from the label and depth images:
        the stand-in for perception's centroid in tests. None when the object is not seen."""
        pw = self.object_points(name, frame)
        return None if pw is None else pw.mean(axis=0)

    def object_points(self, name: str, frame: Frame | None = None) -> np.ndarray | None:
        """The object's visible points (world, (N, 3)) from the label and depth images: the
        stand-in for perception's segment in tests and benches. None when not seen."""
        return self.truth.object_points(name, frame or self.render())

    # ------------------------------------------------------------------ actions

    @property
    def grasp_planner(self):
        """The robot's `scene.grasping.GraspPlanner` (built on first use; it keeps over resets:
        its caches depend on the arm and the camera only)."""
        if self._grasp_planner is None:
            self._grasp_planner = standard_planner(self.h.X_WC[:2, 3])
        return self._grasp_planner

    def plan_grasp(self, target_xyz, obstacles: dict | None = None, exclude: str | None = None,
                   felt: dict | None = None, along=None):
        """The best grasp candidate for `target_xyz` among the perceived `obstacles` (name ->
        (N, 3) points; `exclude` names the target's own) and what the hand `felt` on earlier
        attempts (name -> (N, 3) points, scene.motion.felt_contact), a `GraspPlan`, or
        `Infeasible(reason)`; the arm does not move. `along`: the line to close along (a
        perceived lying cup's axis, `GraspPlanner.plan`)."""
        return self.grasp_planner.plan(np.asarray(target_xyz, float), obstacles or {}, exclude=exclude, felt=felt,
                                       along=along)

    def execute(self, kind: str, target_xyz: np.ndarray | None = None, observe=None, *,
                obstacles: dict | None = None, plan=None, progress=None) -> ActionOutcome:
        """Run LIFT, WASH or FINISH at `target_xyz` (world, m; the perceived centroid).

        The grasp is `plan` (a `scene.grasping.GraspPlan`) or, when None, the best candidate
        among the perceived `obstacles` (name -> (N, 3) points of the other objects; None =
        none known). A grasp known infeasible is not attempted: `ok=False, infeasible=True`
        and the arm does not move. Otherwise approach, descend, close, lift; LIFT holds the
        object up while `observe(frame)` is called and puts it back, WASH carries it over the
        dishwasher, lowers and releases it (scene/motion.py, which steers through `robot`
        alone). `progress(MotionProgress)` is called at every phase start and every 0.25 s of
        simulated time. The outcome is the first fault in time - one the robot sensed (an
        empty hand, a blocked descent, divergence) or one the truth saw (a neighbour pushed or
        knocked over, the object not where it should end) - with ok=False, else success; after
        a fault the arm opens and returns home."""
        wall0, sim0 = time.perf_counter(), self.time
        kind = kind.upper()

        def outcome(ok, reason, **kw):
            return ActionOutcome(ok=ok, reason=reason, held=kw.pop("held", False), frame_lifted=kw.pop("frame", None),
                                 sim_s=self.time - sim0, wall_s=time.perf_counter() - wall0, **kw)

        if kind == "FINISH":
            return outcome(True, "finished")
        if kind not in ("LIFT", "WASH"):
            raise ValueError(f"unknown action kind {kind!r}")
        try:
            t = np.asarray(target_xyz, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            t = np.empty(0)
        if target_xyz is None or t.shape != (3,) or not np.all(np.isfinite(t)):
            return outcome(False, f"no valid target point ({target_xyz!r})", infeasible=True)

        referee = _Referee(self.truth, self.truth.nearest_object(t))
        lifted: list[Frame] = []

        def seen(frame):                   # the robot's observation frame, with its label image
            lifted.append(self._labelled(frame))
            if observe is not None:
                observe(lifted[-1])

        report = execute_action(self.robot, self.grasp_planner, kind, t, observe=seen, obstacles=obstacles,
                                plan=plan, progress=progress, checkpoint=referee.checkpoint, wall0=wall0)
        target = referee.target
        if report.infeasible:
            return outcome(False, report.fault, target=target, infeasible=True, grasp=report.grasp)
        fault, extra = referee.judge(kind, report.fault)
        frame = lifted[0] if lifted else None
        done = "in the dishwasher" if kind == "WASH" else \
            "lifted and put back" + (f", {report.note}" if report.note else "")
        if fault is not None and report.note:             # how it was put back, whatever the truth saw
            fault = f"{fault}; {report.note}"
        return outcome(fault is None, fault or done,
                       held=referee.held, frame=frame, target=target, grasp=report.grasp, hand=report.hand,
                       sensed=report.sensed, **extra)

    # ------------------------------------------------------------------ Meshcat

    def publish_recording(self) -> None:
        """Stop recording and send the recorded animation to Meshcat (its live page gets the
        animation controls; `meshcat.StaticHtml()` then holds the whole run)."""
        self.station.publish_recording()


class _Referee:
    """Judges one action from the simulator's truth, for the outcome (never for the motion):
    poses before, what the descent touched and disturbed, whether the target was held after
    the lift, and at the end where everything went."""

    def __init__(self, truth: Truth, target: str | None):
        self.truth = truth
        self.target = target
        self.before = truth.poses()
        self.held = False
        self.fault: str | None = None            # the first fault the truth saw during the motion
        self.collided: list = []
        self.home: tuple | None = None           # (time, poses) as the arm set off home

    def checkpoint(self, name: str, hand_holding: bool | None) -> None:
        t = self.truth
        if name == "descended":
            self.collided = t.arm_contacts(exclude=self.target)
            bad = t.disturbed(self.before, exclude=None)
            if bad and self.fault is None:
                self.fault = f"collision while descending: {bad}"
        elif name == "lifted":
            self.held = self.target is not None and t.location(self.target, t.poses()[self.target]) == "hand"
            if hand_holding and self.fault is None:
                self.fault = t.disturbed(self.before, exclude=self.target)
        elif name == "home":
            self.home = t.snapshot()

    def judge(self, kind: str, robot_fault: str | None) -> tuple[str | None, dict]:
        """(the action's fault or None, the outcome's truth fields), after the motion."""
        t, target, before = self.truth, self.target, self.before
        fault = self.fault or robot_fault
        extra = {"collided": self.collided, "left_table": t.left_table(before)}
        if fault is None and target is None and kind in ("WASH", "LIFT"):
            # the robot aimed where no object is (a track left where its object was lost):
            # nothing of the target's to judge, and nothing washed or lifted
            fault = "no object at the target point (none within 8 cm)"
        if fault is None and kind == "WASH":
            loc = t.location(target, t.poses()[target])
            if loc != "dishwasher":
                fault = f"{target} ended on the {loc}, not in the dishwasher"
        if fault is None and kind == "LIFT":
            X0, X = before[target], t.poses()[target]
            moved = np.linalg.norm(X[:2, 3] - X0[:2, 3])
            if t.location(target, X) != "table":
                fault = f"{target} not back on the table"
            elif X[:3, 2] @ X0[:3, 2] < math.cos(math.radians(TIP_DEG)):    # leans from how it stood (or lay)
                fault = f"{target} fell over when put back"
            elif moved > 0.05:
                fault = f"{target} put back {moved * 100:.1f} cm away"
        moving = t.still_moving(since=self.home)   # and moving on the mean while the arm went home
        if moving:
            extra["moving"] = moving
            note = "; ".join(f"{n} still moving ({v * 100:.0f} cm/s)" for n, v in moving.items())
            fault = f"{fault}; {note}" if fault else note
        if fault is None:
            fault = t.disturbed(before, exclude=target)
        return fault, extra
