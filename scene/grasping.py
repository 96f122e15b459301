"""Grasp candidates, checked before the arm moves (docs/drake-world.md, "How a grasp is chosen").

A grasp of an object is the hand closing around the target point (the centroid of the
object's perceived points, the paper's grasp; a perceived duck's at its neck's height,
`grasp_target`) with the hand in one of a family of orientations (`CANDIDATES`):
- **tilt**: the hand's axis leans 0, 15 or 30 degrees from vertical, radially away from the
  arm's base (a tilted hand reaches about 11 cm further: the wrist stays nearer the base);
- **turn**: the hand is rotated about its own axis in 30-degree steps (12 turns) from the
  reference turn, where the thumb faces the camera (the fingers' pair then closes from
  behind, along the line the centroid's camera-side bias lies on).
Every grasp has the same waypoints (`GraspPlan.q`): pre-grasp (14 cm back along the hand's
axis), half-way, grasp, lifted (20 cm straight up), put-back (5 mm above the grasp), and for a
WASH the carry via-point, over the dishwasher and the release.

Checking a candidate (`GraspPlanner.plan`), with only what the robot knows - the target point
and the point clouds of the other objects as perceived (never the simulator's poses):
1. **Inverse kinematics** for every waypoint (`scene.controllers.ArmKinematics`, Drake's
   `InverseKinematics`). A turn about the hand's axis is joint j6 alone (its axis is the hand
   axis, through the grasp point), so one IK chain per tilt serves all 12 turns; each turned
   configuration is verified by forward kinematics.
2. **Clearance**: an arm-only planning `MultibodyPlant` + `SceneGraph` holds the arm, the
   table top and, as anchored `Convex` geometry, each other perceived object: the convex hull
   of its points and of their drop onto the table (the camera sees an object's top and near
   side; the body below the seen points is assumed solid), or of its base's drop alone where
   the whole drop would reach into, or within `DROP_NEAR` of, another obstacle's hull
   (`obstacle_parts`), and, under `straws_name` (so that the target's own are checked too: its
   body alone is left out), the parts an `Extent` holds apart (a cup's straws: each the hull of
   its points, not dropped). Drake's signed-distance query
   (`QueryObject.ComputeSignedDistancePairwiseClosestPoints`) gives the distance between every
   arm/hand/finger geometry and each obstacle along the approach (home to pre-grasp), the
   descent and the lift, sampled along the joint-space path the controllers follow (fingers
   open). The candidate's clearance is the smallest such distance.
3. **Choice**: candidates below `CLEARANCE_MIN` are rejected; among the rest the one with the
   most clearance wins, clearance above `CLEARANCE_ENOUGH` counting as equal, ties going to
   the first in the family's order (least tilt, then the smallest turn from the reference).
   The search stops at the first candidate with `CLEARANCE_ENOUGH` (nothing can beat it).
   A perceived lying cup's axis (`along`) puts the turns closing along it first, and any of
   them that passes wins over the others (`along_order`: the fingers on its bottom and rim).
When no candidate passes, the grasp is known infeasible before moving: `Infeasible(reason)`,
"out of reach ..." (no tilt has IK solutions) or "blocked by obj3 ..." (every reachable
candidate comes too close to a perceived object). Physics still decides what happens to a
grasp that passes: the check knows nothing of friction, straws the camera does not show, or
the target's own shape below its rim.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from scene.camera import world_rays
from scene.controllers import ArmKinematics, IKFailure, arm_position_indices, fallback_seeds
from scene.layout import (APPROACH, CENTROID_BIAS, FINGER_OPEN, GRASP_MIN_Z, HOME, LIFT_HEIGHT, MODELS, PACKAGE,
                          PUT_ABOVE, TABLE_CENTRE, TABLE_SIZE)
from scene.reach_map import shipped_map

TILTS_DEG = (0.0, 15.0, 30.0)
TURNS_DEG = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 120.0, -120.0, 150.0, -150.0, 180.0)
CLEARANCE_MIN = 0.005      # m: a candidate needs at least this much from every perceived obstacle
CLEARANCE_ENOUGH = 0.02    # m: clearance beyond this counts the same (then the family's order decides)
TABLE_CLEARANCE_MIN = 0.0  # m: the hand must not go into the table top
PATH_SAMPLES = {"approach": 8, "descend": 6, "lift": 5}   # configurations checked per segment
TARGET_GRID = 0.002        # m: target points are rounded to this grid (IK chains are cached per point)
MAX_JOINT_JUMP = 0.6       # rad: a waypoint's IK solution may differ this much per joint from the previous
CLOUD_POINTS = 400         # points per obstacle hull (a deterministic subsample)
OBSTACLE_MIN_POINTS = 10   # fewer perceived points: not an obstacle (a speck)
BASE_BAND = 0.005          # m: an obstacle cloud's points this close above its lowest are its base (dropped)
BASE_REACH = 0.01          # m: a cloud whose lowest point is higher shows no base: all of it is dropped
DROP_INTO = 0.002          # m: an obstacle's drop reaching deeper into another's points is wrong (base alone)
DROP_NEAR = 0.003          # m: ... or whose hull comes nearer than this to another's whole hull (`hull_depth`: the fits are a few mm off)
# A lying cup is grasped with the fingers closing along its axis, on its bottom and its rim:
# squeezed across, at its centroid's height (2 cm above the axis, on the upper half of the
# round wall, 33 degrees above its equator), it rolled and slid down in the hand during the
# lift (turning 20-120 degrees) and was put down rolling (docs/drake-world.md, "Putting an
# object back"). Turns whose closing line is within this of the axis are preferred.
ALONG_TOL_DEG = 30.0


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One hand orientation of the family: `tilt_deg` from vertical (radially away from the
    arm's base), `turn_deg` about the hand's axis from the reference (thumb to the camera)."""

    tilt_deg: float
    turn_deg: float

    def __str__(self) -> str:
        return f"tilt {self.tilt_deg:.0f} deg, turn {self.turn_deg:+.0f} deg"


