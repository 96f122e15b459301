"""The objects' shapes as solids: one home for the geometry of every object kind.

A leaf (NumPy only). Each kind is a union of primitive solids in the object's frame (origin at
the centre of its bottom, z up), with the dimensions of its model file in models/objects/
(tests/test_shapes.py reads the files and holds these numbers to them):

- `cup`: a frustum, 6.6 cm across at the bottom, 8 cm at the rim, 9.5 cm tall (solid: the
  model's collision shape is the solid frustum); a **mug** is a cup with a handle (three
  boxes on the cup's +y side, reaching 6 cm from its axis); straws are two thin cylinders
  leaning out of the cup;
- `block`: a 6 cm cube; `duck`: a body, a neck and a head sphere and a beak; `tower`: three
  stacked discs (7, 5.4 and 3.8 cm across, 3 cm each).

`rest_pose` is how an object rests on the table (a lying cup on its wall, the lowest line of
its frustum flat on the table: scene/diagram.py places it so), `solid(...)` the union of an
object's primitives in the world. What uses it: the scenario loader's overlap test
(`footprint`: the solids' outlines on the table, scene/scenario.py) and the randomised
worlds' redraws (scene/variation.py), the scene generator (scene/generate.py), perception's
shape priors (scene/perception/shape.py) and the benchmark's true hulls and centroids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# ---- the dimensions (models/objects/*.sdf)
CUP_RADIUS = 0.04                  # at the rim (the cup is a frustum, like a real cup)
CUP_BOTTOM_RADIUS = 0.033
CUP_HEIGHT = 0.095
HANDLE_REACH = 0.060               # a mug's handle reaches this far from the cup's axis (its +y side)
HANDLE_WIDTH = 0.012               # across the handle (the cup's x)
TOY_SHAPES = ("block", "duck", "tower")
KINDS = ("cup", "block", "duck", "tower")


def _eye():
    return np.eye(3)


@dataclass(frozen=True)
class Frustum:
    """A solid of revolution about its own z axis: radius `r0` at z = `z0` to `r1` at `z1` (a
    cylinder when equal), its frame placed in the object's frame by `R` and `t`."""

    r0: float
    r1: float
    z0: float
    z1: float
    R: np.ndarray = field(default_factory=_eye, compare=False)
    t: tuple = (0.0, 0.0, 0.0)

    def local(self, p: np.ndarray) -> np.ndarray:
        return (p - np.asarray(self.t)) @ np.asarray(self.R)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance (m, negative inside) of the points `p` (N, 3), object frame."""
        q = self.local(p)
        rho = np.hypot(q[:, 0], q[:, 1])
        return _trapezoid_sdf(rho, q[:, 2], self.r0, self.r1, self.z0, self.z1)

    def samples(self, step: float) -> np.ndarray:
        """Points on the surface about `step` apart (object frame)."""
        h = self.z1 - self.z0
        n_ring = max(12, int(math.ceil(2 * math.pi * max(self.r0, self.r1) / step)))
        a = np.linspace(0.0, 2 * math.pi, n_ring, endpoint=False)
        zs = np.linspace(self.z0, self.z1, max(2, int(math.ceil(h / step)) + 1))
        r = self.r0 + (self.r1 - self.r0) * (zs - self.z0) / h
        side = np.stack([np.outer(r, np.cos(a)).ravel(), np.outer(r, np.sin(a)).ravel(),
                         np.repeat(zs, n_ring)], axis=1)
        caps = []
        for radius, z in ((self.r0, self.z0), (self.r1, self.z1)):
            for rr in np.arange(step, radius, step):
                m = max(6, int(math.ceil(2 * math.pi * rr / step)))
                b = np.linspace(0.0, 2 * math.pi, m, endpoint=False)
                caps.append(np.stack([rr * np.cos(b), rr * np.sin(b), np.full(m, z)], axis=1))
            caps.append(np.array([[0.0, 0.0, z]]))
        q = np.vstack([side] + caps)
        return q @ np.asarray(self.R).T + np.asarray(self.t)

    def volume(self) -> float:
        h = self.z1 - self.z0
        return math.pi * h * (self.r0 ** 2 + self.r0 * self.r1 + self.r1 ** 2) / 3

    def vertical_circle(self, X: np.ndarray):
        """(centre xy, radius) of its outline on the table when its axis is vertical in the
        world (`X` the object's pose), else None."""
        Rw = X[:3, :3] @ np.asarray(self.R)
        if abs(abs(Rw[2, 2]) - 1.0) > 1e-9:
            return None
        c = X[:3, :3] @ np.asarray(self.t) + X[:3, 3]
        return (float(c[0]), float(c[1])), max(self.r0, self.r1)


@dataclass(frozen=True)
class Sphere:
    c: tuple
    r: float

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p - np.asarray(self.c), axis=1) - self.r

    def samples(self, step: float) -> np.ndarray:
        n = max(24, int(4 * math.pi * self.r ** 2 / step ** 2))
        k = np.arange(n) + 0.5                       # a Fibonacci sphere: even, deterministic
        phi = np.arccos(1 - 2 * k / n)
        th = math.pi * (1 + 5 ** 0.5) * k
        u = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)
        return np.asarray(self.c) + self.r * u

    def volume(self) -> float:
        return 4 * math.pi * self.r ** 3 / 3

    def vertical_circle(self, X: np.ndarray):
        c = X[:3, :3] @ np.asarray(self.c) + X[:3, 3]
        return (float(c[0]), float(c[1])), self.r


