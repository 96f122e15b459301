"""Motion for the Jaco: inverse kinematics and smooth joint trajectories.

The hand's grasp frame G sits on link_6's axis at the height of the fingertips' closing
point. `ArmKinematics.solve` keeps link_6's z axis vertical (fingers pointing down) and leaves
the yaw about the vertical free (the IK picks the one nearest the previous configuration);
`ArmKinematics.solve_pose` puts the hand in a given orientation (the grasp candidates of
scene/grasping.py: tilted and turned hands).
"""

from __future__ import annotations

import math

import numpy as np

from scene.layout import ARM_JOINTS, FINGER_JOINTS, MODELS, P_L6_GRASP, PACKAGE

ORIENT_TOL = 0.02          # rad: how far the hand axis may lean from vertical
POS_TOL = 0.002            # m


class IKFailure(Exception):
    """No inverse-kinematics solution for a requested hand pose."""


class ArmKinematics:
    """An arm-only MultibodyPlant (the Jaco welded at the origin, nothing else) for inverse
    kinematics: the scene's free objects never enter the optimisation, and the simulation's
    context is never touched (InverseKinematics writes into the context it is given)."""

    def __init__(self):
        from pydrake.math import RigidTransform
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant

        self.plant = MultibodyPlant(0.0)
        parser = Parser(self.plant)
        parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
        (self.arm,) = parser.AddModels(url=f"package://{PACKAGE}/jaco/j2n6s300.urdf")
        self.plant.WeldFrames(self.plant.world_frame(), self.plant.GetFrameByName("base", self.arm), RigidTransform())
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()
        self.idx = arm_position_indices(self.plant, self.arm)

    def solve(self, p_WG, q_seed: np.ndarray, pos_tol: float = POS_TOL, yaw: float | None = None) -> np.ndarray:
        """Arm joint angles (6) putting the grasp point at `p_WG` with the fingers pointing down.

        `q_seed` (the 9 arm+finger positions, actuator order) is the initial guess and the
        cost's centre, so successive waypoints stay on one IK branch; fingers stay at their
        seed values. `yaw` (rad), if given, fixes the hand's rotation about the vertical
        (link_6's x axis along (cos yaw, sin yaw, 0)). If the seeded solve fails, a few fixed
        reaching configurations are tried as seeds (deterministically). Raises IKFailure.
        """
        for seed6 in [np.asarray(q_seed, float)[:6]] + [np.array(s) for s in _FALLBACK_SEEDS]:
            q = self._solve_once(p_WG, np.concatenate([seed6, np.asarray(q_seed, float)[6:]]), pos_tol, yaw,
                                 centre=np.asarray(q_seed, float))
            if q is not None:
                return unwrap(q, q_seed)
        raise IKFailure(f"no IK solution for the hand at {np.round(np.asarray(p_WG, float), 3).tolist()}")

    def solve_pose(self, p_WG, R_WL6, q_seed: np.ndarray, pos_tol: float = POS_TOL,
                   rot_tol: float = ORIENT_TOL, fallback: bool = True, max_jump: float | None = None) -> np.ndarray:
        """Arm joint angles (6) putting the grasp point at `p_WG` with link_6 in orientation
        `R_WL6` (3x3). Seeded with `q_seed` (9 values, the cost's centre too); with `fallback`,
        then the fallback seeds turned by the target's azimuth (j1). `max_jump` (rad): refuse a
        solution farther than this from the seed in any joint (another IK branch: the
        joint-space move there would swing the hand about). Raises IKFailure."""
        q_seed = np.asarray(q_seed, float)
        seeds = [q_seed[:6]] + (fallback_seeds(p_WG) if fallback else [])
        for seed6 in seeds:
            q = self._solve_once(p_WG, np.concatenate([seed6, q_seed[6:]]), pos_tol, None, centre=q_seed,
                                 R=np.asarray(R_WL6, float), rot_tol=rot_tol)
            q = None if q is None else unwrap(q, q_seed)
            if q is not None and (max_jump is None or np.max(np.abs(q - q_seed[:6])) <= max_jump):
                return q
        raise IKFailure(f"no IK solution for the hand at {np.round(np.asarray(p_WG, float), 3).tolist()}")

    def reaches(self, q9: np.ndarray, p_WG, R_WL6, pos_tol: float = POS_TOL, rot_tol: float = ORIENT_TOL) -> bool:
        """Forward kinematics: does configuration `q9` put the grasp point at `p_WG` (within
        pos_tol per axis, as the IK's box) with link_6 at `R_WL6` (within rot_tol rad)?"""
        X = self.grasp_pose(q9)
        err = X[:3, :3].T @ np.asarray(R_WL6, float)
        angle = math.acos(max(-1.0, min(1.0, (np.trace(err) - 1) / 2)))
        return bool(np.all(np.abs(X[:3, 3] - np.asarray(p_WG, float)) <= pos_tol + 1e-4) and angle <= rot_tol + 1e-4)

    def grasp_pose(self, q9: np.ndarray) -> np.ndarray:
        """4x4: link_6's rotation and the grasp point's position in the world at `q9`."""
        q = np.zeros(self.plant.num_positions())
        q[self.idx] = q9
        self.plant.SetPositions(self.context, q)
        X = self.plant.GetFrameByName("link_6", self.arm).CalcPoseInWorld(self.context)
        out = np.eye(4)
        out[:3, :3] = X.rotation().matrix()
        out[:3, 3] = X.multiply(P_L6_GRASP)
        return out

    def _solve_once(self, p_WG, guess, pos_tol, yaw, centre, R=None, rot_tol=ORIENT_TOL):
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import Solve

        plant = self.plant
        ik = InverseKinematics(plant, self.context, with_joint_limits=True)
        qv = ik.q()
        l6 = plant.GetFrameByName("link_6", self.arm)
        W = plant.world_frame()
        p = np.asarray(p_WG, float)
        ik.AddPositionConstraint(l6, P_L6_GRASP, W, p - pos_tol, p + pos_tol)
        if R is not None:
            from pydrake.math import RotationMatrix
            ik.AddOrientationConstraint(W, RotationMatrix(R), l6, RotationMatrix(), rot_tol)
        else:
            ik.AddAngleBetweenVectorsConstraint(W, [0, 0, 1], l6, [0, 0, 1], 0.0, ORIENT_TOL)
        if yaw is not None:
            ik.AddAngleBetweenVectorsConstraint(W, [np.cos(yaw), np.sin(yaw), 0], l6, [1, 0, 0], 0.0, 0.05)
        prog = ik.get_mutable_prog()
        full_guess = np.zeros(plant.num_positions())
        full_guess[self.idx] = guess
        full_centre = np.zeros(plant.num_positions())
        full_centre[self.idx] = centre
        fingers = self.idx[6:]
        prog.AddBoundingBoxConstraint(full_centre[fingers], full_centre[fingers], qv[fingers])
        w = np.array([1.0, 1.0, 1.0, 0.3, 0.3, 0.3])
        prog.AddQuadraticErrorCost(np.diag(w), full_centre[self.idx[:6]], qv[self.idx[:6]])
        prog.SetInitialGuess(qv, full_guess)
        result = Solve(prog)
        if not result.is_success():
            return None
        return result.GetSolution(qv)[self.idx[:6]]