CANDIDATES = tuple(Candidate(t, r) for t in TILTS_DEG for r in TURNS_DEG)


@dataclasses.dataclass
class GraspPlan:
    """A checked grasp: the joint waypoints the controllers track, and why it was chosen."""

    candidate: Candidate
    target: np.ndarray             # the target point (world, m)
    grasp_point: np.ndarray        # where the closed fingers press (world, m)
    axis: np.ndarray               # unit hand axis, wrist -> fingers
    q: dict                        # waypoint name -> 9 joint positions (arm + fingers open)
    clearance: float               # m, smallest distance to a perceived obstacle (capped)
    table_clearance: float         # m, smallest distance of the hand to the table top (capped)
    nearest: str | None            # the obstacle that clearance is to (None: none near)
    checked: int                   # candidates checked before this one was chosen
    rejected: dict = dataclasses.field(default_factory=dict)   # reason -> count

    def summary(self) -> dict:
        return {"candidate": str(self.candidate), "tilt_deg": self.candidate.tilt_deg,
                "turn_deg": self.candidate.turn_deg, "clearance_m": round(float(self.clearance), 4),
                "nearest": self.nearest, "checked": self.checked, "rejected": dict(self.rejected)}


@dataclasses.dataclass
class Infeasible:
    """No candidate passed: the action is known infeasible before moving."""

    reason: str
    checked: int = 0
    rejected: dict = dataclasses.field(default_factory=dict)

    def summary(self) -> dict:
        return {"infeasible": self.reason, "checked": self.checked, "rejected": dict(self.rejected)}


# ----------------------------------------------------------------------------- geometry

def hand_axis(target_xy, tilt_deg: float) -> np.ndarray:
    """Unit vector wrist -> fingers of a hand tilted `tilt_deg` from pointing straight down,
    leaning radially away from the arm's base (at the world origin)."""
    psi = math.atan2(float(target_xy[1]), float(target_xy[0]))
    t = math.radians(tilt_deg)
    return np.array([math.sin(t) * math.cos(psi), math.sin(t) * math.sin(psi), -math.cos(t)])