@dataclass(frozen=True)
class Box:
    c: tuple
    size: tuple

    def sdf(self, p: np.ndarray) -> np.ndarray:
        q = np.abs(p - np.asarray(self.c)) - np.asarray(self.size) / 2
        out = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return out + np.minimum(q.max(axis=1), 0.0)

    def samples(self, step: float) -> np.ndarray:
        lo = np.asarray(self.c) - np.asarray(self.size) / 2
        hi = np.asarray(self.c) + np.asarray(self.size) / 2
        axes = [np.linspace(lo[k], hi[k], max(2, int(math.ceil((hi[k] - lo[k]) / step)) + 1)) for k in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on = np.zeros(len(g), bool)
        for k in range(3):
            on |= np.isclose(g[:, k], lo[k]) | np.isclose(g[:, k], hi[k])
        return g[on]

    def volume(self) -> float:
        return float(np.prod(self.size))

    def vertical_circle(self, X: np.ndarray):
        return None


def _trapezoid_sdf(rho, z, r0, r1, z0, z1):
    """Signed distance in the (rho, z) half-plane to the region 0 <= rho <= r(z), z0 <= z <= z1,
    r linear from r0 to r1 (a frustum's section): exact for the slanted side and the caps."""
    h = z1 - z0
    # the slanted side: the line from (r0, z0) to (r1, z1)
    ex, ez = (r1 - r0), h
    L = math.hypot(ex, ez)
    nx, nz = ez / L, -ex / L                    # outward normal of the side
    side = (rho - r0) * nx + (z - z0) * nz
    d_in = np.maximum(np.maximum(side, z0 - z), z - z1)    # inside: the largest face distance
    # outside: distance to the trapezoid's boundary segments
    s = np.clip(((rho - r0) * ex + (z - z0) * ez) / (L * L), 0.0, 1.0)
    d_side = np.hypot(rho - (r0 + s * ex), z - (z0 + s * ez))
    d_bot = np.hypot(np.maximum(rho - r0, 0.0), z - z0)
    d_top = np.hypot(np.maximum(rho - r1, 0.0), z - z1)
    out = np.minimum(np.minimum(d_side, d_bot), d_top)
    return np.where(d_in <= 0.0, d_in, out)


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---- the kinds, in the object's frame (models/objects/*.sdf)
CUP = (Frustum(CUP_BOTTOM_RADIUS, CUP_RADIUS, 0.0, CUP_HEIGHT),)
HANDLE = (Box((0.0, 0.048, 0.075), (HANDLE_WIDTH, 0.022, 0.008)),     # upper arm, from the wall out
          Box((0.0, 0.046, 0.025), (HANDLE_WIDTH, 0.024, 0.008)),     # lower arm
          Box((0.0, 0.056, 0.050), (HANDLE_WIDTH, 0.008, 0.058)))     # the grip
STRAWS = (Frustum(0.0035, 0.0035, -0.1, 0.1, _rot_y(0.35) @ _rot_x(-0.3), (0.012, 0.01, 0.11)),   # SDFormat's
          Frustum(0.0035, 0.0035, -0.1, 0.1, _rot_y(-0.25) @ _rot_x(0.3), (-0.012, -0.008, 0.11)))  # roll-pitch-yaw
BLOCK = (Box((0.0, 0.0, 0.03), (0.06, 0.06, 0.06)),)
DUCK = (Sphere((0.0, 0.0, 0.032), 0.032), Sphere((0.018, 0.0, 0.075), 0.02),           # body, head,
        Frustum(0.007, 0.007, -0.01, 0.01, _rot_y(math.pi / 2), (0.04, 0.0, 0.072)),       # beak, neck
        Sphere((0.008, 0.0, 0.055), 0.023))
TOWER = (Frustum(0.035, 0.035, 0.0, 0.03), Frustum(0.027, 0.027, 0.03, 0.06), Frustum(0.019, 0.019, 0.06, 0.09))
TOY_PARTS = {"block": BLOCK, "duck": DUCK, "tower": TOWER}
HEIGHT = {"cup": CUP_HEIGHT, "block": 0.06, "duck": 0.095, "tower": 0.09}


# The cup's collision shape is a 16-sided frustum circumscribing the visual one, lifted 2 mm
# (models/objects/cup_collision.obj): its corners reach 1/cos(11.25 deg) of the radius, 0.8 mm
# beyond the rim. The toys' collision shapes are their visual ones.
CUP_COLLISION = (Frustum(CUP_BOTTOM_RADIUS / math.cos(math.pi / 16), CUP_RADIUS / math.cos(math.pi / 16),
                         0.002, CUP_HEIGHT + 0.002),)


def parts(kind: str, *, handle: bool = False, straws: bool = False, collision: bool = False) -> tuple:
    """The primitives of an object of `kind` ('cup' or a toy's shape) in its own frame: the
    visual solid (what the camera sees), or with `collision` one that holds both the visual
    and the collision shape (what touches in the simulation: a cup's is 2 mm higher up its
    axis and reaches past its rim)."""
    if kind == "cup":
        return CUP + (CUP_COLLISION if collision else ()) + (HANDLE if handle else ()) + (STRAWS if straws else ())
    return TOY_PARTS[kind]


def lying_tilt() -> float:
    """How much a lying cup's axis rises towards its rim (rad): the frustum's wall slope, so
    that its lowest line lies flat."""
    return math.atan((CUP_RADIUS - CUP_BOTTOM_RADIUS) / CUP_HEIGHT)


def rest_pose(x: float, y: float, yaw_deg: float, *, lying: bool = False) -> np.ndarray:
    """X_WO (4x4) of an object resting on the table with its base centre at (x, y), turned
    `yaw_deg` about z. A lying cup has its axis (its +z) along the yaw direction, its dirt side
    (+x) up, and its wall's lowest line (its -x side) flat on the table."""
    yaw = math.radians(yaw_deg)
    X = np.eye(4)
    if lying:
        R = _rot_z(yaw) @ _rot_y(-lying_tilt()) @ _rot_y(math.pi / 2) @ _rot_z(math.pi)
        low = R @ np.array([-CUP_BOTTOM_RADIUS, 0.0, 0.0])        # bottom end of the lowest line
        X[:3, :3], X[:3, 3] = R, (x, y, -low[2])
    else:                   # Drake's RollPitchYaw(0, 0, yaw) matrix, term by term (the zeros' signs too)
        cr, sr, cp, sp, cy, sy = 1.0, 0.0, 1.0, 0.0, math.cos(yaw), math.sin(yaw)
        X[:3, :3] = [[cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
                     [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
                     [-sp, sr * cp, cr * cp]]
        X[:3, 3] = (x, y, 0.0)
    return X


@dataclass
class Solid:
    """An object's primitives placed in the world by `X` (its pose)."""

    prims: tuple
    X: np.ndarray

    def sdf(self, p_W: np.ndarray) -> np.ndarray:
        """Signed distance of world points (N, 3) to the union (negative inside)."""
        p = (np.asarray(p_W, float) - self.X[:3, 3]) @ self.X[:3, :3]
        return np.min(np.stack([q.sdf(p) for q in self.prims]), axis=0)

    def inside(self, p_W: np.ndarray) -> np.ndarray:
        return self.sdf(p_W) <= 0.0

    def samples(self, step: float = 0.004) -> np.ndarray:
        """World points on the primitives' surfaces (the hull of the union is theirs)."""
        p = np.vstack([q.samples(step) for q in self.prims])
        return p @ self.X[:3, :3].T + self.X[:3, 3]

    def hull(self, step: float = 0.004) -> np.ndarray:
        """The vertices (M, 3) of the convex hull of the solid (sampled `step` apart)."""
        from scipy.spatial import ConvexHull

        p = self.samples(step)
        return p[ConvexHull(p).vertices]

    def centroid(self, step: float = 0.002) -> np.ndarray:
        """The volume centroid of the union (on a grid `step` apart)."""
        g = grid_in_box(*self.bounds(), step)
        inside = g[self.inside(g)]
        return inside.mean(axis=0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.samples(0.004)
        return s.min(axis=0) - 0.002, s.max(axis=0) + 0.002


def solid(kind: str, x: float, y: float, yaw_deg: float, *, lying: bool = False, handle: bool = False,
          straws: bool = False, collision: bool = False) -> Solid:
    """The object's solid where it rests on the table (`collision`: see `parts`)."""
    return Solid(parts(kind, handle=handle, straws=straws, collision=collision), rest_pose(x, y, yaw_deg, lying=lying))


def grid_in_box(lo, hi, step: float) -> np.ndarray:
    """Points `step` apart filling the box [lo, hi], off the round numbers the shapes' faces
    lie on (a grid on a face would count a layer of it as inside)."""
    axes = [np.arange(lo[k] + step * 0.5371, hi[k], step) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


# ---- outlines on the table, and the gap between two of them

def footprint(s: Solid, step: float = 0.002) -> list:
    """The solid's outline on the table as convex parts: ('circle', (x, y), r) for a primitive
    whose axis is vertical (a standing cup, a sphere, a disc), ('poly', (K, 2) vertices
    counter-clockwise) for the others (a box, a lying cup, the beak, a handle)."""
    from scipy.spatial import ConvexHull

    out = []
    for q in s.prims:
        circle = q.vertical_circle(s.X)
        if circle is not None:
            out.append(("circle", circle[0], circle[1]))
            continue
        p = q.samples(step) @ s.X[:3, :3].T + s.X[:3, 3]
        xy = p[:, :2]
        out.append(("poly", xy[ConvexHull(xy).vertices]))
    return out


def moved_footprint(f: list, x: float, y: float, yaw_deg: float) -> list:
    """Outline `f` (of an object resting at the origin, yaw 0) turned by `yaw_deg` about the
    origin and moved to (x, y): the outline of the same object resting there (`rest_pose`
    is the same turn and move of the pose at the origin)."""
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    t = np.array([x, y])
    out = []
    for part in f:
        if part[0] == "circle":
            q = R @ np.asarray(part[1]) + t
            out.append(("circle", (float(q[0]), float(q[1])), part[2]))
        else:
            out.append(("poly", part[1] @ R.T + t))
    return out


def _points_to_edges(points: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(N,) distance of each point to the boundary of the polygon V (K, 2)."""
    A = V
    e = np.roll(V, -1, axis=0) - V                                   # (K, 2)
    rel = points[:, None, :] - A[None, :, :]                         # (N, K, 2)
    t = np.clip((rel * e).sum(axis=2) / (e * e).sum(axis=1), 0.0, 1.0)
    d = rel - t[:, :, None] * e
    return np.sqrt((d * d).sum(axis=2)).min(axis=1)


def _inside(points: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(N,) whether each point lies in the convex polygon V (counter-clockwise)."""
    e = np.roll(V, -1, axis=0) - V
    rel = points[:, None, :] - V[None, :, :]
    return np.all(e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0] >= 0.0, axis=1)


def _poly_point_distance(V: np.ndarray, p) -> float:
    """Signed distance of a point to a convex polygon (counter-clockwise), negative inside."""
    q = np.asarray(p, float).reshape(1, 2)
    d = float(_points_to_edges(q, V)[0])
    return -d if _inside(q, V)[0] else d


def _poly_poly_distance(P: np.ndarray, Q: np.ndarray) -> float:
    """Distance between two convex polygons, negative when they overlap."""
    for V, W in ((P, Q), (Q, P)):             # separating axis: an edge normal of either
        e = np.roll(V, -1, axis=0) - V
        n = np.stack([e[:, 1], -e[:, 0]], axis=1)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        if np.any((W @ n.T).min(axis=0) - (V @ n.T).max(axis=0) > 0.0):
            break
    else:
        return -1e-3                          # they overlap (the depth is not needed)
    return float(min(_points_to_edges(P, Q).min(), _points_to_edges(Q, P).min()))


def _part_distance(a, b) -> float:
    if a[0] == "circle" and b[0] == "circle":
        return math.dist(a[1], b[1]) - a[2] - b[2]
    if a[0] == "poly" and b[0] == "poly":
        return _poly_poly_distance(a[1], b[1])
    c, p = (a, b) if a[0] == "circle" else (b, a)
    return _poly_point_distance(p[1], c[1]) - c[2]


def footprint_gap(fa: list, fb: list) -> float:
    """The smallest distance (m) between two outlines (negative: they overlap)."""
    return min(_part_distance(a, b) for a in fa for b in fb)


def footprint_reach(f: list, centre) -> float:
    """The farthest any part of outline `f` reaches from `centre` (a quick bound)."""
    out = 0.0
    for part in f:
        if part[0] == "circle":
            out = max(out, math.dist(part[1], centre) + part[2])
        else:
            out = max(out, float(np.linalg.norm(part[1] - np.asarray(centre), axis=1).max()))
    return out


# ---- a dirty cup's patch, where a scenario moves or sizes it

DIRT_THICKNESS = 0.002
DIRT_BOX_DEG = 20.0                # the patch is made of boxes at most this wide (degrees of the arc)


def cup_radius_at(z: float) -> float:
    """The cup's outer radius at height `z` above its bottom."""
    return CUP_BOTTOM_RADIUS + (CUP_RADIUS - CUP_BOTTOM_RADIUS) * z / CUP_HEIGHT


def dirt_boxes(arc_deg: float, azimuth_deg: float, bottom: float, top: float) -> list[dict]:
    """The thin boxes of a dirt patch on the cup's side covering `arc_deg` about `azimuth_deg`
    (from the cup's +x) from `bottom` to `top` above its bottom: each box's centre `xyz`, its
    `yaw` (about the cup's axis) and `pitch` (the wall's slope) and its `size` (thickness,
    chord, height), in the cup's frame."""
    n = max(1, int(math.ceil(arc_deg / DIRT_BOX_DEG)))
    step = math.radians(arc_deg) / n
    zc = (bottom + top) / 2
    r = cup_radius_at(zc) + DIRT_THICKNESS / 2 + 0.0002
    chord = 2 * r * math.sin(step / 2) + 0.0005            # a little overlap between boxes
    slope = math.atan((CUP_RADIUS - CUP_BOTTOM_RADIUS) / CUP_HEIGHT)
    out = []
    for k in range(n):
        a = math.radians(azimuth_deg) + (k - (n - 1) / 2) * step
        out.append({"xyz": (r * math.cos(a), r * math.sin(a), zc), "yaw": a, "pitch": slope,
                    "size": (DIRT_THICKNESS, chord, top - bottom)})
    return out
