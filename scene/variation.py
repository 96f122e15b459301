"""Randomised worlds: what a seed changes around a scenario's nominal values.

`sample_world(scenario, seed) -> WorldSample` draws, from the scenario's `variation` ranges
(scene.scenario.VariationSpec, documented in docs/drake-world.md "Randomised worlds"):

- every object's position (x, y) and yaw, never letting two objects overlap;
- every object's friction and mass (factors around the scenario's values);
- the camera's true pose (a few millimetres, a fraction of a degree): the scene is rendered
  from it, while `Frame.X_WC` keeps the nominal, calibrated pose the robot believes in;
- the arm's tracking: PD gain factors per joint and a constant joint offset (the joint settles
  a little off its command, as a real arm's calibration is a little off);
- the lighting: the camera's headlight intensity and a directional room light's direction and
  intensity.

Streams: object poses come from `default_rng(seed)` drawn in the order the world used before
this module existed (x, y offsets then yaw, object by object), so a variation of 1 mm and
2 degrees with nothing else varied (`MINIMAL`) reproduces those worlds exactly. Everything
else comes from its own stream `default_rng([seed, k])`, so changing one range never shifts
another's draws. The sample is JSON-serialisable (`to_json`) and recorded in sessions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from scene.camera import camera_pose
from scene.layout import ARM_JOINTS
from scene.scenario import DEFAULT_MASS, MIN_GAP_M, Scenario, VariationSpec, footprint_gap

# stream ids of default_rng([seed, k]); the sensor model uses its own (scene/sensor.py)
STREAM_PHYSICS, STREAM_CAMERA, STREAM_CONTROL, STREAM_LIGHT = 1, 2, 3, 4

# The world as it was before randomisation grew: 1 mm and 2 degrees of pose jitter, nothing
# else varied, the renderer's default light. `dishbot capture` uses it for the planning worlds.
MINIMAL = VariationSpec(object_position_m=0.001, object_yaw_deg=2.0, friction_fraction=0.0,
                        mass_fraction=0.0, camera_position_m=0.0, camera_rotation_deg=0.0,
                        arm_gain_fraction=0.0, joint_offset_deg=0.0, room_light=False)
# No variation at all: the scenario exactly as written.
NOMINAL = dataclasses.replace(MINIMAL, object_position_m=0.0, object_yaw_deg=0.0)


@dataclasses.dataclass
class ObjectSample:
    name: str
    x: float                    # the drawn pose: the nominal plus (dx, dy, dyaw_deg)
    y: float
    yaw_deg: float
    dx: float
    dy: float
    dyaw_deg: float
    friction: float
    mass: float                 # kg: the scenario's (or the kind's default) times mass_scale
    mass_scale: float


@dataclasses.dataclass
class Light:
    frame: str                  # "camera" (headlight) or "world"
    direction: list[float]      # the direction the light travels
    intensity: float


@dataclasses.dataclass
class WorldSample:
    seed: int
    objects: list[ObjectSample]
    X_WC_nominal: np.ndarray    # (4, 4) what the robot believes (Frame.X_WC)
    X_WC_true: np.ndarray       # (4, 4) where the camera really is (the render)
    arm_gain_scale: np.ndarray  # (6,)
    joint_offset: np.ndarray    # (6,) rad
    lights: list[Light]         # empty: the renderer's default (one headlight)

    def object(self, name: str) -> ObjectSample:
        return next(o for o in self.objects if o.name == name)

    def to_json(self) -> dict:
        dp = self.X_WC_true[:3, 3] - self.X_WC_nominal[:3, 3]
        dR = self.X_WC_nominal[:3, :3].T @ self.X_WC_true[:3, :3]
        angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(dR) - 1) / 2))))
        return {
            "seed": self.seed,
            "objects": [{"name": o.name, "x": round(o.x, 6), "y": round(o.y, 6), "yaw_deg": round(o.yaw_deg, 4),
                         "friction": round(o.friction, 5), "mass": round(o.mass, 6),
                         "mass_scale": round(o.mass_scale, 5)}
                        for o in self.objects],
            "camera_offset_m": [round(float(v), 6) for v in dp],
            "camera_rotation_deg": round(angle, 5),
            "arm_gain_scale": [round(float(v), 5) for v in self.arm_gain_scale],
            "joint_offset_deg": [round(math.degrees(float(v)), 5) for v in self.joint_offset],
            "lights": [{"frame": li.frame, "direction": [round(float(v), 5) for v in li.direction],
                        "intensity": round(li.intensity, 4)} for li in self.lights],
        }


def _overlaps(objs: list[tuple], i: int) -> bool:
    """Whether object i of (spec, x, y, yaw) overlaps an earlier one."""
    a, ax, ay, ayaw = objs[i]
    sa = dataclasses.replace(a, x=ax, y=ay, yaw_deg=ayaw)
    for j in range(i):
        b, bx, by, byaw = objs[j]
        if footprint_gap(sa, dataclasses.replace(b, x=bx, y=by, yaw_deg=byaw)) < MIN_GAP_M:
            return True
    return False


def _sample_poses(scenario: Scenario, v: VariationSpec, seed: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    scale = 1.0
    for _ in range(8):                       # halve the ranges until nothing overlaps
        placed, offsets = [], []
        for o in scenario.objects:
            for _try in range(20):
                d = rng.uniform(-v.object_position_m * scale, v.object_position_m * scale, 2)
                dyaw = rng.uniform(-v.object_yaw_deg * scale, v.object_yaw_deg * scale)
                offsets.append((float(d[0]), float(d[1]), float(dyaw)))
                placed.append((o, o.x + offsets[-1][0], o.y + offsets[-1][1], o.yaw_deg + offsets[-1][2]))
                if not _overlaps(placed, len(placed) - 1):
                    break
                placed.pop()
                offsets.pop()
            else:
                placed.append((o, o.x, o.y, o.yaw_deg))
                offsets.append((0.0, 0.0, 0.0))
        if not any(_overlaps(placed, i) for i in range(len(placed))):
            return [(o, *off) for (o, *_), off in zip(placed, offsets)]
        scale /= 2
    return [(o, 0.0, 0.0, 0.0) for o in scenario.objects]


def _rotation(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def sample_world(scenario: Scenario, seed: int, X_WC_nominal: np.ndarray | None = None) -> WorldSample:
    """The seed's draw of everything `scenario.variation` varies."""
    v = scenario.variation
    seed = int(seed)
    poses = _sample_poses(scenario, v, seed)
    phys = np.random.default_rng([seed, STREAM_PHYSICS])
    objects = []
    for o, dx, dy, dyaw in poses:
        u = phys.uniform(-1.0, 1.0, 2)
        f_scale, m_scale = 1.0 + v.friction_fraction * u[0], 1.0 + v.mass_fraction * u[1]
        nominal_mass = o.mass if o.mass is not None else DEFAULT_MASS["cup" if o.kind == "cup" else o.shape]
        objects.append(ObjectSample(o.name, o.x + dx, o.y + dy, o.yaw_deg + dyaw, dx, dy, dyaw, float(np.clip(o.friction * f_scale, 0.05, 2.0)),
                                    float(nominal_mass * m_scale), float(m_scale)))

    X_nom = np.asarray(X_WC_nominal if X_WC_nominal is not None
                       else camera_pose(scenario.camera.position, scenario.camera.target), float)
    cam = np.random.default_rng([seed, STREAM_CAMERA])
    dp = cam.uniform(-v.camera_position_m, v.camera_position_m, 3)
    da = np.radians(cam.uniform(-v.camera_rotation_deg, v.camera_rotation_deg, 3))
    X_true = X_nom.copy()
    X_true[:3, 3] += dp
    X_true[:3, :3] = X_nom[:3, :3] @ _rotation(0, da[0]) @ _rotation(1, da[1]) @ _rotation(2, da[2])

    ctl = np.random.default_rng([seed, STREAM_CONTROL])
    gains = ctl.uniform(1 - v.arm_gain_fraction, 1 + v.arm_gain_fraction, len(ARM_JOINTS))
    offset = np.radians(ctl.uniform(-v.joint_offset_deg, v.joint_offset_deg, len(ARM_JOINTS)))

    lights: list[Light] = []
    if v.room_light:
        li = np.random.default_rng([seed, STREAM_LIGHT])
        head = float(li.uniform(*v.headlight_intensity))
        el = math.radians(li.uniform(*v.light_elevation_deg))
        az = math.radians(li.uniform(-v.light_azimuth_deg, v.light_azimuth_deg))
        power = float(li.uniform(*v.light_intensity))
        d = [-math.cos(el) * math.cos(az), -math.cos(el) * math.sin(az), -math.sin(el)]
        lights = [Light("camera", [0.0, 0.0, 1.0], head), Light("world", d, power)]
    return WorldSample(seed, objects, X_nom, X_true, gains, offset, lights)
