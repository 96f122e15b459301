"""The robot-log channels of a session file, in Foxglove's schemas (foxglove-sdk).

A session is also a robot log a Foxglove user can scrub (open the file in Foxglove; the 3-D
panel shows the scene moving, the Plot panel the belief):

| topic | schema (encoding) | messages |
| --- | --- | --- |
| `/tf` | `foxglove.FrameTransforms` (protobuf) | every body's pose in `world` (and the camera's), 20 times per simulated second |
| `/joint_states` | `foxglove.JointStates` (protobuf) | the arm's and fingers' joint positions and velocities, with `/tf` |
| `/scene` | `foxglove.SceneUpdate` (protobuf) | at the start: one entity per body (table, dishwasher, cups, toys, arm links), its shapes locked to the body's frame |
| `/belief` | `dishbot.Belief` (JSON) | per step (sequence n = after n steps): per object P(dirty), P(grasp), occlusion ratio, occluders, grasp counts, location |

The message classes and their schemas come from foxglove-sdk (`foxglove.messages`,
`get_schema()`, `encode()`); the bytes go into the session's own MCAP writer, so the file-
safety layer (sessions/safefile.py) and the per-step crash-safe prefix hold for them too.
Log times are simulated time (see sessions/recorder.py).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sessions.schemas import BELIEF_SCHEMA, FOXGLOVE_TOPICS  # noqa: F401 (BELIEF_SCHEMA: re-exported)

WORLD_FRAME = "world"
CAMERA_FRAME = "camera"        # the RGB-D camera (Drake's and Foxglove's optical convention: z forward)


def foxglove_schema(topic: str):
    """(name, encoding, data) of a robot-log topic's schema, from foxglove-sdk."""
    import foxglove.messages as fm

    schema = getattr(fm, FOXGLOVE_TOPICS[topic].removeprefix("foxglove.")).get_schema()
    return schema.name, schema.encoding, bytes(schema.data)


