"""Top-grasp motion planning for the Jaco: inverse kinematics and smooth joint trajectories.

The hand's grasp frame G sits on link_6's axis at the height of the fingertips' closing
point; a top grasp keeps link_6's z axis vertical (fingers pointing down) and leaves the yaw
about the vertical free (the IK picks the one nearest the previous configuration).
"""

from __future__ import annotations

import numpy as np

# Grasp point in link_6's frame: on the hand axis, where the closed fingertips meet.
P_L6_GRASP = np.array([0.0, 0.0, -0.175])
ORIENT_TOL = 0.02          # rad: how far the hand axis may lean from vertical
POS_TOL = 0.002            # m


class IKFailure(Exception):
    """No inverse-kinematics solution for a requested hand pose."""


def solve_top_grasp_ik(plant, plant_context, arm, p_WG, q_seed: np.ndarray,
                       pos_tol: float = POS_TOL, yaw: float | None = None) -> np.ndarray:
    """Arm joint angles (6) putting the grasp point at `p_WG` with the fingers pointing down.

    `q_seed` (all 9 arm+finger positions) is the initial guess and the cost's centre, so
    successive waypoints stay on one IK branch; finger joints are held at their seed values.
    `yaw` (rad), if given, also fixes the hand's rotation about the vertical.
    Raises IKFailure when the solver finds no pose within the tolerances.
    """
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    ik = InverseKinematics(plant, plant_context, with_joint_limits=True)
    qv = ik.q()
    l6 = plant.GetFrameByName("link_6", arm)
    W = plant.world_frame()
    p = np.asarray(p_WG, float)
    ik.AddPositionConstraint(l6, P_L6_GRASP, W, p - pos_tol, p + pos_tol)
    ik.AddAngleBetweenVectorsConstraint(W, [0, 0, 1], l6, [0, 0, 1], 0.0, ORIENT_TOL)
    if yaw is not None:
        ik.AddAngleBetweenVectorsConstraint(W, [np.cos(yaw), np.sin(yaw), 0], l6, [1, 0, 0], 0.0, 0.05)
    prog = ik.get_mutable_prog()
    start = plant.GetPositions(plant_context)  # full plant positions (objects included)
    full_seed = start.copy()
    idx = arm_position_indices(plant, arm)
    full_seed[idx] = q_seed
    # Everything except the six arm joints is fixed at its seed.
    fixed = np.setdiff1d(np.arange(len(full_seed)), idx[:6])
    prog.AddBoundingBoxConstraint(full_seed[fixed], full_seed[fixed], qv[fixed])
    w = np.array([1.0, 1.0, 1.0, 0.3, 0.3, 0.3])
    prog.AddQuadraticErrorCost(np.diag(w), full_seed[idx[:6]], qv[idx[:6]])
    prog.SetInitialGuess(qv, full_seed)
    result = Solve(prog)
    if not result.is_success():
        raise IKFailure(f"no IK solution for the hand at {np.round(p, 3).tolist()}")
    return result.GetSolution(qv)[idx[:6]]


def arm_position_indices(plant, arm) -> np.ndarray:
    """Indices into the plant's position vector of j1..j6, finger_1..finger_3 (actuator order)."""
    names = ("j1", "j2", "j3", "j4", "j5", "j6", "finger_1", "finger_2", "finger_3")
    return np.array([plant.GetJointByName(n, arm).position_start() for n in names])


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
