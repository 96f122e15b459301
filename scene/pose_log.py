"""The robot log's source in the Drake world: poses and joint states sampled on the
simulation clock, and the scene's geometry (no Foxglove here: sessions/robot_log.py turns
these into Foxglove messages).

`add_pose_logger(builder, plant, arm, rate_hz)` adds a small LeafSystem whose periodic
publish event samples, every 1/rate_hz s of simulated time, the world pose of every body
that has geometry and the arm's joint positions and velocities. A publish event changes
no state, so the simulation advances exactly as without it (the plant is discrete).
`PoseLog` (DrakeWorld.robot_log) hands out the samples taken since the last call
(`take()`), the frame and joint names, and `scene_geometry(...)`: every body's
illustration shapes (boxes, cylinders, spheres, meshes as triangles) in its own frame.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

RATE_HZ = 20.0   # >= 10 Hz of simulated time while the arm moves (issue 15)


@dataclasses.dataclass
class MotionSample:
    time: float                 # simulated seconds
    poses: np.ndarray           # (n_frames, 7): x, y, z, qw, qx, qy, qz of each frame in the world
    q: np.ndarray               # arm joint positions (rad), in `PoseLog.joint_names` order
    v: np.ndarray               # arm joint velocities (rad/s)


@dataclasses.dataclass
class Part:
    kind: str                   # box | cylinder | sphere | mesh
    size: tuple                 # box: x, y, z; cylinder: diameter, diameter, length; sphere: 3 diameters
    pose: np.ndarray            # (4, 4) X_FG: the shape in its body's frame
    rgba: tuple
    triangles: np.ndarray | None = None   # mesh: (n, 3, 3) vertices in the shape's frame


@dataclasses.dataclass
class BodyGeometry:
    frame: str                  # "model/body", as in MotionSample.poses rows
    model: str
    body: str
    static: bool                # welded to the world: its pose never changes
    parts: list


def frame_name(plant, body) -> str:
    return f"{plant.GetModelInstanceName(body.model_instance())}/{body.name()}"


def logged_bodies(plant) -> list:
    """The bodies with geometry to show (the world body and bare frames excluded)."""
    from pydrake.multibody.tree import BodyIndex

    out = []
    for i in range(1, plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if plant.GetVisualGeometriesForBody(body):
            out.append(body)
    return out


def add_pose_logger(builder, plant, arm, rate_hz: float = RATE_HZ):
    """Add the sampler to the diagram being built (after plant.Finalize())."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import LeafSystem

    bodies = logged_bodies(plant)
    indices = [int(b.index()) for b in bodies]
    nq, nv = plant.num_positions(arm), plant.num_velocities(arm)

    class PoseLogger(LeafSystem):
        def __init__(self):
            super().__init__()
            self.poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
            self.state_port = self.DeclareVectorInputPort("arm_state", nq + nv)
            self.DeclarePeriodicPublishEvent(1.0 / rate_hz, 0.0, self._sample)
            self.samples: list[MotionSample] = []
            self.last_time = -np.inf

        def _sample(self, context):
            t = float(context.get_time())
            if t <= self.last_time + 1e-12:   # already sampled at this time (see PoseLog.take)
                return
            self.last_time = t
            X = self.poses_port.Eval(context)
            rows = np.empty((len(indices), 7))
            for r, i in enumerate(indices):
                rows[r, :3] = X[i].translation()
                rows[r, 3:] = X[i].rotation().ToQuaternion().wxyz()
            x = self.state_port.Eval(context)
            self.samples.append(MotionSample(t, rows, np.array(x[:nq]), np.array(x[nq:])))

        def sample_now(self, root_context) -> None:
            self._sample(self.GetMyContextFromRoot(root_context))

        def clear(self) -> None:
            """Forget the samples (a station's reset starts a new episode at time 0)."""
            self.samples = []
            self.last_time = -np.inf

    logger = builder.AddSystem(PoseLogger())
    logger.set_name("pose_logger")
    builder.Connect(plant.get_body_poses_output_port(), logger.poses_port)
    builder.Connect(plant.get_state_output_port(arm), logger.state_port)
    return logger