# Seeds tried when the previous configuration does not lead the solver to a solution: the
# arm reaching forward over the table, elbow up, at a few yaws of the hand.
_FALLBACK_SEEDS = [
    [0.1, -0.8, 1.4, 0.3, -1.1, 2.0],
    [0.0, -0.5, 1.0, 0.0, -1.0, 0.0],
    [-0.6, -0.8, 1.4, 0.3, -1.1, 2.0],
    [0.6, -0.8, 1.4, 0.3, -1.1, 2.0],
]


# j1's axis points down (the URDF's rpy "0 pi 0"): turning the arm towards azimuth psi is j1 = -psi.
_J1_SIGN = -1.0


# The continuous joints (limits +-2 pi): j1, j4, j5, j6.
_CONTINUOUS = (0, 3, 4, 5)


def unwrap(q6: np.ndarray, ref) -> np.ndarray:
    """The same pose with each continuous joint at the turn (a multiple of 2 pi away) nearest
    `ref`, within its limits: the move from `ref` takes the short way round (an IK solution
    with j1 at -5.2 instead of +1.1 swung the arm behind its base)."""
    q = np.asarray(q6, float).copy()
    ref = np.asarray(ref, float)
    for j in _CONTINUOUS:
        c = ref[j] + (q[j] - ref[j] + math.pi) % (2 * math.pi) - math.pi
        if abs(c) <= 2 * math.pi:
            q[j] = c
    return q


def fallback_seeds(p_W) -> list[np.ndarray]:
    """The fallback seeds (6 arm joints) turned towards the azimuth of the point `p_W`."""
    psi = math.atan2(float(p_W[1]), float(p_W[0]))
    return [np.array(s) + [psi * _J1_SIGN, 0, 0, 0, 0, 0] for s in _FALLBACK_SEEDS]


def arm_position_indices(plant, arm) -> np.ndarray:
    """Indices into the plant's position vector of j1..j6, finger_1..finger_3 (actuator order)."""
    return np.array([plant.GetJointByName(n, arm).position_start() for n in ARM_JOINTS + FINGER_JOINTS])


def smooth_trajectory(t0: float, waypoints: list[np.ndarray], durations: list[float]):
    """A C1 joint trajectory through `waypoints` (each the 9 actuator positions) starting at
    time t0, segment i lasting durations[i]; zero velocity at every waypoint (cubic Hermite
    with zero end slopes, so each segment is a smooth rest-to-rest move)."""
    from pydrake.trajectories import PiecewisePolynomial

    breaks = [t0]
    for d in durations:
        breaks.append(breaks[-1] + d)
    samples = np.column_stack(waypoints)
    slopes = np.zeros_like(samples)
    return PiecewisePolynomial.CubicHermite(breaks, samples, slopes)


def grasp_point_of(plant, plant_context, arm) -> np.ndarray:
    """Where the arm's grasp point is at the plant's joint positions (link_6's pose from the
    arm's own joints - the arm is welded to the world - applied to P_L6_GRASP)."""
    l6 = plant.GetFrameByName("link_6", arm)
    return l6.CalcPoseInWorld(plant_context).multiply(P_L6_GRASP)
