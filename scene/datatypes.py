"""The types the Drake world hands out (docs/architecture.md, "Drake world"). A leaf: NumPy and
scene.layout only.

- `Frame`: one camera frame (the robot's images, plus the renderer's label image: ground truth
  for tests and benchmarks, which the robot's code never reads);
- `MotionProgress`: one motion progress report;
- `ActionOutcome`: what one LIFT, WASH or FINISH came to - what the robot sensed (`hand`,
  `grasp`, `frame_lifted`) beside the simulator's truth (`held`, `target`, `collided`,
  `left_table`, `moving`; for rewards, metrics and tests);
- `ObjectTruth`: one object as the simulator has it (scene/truth.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from scene.layout import TIP_DEG
from scene.shapes import HEIGHT


@dataclasses.dataclass
class Frame:
    rgb: np.ndarray            # (H, W, 3) uint8
    depth: np.ndarray          # (H, W) float32 metres, inf where nothing returns
    label: np.ndarray | None   # (H, W) int32 ground truth: body index (DrakeWorld.label_to_object);
                               # None in the robot's own frames (scene/robot.py)
    K: np.ndarray              # (3, 3)
    X_WC: np.ndarray           # (4, 4) camera pose in world (the nominal, calibrated one)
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
    sensed: dict | None = None  # a failure's cause the robot sensed, with where (scene.motion.felt_contact)
    collided: list = dataclasses.field(default_factory=list)    # truth: objects the arm touched in the descent
    left_table: dict = dataclasses.field(default_factory=dict)  # truth: name -> {location, position}
    moving: dict = dataclasses.field(default_factory=dict)      # truth: name -> speed (m/s) at the end


@dataclasses.dataclass
class MotionProgress:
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

    def centre(self) -> np.ndarray:
        """The middle of the object's body (world): the middle of its axis, half its height up
        the axis from its pose's origin, the base centre. A lying cup's, or a toy's knocked
        over, lies half that height along the table from its base (a duck's 4.8 cm)."""
        X = np.asarray(self.pose, dtype=float)
        return X[:3, 3] + X[:3, 2] * (HEIGHT.get(self.kind.split(":")[-1], 0.0) / 2)

    def to_json(self) -> dict:
        return {"name": self.name, "kind": self.kind, "dirty": self.dirty, "location": self.location,
                "position": [round(float(v), 4) for v in self.pose[:3, 3]],
                "upright": bool(self.pose[2, 2] > math.cos(math.radians(TIP_DEG))),
                "straws": self.straws, "lying": self.lying}