def hand_rotation(target_xy, camera_xy, tilt_deg: float, turn_deg: float = 0.0) -> np.ndarray:
    """R_WL6 (3x3) of a candidate: link_6's z axis is minus the hand axis (link_6 points from
    the fingers to the wrist), its +y (the thumb's side) faces the camera at turn 0, projected
    square to the axis, then turned `turn_deg` about link_6's z."""
    z = -hand_axis(target_xy, tilt_deg)
    to_cam = np.array([camera_xy[0] - target_xy[0], camera_xy[1] - target_xy[1], 0.0])
    to_cam /= max(np.linalg.norm(to_cam), 1e-9)
    y = to_cam - (to_cam @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R = np.column_stack([x, y, z])
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
    return R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def closing_line(target_xy, camera_xy, cand: Candidate) -> np.ndarray:
    """The line the fingers close along (unit (2,) in the table plane) for candidate `cand` at
    `target_xy`: the thumb's side of the hand (link_6's +y), which faces the camera at turn 0."""
    y = hand_rotation(target_xy, camera_xy, cand.tilt_deg, cand.turn_deg)[:2, 1]
    return y / max(float(np.linalg.norm(y)), 1e-9)


def along_order(candidates, target_xy, camera_xy, along) -> tuple[tuple, set]:
    """(the candidates reordered, the preferred ones) for a grasp that should close along
    `along` (a lying cup's axis): those whose closing line is within `ALONG_TOL_DEG` of it
    (either sense) first, by tilt and then by how well they align, then the others in the
    family's order."""
    a = np.asarray(along, float)[:2]
    a = a / max(float(np.linalg.norm(a)), 1e-9)

    def off(c):
        return math.degrees(math.acos(min(1.0, abs(float(closing_line(target_xy, camera_xy, c) @ a)))))

    offs = {c: off(c) for c in candidates}
    preferred = {c for c in candidates if offs[c] <= ALONG_TOL_DEG + 1e-6}
    first = sorted(preferred, key=lambda c: (c.tilt_deg, round(offs[c], 3), candidates.index(c)))
    return tuple(first) + tuple(c for c in candidates if c not in preferred), preferred


def _grasp_heights() -> dict:
    from scene.shapes import DUCK
    neck = DUCK[3]                       # the neck sphere: body, head, beak, neck
    return {"duck": float(neck.c[2])}


# Where a known kind (perception's, by colour: scene/perception/shape.py) is grasped, height
# above the table (m), instead of at its perceived centroid's: a duck by its neck sphere's
# equator (5.5 cm), where the fingers press square to its surface. At the centroid's height
# (about 5 cm) they pressed the body sphere's upper half, 34 degrees above its equator, at the
# edge of the friction cone (mu 0.7, less in the randomised world): the duck slipped and turned
# in the hand during the lift and was put down tilted - "fell over when put back" in 4 of 8
# duck LIFTs of generated scenes (docs/drake-world.md, "Putting an object back"). The body's
# equator (3.2 cm) cannot be reached: the open hand meets the head first.
GRASP_HEIGHT_BY_KIND = _grasp_heights()


def grasp_target(centroid, kind: str | None) -> np.ndarray:
    """The target point a grasp of a perceived object of `kind` aims at: its centroid, at the
    kind's grasp height (`GRASP_HEIGHT_BY_KIND`) when it has one."""
    t = np.asarray(centroid, float).copy()
    z = GRASP_HEIGHT_BY_KIND.get(kind or "")
    if z is not None and t.shape == (3,):
        t[2] = z
    return t


HIDDEN_AIM_RATIO = 0.5      # a fitted lying cup hidden this much or more is aimed at its completed centroid
UPRIGHT_AIM_RATIO = 0.0     # a fitted upright cup hidden more than this is aimed at its completed centroid
AIM_AGREE_M = 0.01          # m: a lying cup seen more fully keeps the visible aim only this near its completion's


def aim(target, centre, ratio: float, camera_xy, centroid_bias: float, lying: bool = True) -> np.ndarray:
    """Where a grasp aims, handed to the planner: `target` (the visible points' centroid at the
    kind's grasp height, `grasp_target`), or, for an object fitted as a cup whose completed
    solid's centroid `centre` is known (`shape.completed_extents`), that centre at the target's
    height, when the visible aim cannot be trusted:

    - partly hidden: an occlusion ratio `ratio` of `HIDDEN_AIM_RATIO` or more for a lying cup,
      more than `UPRIGHT_AIM_RATIO` for an upright one (`lying` False). A partly hidden
      object's visible points' mean lies anywhere on it (gen-1-000: a lying cup 83 % hidden,
      5 cm off its middle against the completion's 1.9 cm; four grasps failed there; gen-5-007:
      an upright cup 41 % hidden behind another, 1.4 cm off its axis after the bias, so that
      every grasp of it was refused as blocked);
    - a lying cup seen more fully whose visible aim (the target moved `centroid_bias` away from
      the camera, where the planner presses: `grasp_point`) lies more than `AIM_AGREE_M` from
      the centre. The bias is the measure of a fully visible upright cup; a lying cup whose end
      faces the camera shows its bottom or its mouth, and their mean lies near that end
      (gen-6-010: 2 cm along the axis from the middle, the fingers closed on nothing twice).
      Where the two agree, the visible aim is kept: the lying-cup grasp was tuned with it, and
      a few millimetres decide whether a held cup rolls (tests/test_grasp_drake.py, seed 3:
      aimed 1.9 mm away, at the completion, it rolled 22 degrees in the hand).

    The planner moves every target `centroid_bias` away from the camera, so the centre is
    handed over that much nearer."""
    t = np.asarray(target, float)
    if centre is None:
        return t
    c = np.asarray(centre, float)
    hidden = ratio >= HIDDEN_AIM_RATIO if lying else ratio > UPRIGHT_AIM_RATIO
    if lying and not hidden:
        pressed = grasp_point(t, camera_xy, centroid_bias, -np.inf)
        hidden = float(np.hypot(*(pressed[:2] - c[:2]))) > AIM_AGREE_M
    if not hidden:
        return t
    away = c[:2] - np.asarray(camera_xy[:2], float)
    away /= max(np.linalg.norm(away), 1e-9)
    return np.array([c[0] - centroid_bias * away[0], c[1] - centroid_bias * away[1], float(t[2])])


def grasp_point(target, camera_xy, centroid_bias: float, min_z: float) -> np.ndarray:
    """Where the closed fingers should press: the target point moved `centroid_bias` away from
    the camera in the table plane (a centroid of visible points lies nearer the camera than the
    object's axis), never lower than `min_z`."""
    t = np.asarray(target, float)
    away = t[:2] - np.asarray(camera_xy[:2], float)
    away /= max(np.linalg.norm(away), 1e-9)
    return np.array([t[0] + centroid_bias * away[0], t[1] + centroid_bias * away[1], max(t[2], min_z)])


def hull_points(points: np.ndarray, n: int = CLOUD_POINTS, base_only: bool = False) -> np.ndarray | None:
    """The points an obstacle's convex hull is built from: a deterministic subsample of the
    perceived points, plus their drop onto the table (z = 0); with `base_only`, the drop of
    its base alone: the points within `BASE_BAND` of its lowest (a cloud whose lowest point is
    more than `BASE_REACH` up shows no base and is dropped whole). `obstacle_hulls` decides
    which. None when too few points."""
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < OBSTACLE_MIN_POINTS:
        return None
    if len(p) > n:
        p = p[np.linspace(0, len(p) - 1, n).astype(int)]
    low = float(p[:, 2].min())
    drop = p[p[:, 2] <= low + BASE_BAND] if base_only and low <= BASE_REACH else p.copy()
    drop[:, 2] = 0.0
    pts = np.vstack([p, drop])
    try:      # only the hull's vertices (Drake would compute the same hull, much slower on many points)
        from scipy.spatial import ConvexHull
        pts = pts[ConvexHull(pts).vertices]
    except Exception:  # noqa: BLE001 - degenerate (flat) clouds: Drake decides below
        pass
    return pts


class Extent(np.ndarray):
    """An obstacle's points (N, 3) whose last rows are parts of their own (scene/perception/shape.py:
    a cup's straws): `body` rows are the body (its hull is dropped onto the table, `obstacle_parts`),
    each of `hung` (lengths of the rows after them) is a convex part held as it is seen (not
    dropped, not in the body's hull: the space between a body and a straw leaning over a
    neighbour is not the obstacle's). Any other array is all body. A slice or copy is a plain
    array (all body)."""

    def __new__(cls, points, body: int, hung=()):
        obj = np.asarray(points, float).reshape(-1, 3).view(cls)
        obj.body, obj.hung = int(body), tuple(int(n) for n in hung)
        return obj

    def __array_finalize__(self, obj):
        self.body, self.hung = None, ()        # views, slices and arithmetic: no parts

    def __reduce__(self):                      # pickled (a recorded session) with its parts
        return (Extent, (np.asarray(self), self.body, self.hung))


def straws_name(name: str) -> str:
    """The name a cup's straws (an `Extent`'s hung parts) are checked under: not the cup's own,
    so that a grasp of the cup, which leaves the cup's body out, keeps its hand off them."""
    return f"the straws of {name}"


def cloud_parts(points) -> list[np.ndarray]:
    """[body, hung part, ...] of an obstacle's points (`Extent`): the body alone for any other array."""
    body, hung = getattr(points, "body", None), getattr(points, "hung", ())
    p = np.asarray(points, float).reshape(-1, 3)
    if body is None or body + sum(hung) != len(p):
        return [p]
    out, k = [p[:body]], body
    for n in hung:
        out.append(p[k:k + n])
        k += n
    return out


def _finite(p) -> np.ndarray:
    p = np.asarray(p, float).reshape(-1, 3)
    return p[np.all(np.isfinite(p), axis=1)]


def _hull_equations(pts):
    from scipy.spatial import ConvexHull

    try:
        return ConvexHull(pts).equations                  # (F, 4): n . x + d <= 0 inside, |n| = 1
    except Exception:  # noqa: BLE001 - flat: no volume
        return None


def hull_depth(eq_a: np.ndarray, eq_b: np.ndarray) -> float:
    """How deep the convex hull B (its face planes `eq_b`) reaches into the convex hull A
    (`eq_a`): the largest distance inside A's faces of any point of B (a linear programme:
    its deepest point may lie inside a face of B, between its vertices); negative when they
    are apart."""
    from scipy.optimize import linprog

    A = np.vstack([np.hstack([eq_b[:, :3], np.zeros((len(eq_b), 1))]), np.hstack([eq_a[:, :3], np.ones((len(eq_a), 1))])])
    b = np.concatenate([-eq_b[:, 3], -eq_a[:, 3]])
    r = linprog([0.0, 0.0, 0.0, -1.0], A_ub=A, b_ub=b, bounds=[(None, None)] * 3 + [(None, 1.0)], method="highs")
    return float(r.x[3]) if r.status == 0 else -np.inf


def obstacle_parts(obstacles: dict) -> dict:
    """name -> [the body's `hull_points`, each hung part's hull points] of each obstacle's points
    (name -> (N, 3), or an `Extent`). The body is dropped whole onto the table (the body below
    the seen points is assumed solid) unless that drop reaches more than `DROP_INTO` into
    another obstacle's points, or comes within `DROP_NEAR` of another obstacle's part (its
    points' convex hull: the deepest point anywhere in it, `hull_depth`, not only its points,
    which a fitted extent has 1 cm apart): objects do not enter each other, so the drop is
    wrong there (a cup's 4 cm rim dropped reaches 7 mm past its 3.3 cm foot, into the duck or
    lying cup against it), and a neighbour's extent is a fit a few mm off (on the 200
    generated frames the drops that reached into a true neighbour came within 0.2-2.4 mm of
    its extent's hull without entering it); that obstacle's base alone is dropped (the points
    show it down to the table: a completed extent, scene/perception/shape.py). A hung part (a
    cup's straws) is the hull of its points as they are. Obstacles with too few points are
    left out."""
    clouds = {}
    for name, pts in obstacles.items():
        parts = [_finite(q) for q in cloud_parts(pts)]
        if len(parts[0]) >= OBSTACLE_MIN_POINTS:
            clouds[name] = parts
    # the other obstacles' parts as they are (no drop), their boxes and face planes
    solids = {name: [(q, q.min(axis=0), q.max(axis=0), _hull_equations(q) if len(q) >= 4 else None)
                     for q in parts if len(q)] for name, parts in clouds.items()}
    out = {}
    for name, parts in clouds.items():
        p = parts[0]
        hp = hull_points(p)
        if hp is None:
            continue
        eq = _hull_equations(hp)
        if eq is not None:
            lo, hi = hp.min(axis=0) - DROP_INTO, hp.max(axis=0) + DROP_INTO
            into = False
            for other, pieces in solids.items():
                if other == name or into:
                    continue
                for q, qlo, qhi, qeq in pieces:
                    if np.any(qlo > hi) or np.any(qhi < lo):
                        continue
                    near = q[np.all((q >= lo) & (q <= hi), axis=1)]
                    if len(near) and float((near @ eq[:, :3].T + eq[:, 3]).max(axis=1).min()) < -DROP_INTO \
                            or qeq is not None and hull_depth(eq, qeq) > -DROP_NEAR:
                        into = True
                        break
            if into:
                hp = hull_points(p, base_only=True)
        out[name] = [hp] + [h for h in (_hung_hull(q) for q in parts[1:]) if h is not None]
    return out


def _hung_hull(q: np.ndarray) -> np.ndarray | None:
    """A hung part's hull points: its points' hull vertices, as they are (not dropped)."""
    from scipy.spatial import ConvexHull

    if len(q) < 4:
        return None
    try:
        return q[ConvexHull(q).vertices]
    except Exception:  # noqa: BLE001 - flat: no volume
        return None


def obstacle_hulls(obstacles: dict) -> dict:
    """name -> the body's hull points of each obstacle (`obstacle_parts`, its first part)."""
    return {name: parts[0] for name, parts in obstacle_parts(obstacles).items()}


def object_clouds(frame, perception, ids, stride: int = 2) -> dict:
    """World points of each perceived object (`ids[i]` names `perception.objects[i]`; None
    ids are skipped), from the frame's depth and the object's mask, every `stride`-th pixel."""
    depth = np.asarray(frame.depth if getattr(perception, "depth", None) is None else perception.depth, float)
    rx, ry, rz = world_rays(depth.shape, np.asarray(frame.K, float), np.asarray(frame.X_WC, float))
    t = np.asarray(frame.X_WC, float)[:3, 3]
    out = {}
    for obj, tid in zip(perception.objects, ids):
        if tid is None:
            continue
        m = np.zeros_like(obj.mask)
        m[::stride, ::stride] = obj.mask[::stride, ::stride]
        m &= np.isfinite(depth)
        d = depth[m]
        out[tid] = np.stack([t[0] + d * rx[m], t[1] + d * ry[m], t[2] + d * rz[m]], axis=1)
    return out


# ----------------------------------------------------------------------------- the planning scene

class PlanningScene:
    """An arm-only MultibodyPlant + SceneGraph for clearance queries: the Jaco, the table top,
    and the perceived obstacles as anchored Convex geometry registered in the context (they
    change every step; the model does not). Never the simulation's plant or context."""

    def __init__(self):
        from pydrake.geometry import (Box, CollisionFilterDeclaration, GeometrySet, ProximityProperties)
        from pydrake.math import RigidTransform
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
        from pydrake.systems.framework import DiagramBuilder

        builder = DiagramBuilder()
        plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(plant)
        parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
        (arm,) = parser.AddModels(url=f"package://{PACKAGE}/jaco/j2n6s300.urdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", arm), RigidTransform())
        self._table_id = plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform([TABLE_CENTRE[0], TABLE_CENTRE[1], -0.05]),
            Box(TABLE_SIZE[0], TABLE_SIZE[1], 0.1), "table",
            ProximityProperties())
        plant.Finalize()
        arm_ids = [g for b in plant.GetBodyIndices(arm) for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
        low = [g for n in ("base", "link_1", "link_2")
               for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(n, arm))]
        cfm = sg.collision_filter_manager()
        cfm.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(arm_ids)))
        cfm.Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(low), GeometrySet([self._table_id])))
        self._source = sg.RegisterSource("perceived_obstacles")
        self.diagram = builder.Build()
        self.plant, self.scene_graph, self.arm = plant, sg, arm
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyMutableContextFromRoot(self.context)
        self.idx = arm_position_indices(plant, arm)
        self._obstacles: dict = {}        # GeometryId -> name
        self._key = None
        self._ProximityProperties = ProximityProperties

    def set_obstacles(self, obstacles: dict, felt: dict | None = None) -> None:
        """Replace the obstacles: name -> (N, 3) perceived points (world), each the hull of its
        points and their drop onto the table (`obstacle_hulls`); and `felt` (name -> (N, 3)
        points): what the hand felt (scene.motion.felt_contact), the hull of its points as they
        are (something touched the hand there; nothing says what is below)."""
        from pydrake.geometry import Convex, GeometryInstance
        from pydrake.math import RigidTransform

        felt = felt or {}
        raw = {n: cloud_parts(obstacles[n]) for n in sorted(obstacles)}
        rawf = {n: np.ascontiguousarray(felt[n], dtype=float).reshape(-1, 3) for n in sorted(felt)}
        key = tuple((n, tuple((q.shape, hash(np.ascontiguousarray(q).tobytes())) for q in p)) for n, p in raw.items()) + \
            tuple(("felt", n, p.shape, hash(p.tobytes())) for n, p in rawf.items())
        if key == self._key:
            return
        # an obstacle's parts (`obstacle_parts`): its body under its name, a cup's straws under
        # `straws_name` (the target's own body is left out of its checks, its straws are not:
        # the palm comes down over its rim, where they stand)
        prepared = [(name if k == 0 else straws_name(name), hp)
                    for name, parts in obstacle_parts({n: obstacles[n] for n in raw}).items()
                    for k, hp in enumerate(parts)]
        for name, pts in rawf.items():
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) >= 4:
                prepared.append((name, pts))
        for gid in list(self._obstacles):
            self.scene_graph.RemoveGeometry(self.sg_context, self._source, gid)
        self._obstacles = {}
        for k, (name, hp) in enumerate(prepared):
            try:
                shape = Convex(np.ascontiguousarray(hp.T), f"perceived {name}")
                gi = GeometryInstance(RigidTransform(), shape, f"perceived_{name}_{k}")
                gi.set_proximity_properties(self._ProximityProperties())
                gid = self.scene_graph.RegisterGeometry(self.sg_context, self._source,
                                                        self.scene_graph.world_frame_id(), gi)
            except RuntimeError:       # degenerate hull (flat or collinear points): not a solid
                continue
            self._obstacles[gid] = name
        self._key = key

    @property
    def obstacle_names(self) -> list[str]:
        return sorted(self._obstacles.values())

    def clearance(self, q9: np.ndarray, cap: float, exclude=()) -> tuple[float, float, str | None]:
        """(distance to the nearest obstacle, distance to the table, that obstacle's name) of
        the arm at joint positions `q9` (actuator order), ignoring the obstacles named in
        `exclude`; distances are capped at `cap`."""
        q = self.plant.GetPositions(self.plant_context)
        q[self.idx] = q9
        self.plant.SetPositions(self.plant_context, q)
        qo = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        d_obs, d_tab, near = cap, cap, None
        for r in qo.ComputeSignedDistancePairwiseClosestPoints(cap):
            for gid in (r.id_A, r.id_B):
                if gid in self._obstacles:
                    if r.distance < d_obs and self._obstacles[gid] not in exclude:
                        d_obs, near = r.distance, self._obstacles[gid]
                elif gid == self._table_id and r.distance < d_tab:
                    d_tab = r.distance
        return float(d_obs), float(d_tab), near