def _stamp(t_ns: int):
    import foxglove.messages as fm

    return fm.Timestamp(sec=int(t_ns // 1_000_000_000), nsec=int(t_ns % 1_000_000_000))


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z, w >= 0) of a rotation matrix."""
    m = np.asarray(R, float)
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _vector_quaternion(X: np.ndarray):
    import foxglove.messages as fm

    w, x, y, z = (float(v) for v in quaternion_wxyz(X[:3, :3]))
    return (fm.Vector3(x=float(X[0, 3]), y=float(X[1, 3]), z=float(X[2, 3])),
            fm.Quaternion(x=x, y=y, z=z, w=w))


def _pose(X: np.ndarray):
    import foxglove.messages as fm

    position, orientation = _vector_quaternion(X)
    return fm.Pose(position=position, orientation=orientation)


def _color(rgba):
    import foxglove.messages as fm

    return fm.Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def scene_update(geometry, t_ns: int) -> bytes:
    """One entity per body, its shapes in its own frame (frame-locked: they move with /tf)."""
    import foxglove.messages as fm

    entities = []
    for body in geometry:
        kinds = {"box": [], "cylinder": [], "sphere": [], "mesh": []}
        for part in body.parts:
            pose, color = _pose(part.pose), _color(part.rgba)
            size = fm.Vector3(x=float(part.size[0]), y=float(part.size[1]), z=float(part.size[2]))
            if part.kind == "box":
                kinds["box"].append(fm.CubePrimitive(pose=pose, size=size, color=color))
            elif part.kind == "cylinder":
                kinds["cylinder"].append(fm.CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0,
                                                              top_scale=1.0, color=color))
            elif part.kind == "sphere":
                kinds["sphere"].append(fm.SpherePrimitive(pose=pose, size=size, color=color))
            elif part.kind == "mesh" and part.triangles is not None and len(part.triangles):
                points = [fm.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                          for p in part.triangles.reshape(-1, 3)]
                kinds["mesh"].append(fm.TriangleListPrimitive(pose=pose, points=points, color=color))
        entities.append(fm.SceneEntity(
            timestamp=_stamp(t_ns), frame_id=body.frame, id=body.frame, frame_locked=True,
            metadata=[fm.KeyValuePair(key="model", value=body.model), fm.KeyValuePair(key="body", value=body.body)],
            cubes=kinds["box"], cylinders=kinds["cylinder"], spheres=kinds["sphere"], triangles=kinds["mesh"]))
    return fm.SceneUpdate(entities=entities).encode()


def frame_transforms(frames: list[str], sample, t_ns: int, static: dict[str, np.ndarray]) -> bytes:
    """Every body's pose (rows of `sample.poses`: x y z qw qx qy qz) and the static extra
    frames (name -> X_WF), as children of `world`."""
    import foxglove.messages as fm

    stamp = _stamp(t_ns)
    out = []
    # Rounded to 0.01 mm and 1e-7: far below what anything shows, and it compresses well.
    rows = np.round(sample.poses, 7)
    rows[:, :3] = np.round(sample.poses[:, :3], 5)
    for name, r in zip(frames, rows.tolist()):
        out.append(fm.FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME, child_frame_id=name,
                                     translation=fm.Vector3(x=r[0], y=r[1], z=r[2]),
                                     rotation=fm.Quaternion(x=r[4], y=r[5], z=r[6], w=r[3])))
    for name, X in static.items():
        translation, rotation = _vector_quaternion(X)
        out.append(fm.FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME, child_frame_id=name,
                                     translation=translation, rotation=rotation))
    return fm.FrameTransforms(transforms=out).encode()


def joint_states(names: list[str], sample, t_ns: int) -> bytes:
    import foxglove.messages as fm

    joints = [fm.JointState(name=n, position=round(float(q), 7), velocity=round(float(v), 6))
              for n, q, v in zip(names, sample.q, sample.v)]
    return fm.JointStates(timestamp=_stamp(t_ns), joints=joints).encode()


class RobotLogWriter:
    """Writes a PoseLog's (scene/pose_log.py) samples and geometry through `add(topic, data,
    sequence, log_time_ns)`."""

    def __init__(self, log, add: Callable[[str, bytes, int, int], None]) -> None:
        self.log = log
        self._add = add
        self._static = {CAMERA_FRAME: np.asarray(log.camera_pose)} if getattr(log, "camera_pose", None) is not None else {}
        self._seq = 0

    @staticmethod
    def ns(t: float) -> int:
        return int(round(t * 1e9))

    def start(self) -> None:
        """The scene's entities (at time 0) and the samples so far (the objects settling)."""
        self._add("/scene", scene_update(self.log.geometry(), 0), 0, 0)
        self.write_motion()

    def write_motion(self) -> int:
        """Write the samples taken since the last call; how many."""
        samples = self.log.take()
        for s in samples:
            t_ns = self.ns(s.time)
            self._add("/tf", frame_transforms(self.log.frames, s, t_ns, self._static), self._seq, t_ns)
            self._add("/joint_states", joint_states(self.log.joint_names, s, t_ns), self._seq, t_ns)
            self._seq += 1
        return len(samples)


# ---- the belief, per step ---------------------------------------------------------------

def belief_message(world_json: dict, step: int, t_ns: int) -> dict:
    """The `/belief` message of a world model (JSON) after `step` steps."""
    from planning import model
    from planning.world import WorldModel

    world = WorldModel.from_json(world_json, source="belief")
    p_dirty = model.dirty_probability(world)
    objects = []
    for i, obj in enumerate(world.objects):
        present = world.present_occluders(obj.id)
        on_table = obj.on_table
        objects.append({
            "id": obj.id,
            "location": obj.location,
            "on_table": on_table,
            "p_dirty": round(float(p_dirty[i]), 6),
            "p_grasp": round(float(model.grasp_probability(world, obj.id)), 6) if on_table else None,
            "occlusion": round(float(model.ratio_of(world, obj.id, present)), 6) if on_table else 0.0,
            "occluded_by": sorted(present) if on_table else [],
            "grasp_success": int(obj.grasp_success),
            "grasp_failure": int(obj.grasp_failure),
            "centroid": [round(float(c), 4) for c in obj.centroid],
        })
    return {"step": int(step), "timestamp": {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)},
            "objects": objects}