class PoseLog:
    """What a recording of the Drake world takes from it (see the module docstring)."""

    def __init__(self, world, logger, rate_hz: float = RATE_HZ) -> None:
        """`world`: what holds the simulation (scene.station.Station: `plant`, `h`, `context`,
        `time`)."""
        plant = world.plant
        self._world = world
        self._logger = logger
        self.rate_hz = rate_hz
        self.bodies = logged_bodies(plant)
        self.frames = [frame_name(plant, b) for b in self.bodies]
        self.camera_pose = np.asarray(world.h.X_WC)   # X_WC of the RGB-D camera (z forward)
        self.joint_names = list(plant.GetPositionNames(world.h.arm, add_model_instance_prefix=False,
                                                       always_add_suffix=False))
        self._geometry = None

    @property
    def time(self) -> float:
        return self._world.time

    def take(self) -> list[MotionSample]:
        """The samples taken since the last call, oldest first, ending with one of the state
        now (a periodic sample due exactly at the end of a simulated stretch comes only when
        the simulation goes on)."""
        self._logger.sample_now(self._world.context)
        out, self._logger.samples = self._logger.samples, []
        return out

    def geometry(self) -> list[BodyGeometry]:
        if self._geometry is None:
            self._geometry = scene_geometry(self._world.plant, self._world.h.scene_graph, self.bodies)
        return self._geometry


def scene_geometry(plant, scene_graph, bodies) -> list[BodyGeometry]:
    """Each body's illustration shapes, in its own frame, with their colours."""
    from pydrake.geometry import Role

    inspector = scene_graph.model_inspector()
    welded = {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}
    out = []
    for body in bodies:
        parts = []
        frame_id = plant.GetBodyFrameIdOrThrow(body.index())
        for gid in inspector.GetGeometries(frame_id, Role.kIllustration):
            X_FG = inspector.GetPoseInFrame(gid).GetAsMatrix4()
            parts += _parts(inspector.GetShape(gid), X_FG, _rgba(inspector.GetIllustrationProperties(gid)))
        out.append(BodyGeometry(frame=frame_name(plant, body), model=plant.GetModelInstanceName(body.model_instance()),
                                body=body.name(), static=body.index() in welded, parts=parts))
    return out


def _rgba(props) -> tuple:
    from pydrake.geometry import Rgba

    c = props.GetPropertyOrDefault("phong", "diffuse", Rgba(0.8, 0.8, 0.8, 1.0)) if props else Rgba(0.8, 0.8, 0.8, 1.0)
    return (c.r(), c.g(), c.b(), c.a())


def _parts(shape, X_FG: np.ndarray, rgba: tuple) -> list[Part]:
    name = type(shape).__name__
    if name == "Box":
        return [Part("box", (shape.width(), shape.depth(), shape.height()), X_FG, rgba)]
    if name == "Cylinder":
        d = 2 * shape.radius()
        return [Part("cylinder", (d, d, shape.length()), X_FG, rgba)]
    if name == "Sphere":
        d = 2 * shape.radius()
        return [Part("sphere", (d, d, d), X_FG, rgba)]
    if name == "Ellipsoid":
        return [Part("sphere", (2 * shape.a(), 2 * shape.b(), 2 * shape.c()), X_FG, rgba)]
    if name == "Capsule":
        d, half = 2 * shape.radius(), shape.length() / 2
        ends = []
        for z in (-half, half):
            X = X_FG.copy()
            X[:3, 3] = X_FG[:3, :3] @ np.array([0.0, 0.0, z]) + X_FG[:3, 3]
            ends.append(Part("sphere", (d, d, d), X, rgba))
        return [Part("cylinder", (d, d, shape.length()), X_FG, rgba)] + ends
    if name in ("Mesh", "Convex"):
        source = shape.source()
        if source.is_path() and source.path().suffix.lower() == ".obj":
            triangles = read_obj(Path(source.path())) * np.asarray(shape.scale3())
            return [Part("mesh", (1.0, 1.0, 1.0), X_FG, rgba, triangles=triangles)]
    return []   # a shape the log does not draw (e.g. a half space)


def read_obj(path: Path) -> np.ndarray:
    """The triangles (n, 3, 3) of a Wavefront OBJ file (faces fanned into triangles)."""
    vertices, triangles = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            vertices.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
            for k in range(1, len(idx) - 1):
                triangles.append((idx[0], idx[k], idx[k + 1]))
    v = np.array(vertices, float)
    return v[np.array(triangles, int)] if triangles else np.zeros((0, 3, 3))