# ----------------------------------------------------------------------------- the planner

def standard_planner(camera_xy, reach_map="shipped") -> "GraspPlanner":
    """The robot's grasp planner for a camera at `camera_xy`: the home pose, centroid bias and
    limits of scene/layout.py; `reach_map` "shipped" prunes with the shipped map when it was
    measured for this camera (scene/reach_map.py), None never prunes (to build the map)."""
    if reach_map == "shipped":
        m = shipped_map()
        reach_map = m if m.measured_for(camera_xy) else None
    return GraspPlanner(HOME, camera_xy, centroid_bias=CENTROID_BIAS, min_z=GRASP_MIN_Z, finger_open=FINGER_OPEN,
                        reach_map=reach_map)


class GraspPlanner:
    """Chooses a grasp for a target point among `CANDIDATES` (module docstring). One per
    DrakeWorld; IK chains are cached per (target, tilt), as they do not depend on obstacles."""

    def __init__(self, home_q: np.ndarray, camera_xy, *, centroid_bias: float, min_z: float,
                 finger_open: float, candidates=CANDIDATES, reach_map=None):
        self.home_q = np.asarray(home_q, float).copy()
        self.camera_xy = np.asarray(camera_xy, float)[:2].copy()
        self.centroid_bias = float(centroid_bias)
        self.min_z = float(min_z)
        self.finger_open = float(finger_open)
        self.candidates = tuple(candidates)
        self.kin = ArmKinematics()
        self._scene: PlanningScene | None = None
        self._chains: dict = {}
        self._exclude: tuple = ()
        self.reach_map = reach_map          # scene.reach.ReachMap: skip tilts known to fail there

    @property
    def scene(self) -> PlanningScene:
        if self._scene is None:
            self._scene = PlanningScene()
        return self._scene

    # ---- IK ----------------------------------------------------------------------------
    def chain(self, target, tilt_deg: float):
        """Joint waypoints (pre, mid, grasp, up, put) at turn 0 for a tilt, or the name of the
        first waypoint without an IK solution. The target is rounded to `TARGET_GRID` (a
        perceived centroid jitters by about that much from frame to frame; the cache then
        serves it). Cached; seeded from the home pose."""
        t = np.round(np.asarray(target, float) / TARGET_GRID) * TARGET_GRID
        key = (tuple(np.round(t, 4)), float(tilt_deg))
        if key not in self._chains:
            m = self.reach_map
            if m is not None and m.tilt_fails_around(*t, tilt_deg):
                self._chains[key] = "reach map"
            else:
                self._chains[key] = self._solve_chain(t, tilt_deg)
        return self._chains[key]

    def _solve_chain(self, t, tilt_deg):
        """IK for the waypoints of one tilt (turn 0). The pre-grasp is solved from the home
        pose, then, if the rest of the chain fails from there, from each fallback seed (turned
        to the target's azimuth) in turn. After the pre-grasp every waypoint is solved from the
        previous one only and may not jump to another IK branch (`MAX_JOINT_JUMP`), so the
        joint-space moves between them follow the straight lines closely; a step that fails is
        split into 2 (the 20 cm lift starts at 4 steps of 5 cm)."""
        g = grasp_point(t, self.camera_xy, self.centroid_bias, self.min_z)
        a = hand_axis(g, tilt_deg)
        R = hand_rotation(g, self.camera_xy, tilt_deg)
        fingers = np.full(3, self.finger_open)
        rest = [("mid", g - APPROACH / 2 * a, "pre", 1), ("grasp", g, "mid", 1),
                ("up", g + [0, 0, LIFT_HEIGHT], "grasp", 4), ("put", g + [0, 0, PUT_ABOVE], "grasp", 1)]
        failed = "pre"
        order = ["pre", "mid", "grasp", "up", "put"]
        for seed6 in [self.home_q[:6]] + fallback_seeds(g):
            seed = np.concatenate([seed6, fingers])
            try:
                q = {"pre": np.concatenate([self.kin.solve_pose(g - APPROACH * a, R, seed, fallback=False), fingers])}
            except IKFailure:
                continue
            for name, p, src, steps in rest:
                qn = self._line(q[src], p, R, steps, fingers)
                if qn is None:
                    if order.index(name) > order.index(failed):
                        failed = name
                    break
                q[name] = qn
            else:
                return {"grasp_point": g, "axis": a, "R": R, "q": q}
        return failed

    def _line(self, q0, p, R, steps, fingers):
        """Joint positions at `p` reached from `q0` along the straight line in `steps` (then
        twice as many) continuity-checked IK steps, or None."""
        p0 = self.kin.grasp_pose(q0)[:3, 3]
        for n in (steps, 2 * steps):
            qs = q0
            try:
                for k in range(1, n + 1):
                    q6 = self.kin.solve_pose(p0 + (p - p0) * k / n, R, qs, fallback=False, max_jump=MAX_JOINT_JUMP)
                    qs = np.concatenate([q6, fingers])
                return qs
            except IKFailure:
                continue
        return None

    def turned(self, chain: dict, turn_deg: float) -> dict | None:
        """The chain's waypoints turned `turn_deg` about the hand axis: joint j6 alone, checked
        by forward kinematics (None if a turned pose misses)."""
        offset = math.radians(turn_deg)
        j6 = chain["q"]["grasp"][5] + offset
        offset -= 2 * math.pi * round(j6 / (2 * math.pi))     # the same turn, j6 nearest 0 (home)
        out = {}
        for name, q in chain["q"].items():
            qt = q.copy()
            qt[5] = q[5] + offset
            out[name] = qt
        R = chain["R"] @ _rot_z(turn_deg)
        if not self.kin.reaches(out["grasp"], chain["grasp_point"], R):
            return None
        return out

    # ---- choosing ----------------------------------------------------------------------
    def plan(self, target, obstacles: dict | None = None, exclude: str | None = None,
             felt: dict | None = None, along=None) -> GraspPlan | Infeasible:
        """The best candidate grasp of `target` (world point) among the perceived `obstacles`
        (name -> (N, 3) points), the body of the one named `exclude` (the target's own) ignored
        (its straws are not: `straws_name`), and
        clear of what the hand `felt` on earlier attempts at this object (name -> (N, 3)
        points, `PlanningScene.set_obstacles`): a felt obstacle is checked as any other, so a
        candidate that would meet it again is rejected, and when none avoids it the grasp is
        known infeasible, "blocked by <its name>".

        `along` ((2,) in the table plane, or None): the line the fingers should close along, a
        perceived lying cup's axis (`scene.perception.shape.completed_extents`). Candidates whose
        closing line lies within `ALONG_TOL_DEG` of it are tried first and win over any other
        that passes (`along_order`)."""
        t = np.asarray(target, float)
        scene = self.scene
        scene.set_obstacles(obstacles or {}, felt)
        self._exclude = () if exclude is None else (exclude,)
        best, best_key = None, None
        rejected: dict[str, int] = {}
        blockers: dict[str, float] = {}
        unreachable = []
        checked = 0
        family, preferred = self.candidates, set()
        if along is not None:
            g = grasp_point(t, self.camera_xy, self.centroid_bias, self.min_z)
            family, preferred = along_order(self.candidates, g, self.camera_xy, along)
        for ci, cand in enumerate(family):
            chain = self.chain(t, cand.tilt_deg)
            if isinstance(chain, str):
                checked += 1
                rejected["no IK solution"] = rejected.get("no IK solution", 0) + 1
                unreachable.append((cand.tilt_deg, chain))
                continue
            q = self.turned(chain, cand.turn_deg)
            checked += 1
            if q is None:
                rejected["turned pose missed"] = rejected.get("turned pose missed", 0) + 1
                continue
            clear, table, near = self._path_clearance(q)
            if table < TABLE_CLEARANCE_MIN:
                rejected["hand into the table"] = rejected.get("hand into the table", 0) + 1
                continue
            if clear < CLEARANCE_MIN:
                rejected["too close to a perceived object"] = rejected.get("too close to a perceived object", 0) + 1
                if near is not None:
                    blockers[near] = min(blockers.get(near, np.inf), clear)
                continue
            key = (cand in preferred, min(clear, CLEARANCE_ENOUGH), -ci)
            if best_key is None or key > best_key:
                best_key = key
                best = GraspPlan(candidate=cand, target=t.copy(), grasp_point=chain["grasp_point"].copy(),
                                 axis=chain["axis"].copy(), q=q, clearance=clear, table_clearance=table,
                                 nearest=near, checked=checked)
            if clear >= CLEARANCE_ENOUGH:
                break
        if best is not None:
            best.rejected = rejected
            best.checked = checked
            return best
        where = np.round(t, 3).tolist()
        if blockers:
            names = sorted(blockers, key=lambda n: (blockers[n], n))
            own = straws_name(exclude) if exclude is not None else None
            said = {n: "its own straws" if n == own else n for n in names}
            worst = ", ".join(f"{said[n]} ({blockers[n] * 1000:.0f} mm)" for n in names[:3])
            return Infeasible(f"blocked by {said[names[0]]}: every reachable grasp of the target at {where} "
                              f"comes closer than {CLEARANCE_MIN * 1000:.0f} mm to {worst}", checked, rejected)
        if unreachable and len(unreachable) == checked:
            return Infeasible(f"out of reach: no IK solution for any grasp (tilt 0-{max(TILTS_DEG):.0f} deg) "
                              f"of the target at {where}", checked, rejected)
        return Infeasible(f"no grasp of the target at {where} passes the checks ({_fmt(rejected)})",
                          checked, rejected)

    def _path_clearance(self, q: dict) -> tuple[float, float, str | None]:
        """Smallest clearance along approach (home -> pre), descent (pre -> mid -> grasp) and
        lift (grasp -> up), sampled on the joint-space lines the controllers follow."""
        scene = self.scene
        cap = CLEARANCE_ENOUGH + 0.01
        segs = [("approach", self.home_q, q["pre"]), ("descend", q["pre"], q["mid"]),
                ("descend", q["mid"], q["grasp"]), ("lift", q["grasp"], q["up"])]
        d_obs, d_tab, near = cap, cap, None
        # the grasp pose first: most rejections are decided there
        order = [q["grasp"]] + [a + (b - a) * s for _, a, b in segs
                                for s in np.linspace(0.0, 1.0, PATH_SAMPLES[_] + 1)[1:]]
        for qq in order:
            o, tb, n = scene.clearance(qq, cap, self._exclude)
            d_tab = min(d_tab, tb)
            if o < d_obs:
                d_obs, near = o, n
            if d_obs < CLEARANCE_MIN or d_tab < TABLE_CLEARANCE_MIN:
                break
        return d_obs, d_tab, near


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _fmt(rejected: dict) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(rejected.items())) or "none checked"
