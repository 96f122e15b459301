"""The robot's side of the station: what a real Jaco with a Kinect senses, and what it commands.

`Robot(station)` reads the arm's joint encoders (`joints`, `fingers`), the wrist's load (from the
joint torque sensors: `wrist_load`), where its own kinematics put the grasp point
(`grasp_point`), the camera's images (`render`: colour and depth, no label image), and the
clock; it commands joint trajectories or a hold through the joint command source (state in the
Context, scene/command.py) and lets time pass. It never reads the simulator's truth - object
poses, contacts, labels (scene/truth.py) - and scene/motion.py steers the arm through it
alone (tests/test_architecture.py checks that motion never imports the truth).
"""

from __future__ import annotations

import numpy as np

from scene.controllers import grasp_point_of
from scene.datatypes import Frame


class Robot:
    def __init__(self, station):
        self._s = station
        h = station.h
        self._command = h.command
        self.K = h.K                 # the camera's intrinsics and nominal (calibrated) pose
        self.X_WC = h.X_WC
        self._wrist_joint = next(station.plant.get_joint(i) for i in station.plant.GetJointIndices(h.arm)
                                 if station.plant.get_joint(i).child_body().name() == "link_6")

    @property
    def time(self) -> float:
        return self._s.time

    # ---- sensing ----------------------------------------------------------------------
    def joints(self) -> np.ndarray:
        """The 9 arm and finger joint positions (rad, actuator order): the encoders."""
        return self._s.plant.GetPositions(self._s.plant_context)[self._s.arm_idx]

    def fingers(self) -> np.ndarray:
        return self.joints()[6:]

    def grasp_point(self) -> np.ndarray:
        """Where the grasp point is, from the arm's joints and its kinematics (world, m)."""
        return grasp_point_of(self._s.plant, self._s.plant_context, self._s.h.arm)

    def wrist_load(self) -> float:
        """The vertical force (N, world z) the arm carries at its last joint - the hand and
        whatever it holds - as a Jaco estimates it from its joint torque sensors (here the
        joint's reaction force)."""
        return float(self.wrist_wrench()[0][2])

    def wrist_wrench(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(force (3,), torque (3,), point (3,)), world frame: what the arm's last joint carries
        - the hand, what it holds and what pushes on it - as a Jaco estimates its end-effector
        wrench from its joint torque sensors (here the joint's reaction wrench), the torque
        about `point`, the wrist joint's centre. The reaction holds no torque about the
        joint's own axis (the hand's axis: that is the joint's motor torque), so the torque's
        component along the hand's axis is not measured."""
        plant, ctx, j = self._s.plant, self._s.plant_context, self._wrist_joint
        F = plant.get_reaction_forces_output_port().Eval(ctx)[int(j.index())]
        X = j.frame_on_child().CalcPoseInWorld(ctx)
        R = X.rotation()
        return (np.asarray(R.multiply(F.translational()), float), np.asarray(R.multiply(F.rotational()), float),
                np.asarray(X.translation(), float))

    def render(self, noise: bool = True) -> Frame:
        """The camera frame now, as the robot gets it (`label` None: no ground truth)."""
        rgb, depth = self._s.camera_images(noise)
        return Frame(rgb=rgb, depth=depth, label=None, K=self.K.copy(), X_WC=self.X_WC.copy(), time=self.time)

    def render_rgb(self) -> np.ndarray:
        """The camera's colour image now (uint8 HxWx3): no depth, no noise."""
        return self._s.camera_rgb()

    def fault(self) -> str | None:
        """The arm driver's fault, if any. In simulation: the simulation stopped being
        physical (the stand-in for a real driver's emergency stop)."""
        return self._s.diverged()

    # ---- commanding ---------------------------------------------------------------------
    def _ctx(self):
        return self._command.GetMyMutableContextFromRoot(self._s.context)

    def commanded(self) -> np.ndarray:
        """The 9 positions the arm holds when its current trajectory has ended."""
        return self._command.command(self._ctx()).hold

    def track(self, traj) -> None:
        """Track the joint trajectory `traj` (a PiecewisePolynomial over the 9 actuators)."""
        self._command.set_trajectory(self._ctx(), traj)

    def hold(self, q: np.ndarray) -> None:
        self._command.set_hold(self._ctx(), q)

    def wait_until(self, t: float) -> None:
        """Let time pass to `t` (simulated; raises RuntimeError when the simulator fails)."""
        self._s.advance_to(t)

    # ---- memory -------------------------------------------------------------------------
    def placed(self) -> int:
        """How many objects it has released over the dishwasher (the next release spot)."""
        return self._command.placed(self._ctx())

    def set_placed(self, count: int) -> None:
        self._command.set_placed(self._ctx(), count)
