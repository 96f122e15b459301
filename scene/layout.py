"""The fixed world and the grasp's constants: one value each (docs/drake-world.md).

A leaf: no project imports, no Drake. The table, the dishwasher and the arm's base stand where
this module says; the diagram (scene/diagram.py) welds them there, the truth (scene/truth.py)
judges locations by it, the motion (scene/motion.py) and the grasp planner
(scene/grasping.py) aim by it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

MODELS = Path(__file__).resolve().parent.parent / "models"
PACKAGE = "dishbot_models"

# ---- the table and the dishwasher (world frame: z up, the table top is z = 0)
TABLE_CENTRE = (0.45, 0.0)           # the table top spans x [-0.25, 1.15], y [-0.8, 0.8], z = 0
TABLE_X = (-0.25, 1.15)
TABLE_Y = (-0.8, 0.8)
TABLE_SIZE = (1.4, 1.6)              # x, y extent of the top
DISHWASHER_XY = (-0.04, -0.62)       # centre of the dishwasher's floor
DISHWASHER_INNER = 0.24              # inner width (m)
DISHWASHER_WALL = 0.13               # wall height (m)

# ---- the default camera (a scenario's `camera:` may move it)
CAMERA_POSITION = (0.95, 0.0, 0.50)
CAMERA_TARGET = (0.55, 0.0, 0.0)

# ---- the arm (its base frame at the world origin)
ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6")
FINGER_JOINTS = ("finger_1", "finger_2", "finger_3")
HOME_Q = np.array([0.321, 0.349, 2.047, 0.556, -1.747, 0.0])  # hand 40 cm up at x 0.15: out of view
# Finger command values (rad): open, and "closed" = past any object so the torque saturates.
FINGER_OPEN = 0.3
FINGER_CLOSED = 1.5
HOME = np.concatenate([HOME_Q, np.full(3, FINGER_OPEN)])       # the 9 actuator positions at home
# The grasp point in link_6's frame: on the hand axis, where the closed fingertips meet.
P_L6_GRASP = np.array([0.0, 0.0, -0.175])

# ---- the grasp (scene/grasping.py) and the motion (scene/motion.py)
# The camera sees only the near side of an object, so the centroid of its points lies about this
# far nearer the camera than the object's axis: the hand's axis goes this far behind the
# centroid, away from the camera, and the scenario loader expects an object's grasp target this
# far in front of its axis (scene/scenario.py). Measured for a standing cup alone, seen from the
# default camera through exact images: 1.9 cm at x = 0.35 falling to 1.0-1.3 cm at x = 0.72
# (median 1.6 cm over the placement box; docs/drake-world.md, "How a grasp is chosen"); the grasp
# and the shipped reach map use 1.8 cm.
CENTROID_BIAS = 0.018
GRASP_MIN_Z = 0.03                   # never command the fingertips below this height
APPROACH = 0.14                      # pre-grasp: this far back along the hand's axis from the grasp point
LIFT_HEIGHT = 0.20                   # LIFT raises the object this much (issue: 15-20 cm; 20 cm
                                     # clears the view of a cup standing 12 cm behind)
PUT_ABOVE = 0.005                    # LIFT puts the object back this far above where it was picked
CARRY_Z = 0.30                       # grasp-point height while carrying to the dishwasher
DISHWASHER_SLOTS = ((0.045, 0.045), (-0.045, -0.045), (0.045, -0.045), (-0.045, 0.045))  # offsets (m)
RELEASE_LAYER = 0.10                 # each round of four releases goes this much higher
RELEASE_ABOVE_FLOOR = 0.025          # lower the object to this gap above the dishwasher floor

# ---- fault thresholds
KNOCK_MOVE_M = 0.02                  # truth: a neighbour moved more than this: knocked
TIP_DEG = 30.0                       # truth: an object leaning more than this from its start: tipped
STILL_V = 0.02                       # truth: an object moving faster than this (m/s) after the action "keeps moving"
BLOCKED_M = 0.02                     # the hand ended the descent this far from its goal: blocked
DIVERGE_V = 200.0                    # any generalized velocity above this (m/s, rad/s): the simulation diverged
