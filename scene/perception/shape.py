"""The shape of partly hidden objects: each perceived object's extent and centroid completed
from its visible part, the shape prior of its kind and the free space the depth image proves.

What the camera gives of an object is its visible surface: the hull of those points (what the
grasp check used before) is too small for an object half hidden behind another (its hidden
part is missing: a descent pushed the duck in robot-4) and too large when its segment took a
neighbour's pixels (a toy block's top face joined to the cup behind it: the cup's hull then
held the whole block and the block's grasp was refused as "blocked by" the cup). `complete`
fits the object's kind's solid (scene/shapes.py, the one home of the dimensions) to the
visible points and keeps it out of the space the camera proves empty:

1. **kind** (`classify`): by colour, the votes of the segment's pixels in CIE Lab - neutral
   white and grey (the cups' walls), green (dirt) and blue (a straw) are a cup's, red the
   block's, yellow the duck's, purple the tower's (orange, on the duck's beak and the tower's
   middle disc, does not vote). Perception does not otherwise tell cups from toys.
2. **pose** (`fit`): the kind's solid resting on the table (a cup upright or lying) at the
   (x, y, yaw) that minimises a robust cost: the mean truncated squared distance of the
   visible points to the solid's surface (`TRUNCATE`: a point farther than that, a
   neighbour's pixel or a flying pixel at a depth edge, costs the same wherever the solid
   is) plus `FREE_WEIGHT` times the fraction of the solid's surface samples in proven free
   space: a sample whose pixel's depth is more than `FREE_TOLERANCE` beyond it (the camera
   sees through it, to the table or another object) is not inside any object. A coarse grid
   around the visible points, then two finer ones around the best pose; all vectorised over
   poses x points in float32, each grid costed by branch and bound (`_best`), a cup's rest
   that is coarsely far worse than the other's refined fit not refined (`REFINE_MARGIN`).
3. **extent**: the fitted solid's surface samples that are not in free space (no visible
   point is added to them: a neighbour's pixels, a mug's handle and noise alike stay out),
   minus those more than `OTHER_DEPTH` inside another fitted solid; two fitted solids that
   enter each other at all (`CUT_DEPTH`) are cut apart by vertical planes (`_cut_overlaps`:
   objects do not interpenetrate). An upright fitted cup's extent also holds its straws'
   visible points (`_add_straws`: the points of a straw's colour above its rim within the
   straws' reach; the prior has no straws, and a neighbour's grasp descended into them), each
   piece of straw a part of its own (scene/grasping.py `Extent`: not in the body's convex hull,
   not dropped onto the table).
   **centroid**: the fitted solid's volume centroid.

An object with fewer than `MIN_POINTS` points, whose colour votes for no kind, or whose best
fit explains fewer than `MIN_INLIER_FRACTION` of its points, keeps the hull of its visible points and their drop onto
the table (`Completion.fitted` is False, `reason` says why): nothing is invented for a shape
perception does not know.

Only what the robot senses decides (the frame's depth, colour, K and camera pose, perception's
masks and table plane); `score` compares a completion with the simulator's true solid (for
benchmarks and tests only): hull IoU, centroid error, and how deep the hull reaches into each
other object's true solid (a hull overlapping another object is what refuses a feasible grasp
as blocked).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from scene import shapes
from scene.camera import world_rays

TRUNCATE = 0.01            # m: a visible point's surface distance is capped here in the fit's cost
FREE_TOLERANCE = 0.01      # m: a surface sample is in free space when the camera sees this far beyond it
FREE_WEIGHT = 1.5          # the free-space term's weight (a whole solid in free space costs 1.5 x all points off)
INLIER = 0.008             # m: a visible point this near the fitted surface is the object's
MIN_INLIER_FRACTION = 0.6  # below this the fit is not trusted (Completion.fitted False)
SAME_OBJECT = 0.02         # m: fitted solids of one kind with centroids this near are one object
OTHER_DEPTH = 0.003        # m: a sample this deep inside another object's fitted solid is not this one's
CUT_DEPTH = 0.0            # m: fitted solids entering each other deeper are cut apart (`_cut_overlaps`: objects do not)
MIN_POINTS = 10            # fewer visible points (every 2nd row and column): nothing is fitted
MAX_POINTS = 250           # visible points used in the fit (a deterministic subsample)
CHUNKS, PROBES = 3, 4      # the fit's branch and bound (`_best`): parts of the cost, poses costed first
REFINE_MARGIN = 0.4        # a cup's rest coarsely this much costlier than the other's refined fit is not refined
SAMPLE_STEP = 0.01         # m: the prior's surface samples (free-space test and hull)
CHROMA_NEUTRAL = 25.0      # Lab chroma below this is white or grey (a cup's wall)
# hue ranges (degrees, Lab) of the colours that vote: (lo, hi, kind)
HUE_VOTES = ((20.0, 48.0, "block"), (72.0, 110.0, "duck"), (110.0, 170.0, "cup"), (280.0, 306.0, "cup"),
             (306.0, 345.0, "tower"))
STRAW_HUES = ((20.0, 48.0), (280.0, 306.0))   # a straw's red and blue (Lab hue, chroma >= CHROMA_NEUTRAL)
STRAW_ABOVE_RIM = 0.005    # m: a straw-coloured point this far above a fitted cup's rim can be its straw's
STRAW_REACH = 0.015        # m: ... when it is at most this much farther from the cup's axis than the straws reach
STRAW_MIN_POINTS = 3       # fewer such points: noise, not a straw
STRAW_LINK = 0.012         # m: straw points this near are one piece of straw
STRAW_LOW = 0.03           # m: a cup holds straws only when that many of them are this near above its rim
STRAW_PAD = 0.001          # m: a flat piece of straw's points padded by this every way
YAWS = {"block": 90.0, "duck": 360.0, "lying": 360.0}       # symmetry period of the yaw (none: round)


@dataclass
class Completion:
    """One perceived object's completed shape (world frame)."""

    kind: str                    # "cup" | "block" | "duck" | "tower" | "unknown"
    fitted: bool                 # the kind's solid was fitted (else the visible hull, `reason`)
    hull: np.ndarray             # (M, 3) the extent: points whose convex hull the checks use
    centroid: np.ndarray         # (3,) volume centroid of the fitted solid (else of the visible points)
    visible_centroid: np.ndarray  # (3,) mean of the visible points
    pose: np.ndarray | None = None   # X_WO of the fitted solid
    lying: bool = False
    cost: float = math.inf
    inliers: float = 0.0         # fraction of the visible points the solid explains
    votes: dict = field(default_factory=dict)
    reason: str = ""
    same_as: int | None = None   # another segment of the same object carries the extent (its index)

    def solid(self) -> shapes.Solid | None:
        if self.pose is None:
            return None
        return shapes.Solid(_prims(self.kind), self.pose)

    def summary(self) -> dict:
        out = {"kind": self.kind, "fitted": self.fitted, "lying": self.lying,
               "centroid": [round(float(c), 4) for c in self.centroid],
               "inliers": round(float(self.inliers), 3)}
        if self.pose is not None:
            out["xy"] = [round(float(self.pose[0, 3]), 4), round(float(self.pose[1, 3]), 4)]
            out["yaw_deg"] = round(math.degrees(math.atan2(self.pose[1, 0], self.pose[0, 0])), 1)
        if self.reason:
            out["reason"] = self.reason
        return out


# ----------------------------------------------------------------------------- the kind

KINDS = ("cup", "block", "duck", "tower")     # kind_codes: 1 + the index here, 0 = no kind's colour


LIGHT_MIN = 30.0            # Lab lightness above which a neutral colour is a cup's wall (white or grey)


def lab_kind_codes(c: np.ndarray) -> np.ndarray:
    """(N,) int8: the kind each colour, CIE Lab (N, 3 float32, `dirt.lab`), votes for (module
    docstring), as 1 + its index in `KINDS`, or 0 for no kind's colour."""
    out = np.zeros(len(c), np.int8)
    chroma = np.hypot(c[:, 1], c[:, 2])
    hue = np.degrees(np.arctan2(c[:, 2], c[:, 1])) % 360.0
    out[(chroma < CHROMA_NEUTRAL) & (c[:, 0] > LIGHT_MIN)] = 1 + KINDS.index("cup")
    strong = chroma >= CHROMA_NEUTRAL
    for lo, hi, kind in HUE_VOTES:
        out[strong & (hue >= lo) & (hue < hi)] = 1 + KINDS.index(kind)
    return out


@lru_cache(maxsize=1)
def _kind_table() -> tuple[np.ndarray, np.ndarray]:
    """`lab_kind_codes` tabulated on OpenCV's 8-bit Lab (`dirt.lab_bytes`): it depends on a
    colour's lightness only through L* > LIGHT_MIN, so (whether each L byte is that light (256,),
    the codes of every (a, b) byte pair for a dark and a light colour (2, 65536))."""
    from scene.perception.dirt import lab_units

    q = np.zeros((2, 65536, 3), np.uint8)
    q[1, :, 0] = 255
    q[:, :, 1] = np.arange(65536) >> 8
    q[:, :, 2] = np.arange(65536) & 255
    codes = lab_kind_codes(lab_units(q.reshape(-1, 3))).reshape(2, 65536)
    lq = np.zeros((256, 3), np.uint8)
    lq[:, 0] = np.arange(256)
    return (lab_units(lq)[:, 0] > LIGHT_MIN).astype(np.intp), codes


def kind_codes(rgb: np.ndarray) -> np.ndarray:
    """(N,) int8: the kind each pixel's colour (N, 3 uint8) votes for (module docstring), as
    1 + its index in `KINDS`, or 0 for no kind's colour: `lab_kind_codes(lab(rgb))`, by
    look-up (the same codes, checked on all 2^24 colours)."""
    from scene.perception.dirt import lab_bytes

    if len(rgb) == 0:
        return np.zeros(0, np.int8)
    light, codes = _kind_table()
    b = lab_bytes(np.asarray(rgb, np.uint8).reshape(-1, 3))
    return codes[light[b[:, 0]], (b[:, 1].astype(np.intp) << 8) | b[:, 2]]


def votes_of(codes: np.ndarray) -> dict[str, int]:
    """Per kind, how many of the `kind_codes` vote for it."""
    counts = np.bincount(np.asarray(codes, np.int64), minlength=len(KINDS) + 1)
    return {k: int(counts[i + 1]) for i, k in enumerate(KINDS)}


def colour_votes(rgb: np.ndarray) -> dict[str, int]:
    """Per kind, how many of the pixels (N, 3 uint8) have its colour (module docstring)."""
    if len(rgb) == 0:
        return {}
    return votes_of(kind_codes(rgb))


def classify(rgb: np.ndarray) -> tuple[str, dict]:
    """(kind, votes) of an object from its pixels' colours: the kind with most votes, or
    "unknown" when fewer than a quarter of the pixels vote at all."""
    votes = colour_votes(rgb)
    return kind_of(votes, len(rgb)), votes


def kind_of(votes: dict[str, int], pixels: int) -> str:
    """The kind with most `votes` among `pixels` pixels, or "unknown" when fewer than a
    quarter of them vote at all (`classify`'s rule)."""
    total = sum(votes.values())
    if total == 0 or total < 0.25 * pixels:
        return "unknown"
    return max(sorted(votes), key=lambda k: votes[k])


def kind_mask(rgb: np.ndarray, kind: str) -> np.ndarray:
    """(N,) whether each pixel has a colour of `kind` (as `colour_votes` counts them)."""
    return kind_codes(rgb) == 1 + KINDS.index(kind)


# ----------------------------------------------------------------------------- the priors

def _prims(kind: str) -> tuple:
    return shapes.parts(kind)


@lru_cache(maxsize=None)
def _prior(kind: str, lying: bool):
    """(surface samples (M, 3), volume centroid (3,)) of the kind's solid in its own frame
    (`lying` is part of the key only: the pose decides how it rests)."""
    s = shapes.Solid(_prims(kind), np.eye(4))
    return s.samples(SAMPLE_STEP), s.centroid(0.003)


def _poses(x, y, yaw_deg, X0: np.ndarray, z0: float) -> np.ndarray:
    """(P, 4, 4) poses: the rest pose `X0` (at the origin, yaw 0) turned by each yaw and moved
    to (x, y) on a table at height z0 (rest_pose is that turn and move)."""
    a = np.radians(yaw_deg)
    c, s = np.cos(a), np.sin(a)
    P = len(a)
    Rz = np.zeros((P, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    X = np.zeros((P, 4, 4))
    X[:, :3, :3] = Rz @ X0[:3, :3]
    X[:, :3, 3] = (Rz @ X0[:3, 3]) + np.stack([x, y, np.full(P, z0)], axis=1)
    X[:, 3, 3] = 1.0
    return X


def _sdf_many(prims, X: np.ndarray, p_W: np.ndarray) -> np.ndarray:
    """(P, N) signed distance of the points p_W (N, 3) to the solid at each pose X (P, 4, 4),
    in the inputs' float type (the fit's: float32)."""
    local = (p_W[None, :, :] - X[:, None, :3, 3]) @ X[:, :3, :3]      # R^T (p - t), batched
    flat = local.reshape(-1, 3)
    d = np.min(np.stack([_prim_sdf(q, flat) for q in prims]), axis=0)
    return d.reshape(len(X), len(p_W))


def _prim_sdf(q, p: np.ndarray) -> np.ndarray:
    """A primitive's signed distance (scene/shapes.py) at object-frame points (N, 3), in
    their float type. A frustum's frame change is done here: its own `local` is a matmul of
    (N, 3) by (3, 3), which NumPy hands to the threaded BLAS (five to ten times an einsum's CPU
    on a busy machine), and most frusta of the priors are not turned."""
    if not isinstance(q, shapes.Frustum):
        return q.sdf(p)
    R = np.asarray(q.R)
    loc = p - np.asarray(q.t, p.dtype)
    if not np.array_equal(R, np.eye(3)):
        loc = np.einsum("nj,jk->nk", loc, R.astype(p.dtype))
    return shapes._trapezoid_sdf(np.hypot(loc[:, 0], loc[:, 1]), loc[:, 2], q.r0, q.r1, q.z0, q.z1)


class FreeSpace:
    """What the depth image proves empty: a world point is free when its pixel's depth lies
    more than `FREE_TOLERANCE` beyond it (the camera sees through it). Pixels without a
    return, and points outside the image or behind the camera, prove nothing."""

    def __init__(self, depth: np.ndarray, K: np.ndarray, X_WC: np.ndarray):
        d = np.asarray(depth, np.float32)
        self.h, self.w = d.shape
        # one flat image with a last pixel that proves nothing (what points off the image read)
        self.flat = np.append(np.where(np.isfinite(d) & (d > 0), d, np.float32(-np.inf)).ravel(),
                              np.float32(-np.inf))
        K = np.asarray(K, float)
        X_WC = np.asarray(X_WC, float)
        # pixel coordinates straight from world points: P = K R_CW, q = -K R_CW t
        R_CW = X_WC[:3, :3].T
        self.P = (K @ R_CW).astype(np.float32)
        self.q = (-(K @ R_CW) @ X_WC[:3, 3]).astype(np.float32)
        self.zrow = R_CW[2].astype(np.float32)
        self.z0 = np.float32(-R_CW[2] @ X_WC[:3, 3])

    def free(self, p_W: np.ndarray) -> np.ndarray:
        """(...,) whether each world point (..., 3) is proven free."""
        shape = p_W.shape[:-1]
        p = np.asarray(p_W, np.float32).reshape(-1, 3)
        return self.free_uvw(np.einsum("nj,kj->nk", p, self.P) + self.q).reshape(shape)

    def free_uvw(self, uvw: np.ndarray) -> np.ndarray:
        """(...,) `free` of points given by their homogeneous pixel coordinates (..., 3) (K R_CW p + q)."""
        z = uvw[..., 2]                                  # the camera depth (K's last row is 0 0 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.floor(uvw[..., 0] / z + 0.5)
            v = np.floor(uvw[..., 1] / z + 0.5)
        ok = (z > 1e-3) & (u >= 0) & (u < self.w) & (v >= 0) & (v < self.h)
        idx = np.where(ok, v * self.w + u, len(self.flat) - 1).astype(np.int64)
        return self.flat[idx] > z + np.float32(FREE_TOLERANCE)


def _terms(prims, X, pts, samples_local, free: FreeSpace) -> tuple[np.ndarray, np.ndarray]:
    """(P,) and (P,): per pose X (P, 4, 4), the sum over the points `pts` (N, 3) of their
    truncated squared distances to the solid's surface (in units of TRUNCATE^2) and how many
    of the samples (M, 3, the solid's frame) are in free space. All float32."""
    d = _sdf_many(prims, X, pts)
    fit = np.minimum(d * d, np.float32(TRUNCATE * TRUNCATE)).sum(axis=1) / np.float32(TRUNCATE * TRUNCATE)
    # the samples straight to pixel coordinates: K R_CW (R s + t) + q = (P R) s + (P t + q)
    # (batched matmuls: NumPy's small-matrix loop, not the threaded BLAS)
    PR_T = (free.P @ X[:, :3, :3]).transpose(0, 2, 1)
    b = X[:, None, :3, 3] @ free.P.T + free.q
    return fit, free.free_uvw(samples_local[None] @ PR_T + b).sum(axis=1)


def _cost(prims, X, pts, samples_local, free: FreeSpace) -> np.ndarray:
    """(P,) the fit's cost of each pose (module docstring, step 2)."""
    fit, n_free = _terms(prims, X, pts, samples_local, free)
    return fit / len(pts) + FREE_WEIGHT * n_free / len(samples_local)


def _best(prims, X, pts, samples_local, free: FreeSpace) -> tuple[int, float]:
    """(index, cost) of the pose of X with the lowest `_cost` (the first of equal ones), by
    branch and bound: both terms are sums of non-negative parts, so a pose's cost summed over
    the first c of `CHUNKS` interleaved parts of the points and samples is a lower bound of
    its cost. The `PROBES` poses lowest on the first part's bound are costed in full, and a
    pose whose bound exceeds the best of them is dropped before its next part is summed. It
    finds the pose costing all of them would (to float32 rounding: the cost is summed in
    parts), for about a tenth less CPU (on the fine grids most poses cost within a few times
    the best, so few are dropped early)."""
    n, m = len(pts), len(samples_local)
    bound = np.zeros(len(X))
    alive = np.arange(len(X))
    best = math.inf
    for c in range(CHUNKS):
        fit, n_free = _terms(prims, X[alive], pts[c::CHUNKS], samples_local[c::CHUNKS], free)
        bound[alive] += fit / n + FREE_WEIGHT * n_free / m
        if c == 0:
            probes = alive[np.argsort(bound[alive], kind="stable")[:PROBES]]
            best = float(_cost(prims, X[probes], pts, samples_local, free).min())
        alive = alive[bound[alive] <= best + 1e-5]        # (the margin: float32 rounding of the sums)
    k = int(alive[np.argmin(bound[alive])])
    return k, float(bound[k])


def _levels(kind: str, lying: bool, pts32: np.ndarray, free: FreeSpace, z0: float, centre: np.ndarray):
    """One rest (upright or lying) of the kind's solid searched coarse to fine: yields the
    (cost, pose) of each level's best pose. A coarse grid around `centre` (a third of the
    points and samples), then two finer ones around the best pose so far."""
    prims = _prims(kind)
    samples = _prior(kind, lying)[0].astype(np.float32)
    X0 = shapes.rest_pose(0.0, 0.0, 0.0, lying=lying)
    period = YAWS.get("lying" if lying else kind)
    span, step = 0.05, 0.0125
    yaws = np.arange(0.0, period, 30.0 if period > 90 else 15.0) if period else np.zeros(1)
    yaw_step = (yaws[1] - yaws[0]) if len(yaws) > 1 else 0.0
    for level in range(3):
        g = np.arange(-span, span + 1e-9, step)
        gx, gy, gyaw = np.meshgrid(centre[0] + g, centre[1] + g, yaws, indexing="ij")
        X = _poses(gx.ravel(), gy.ravel(), gyaw.ravel(), X0, z0)
        thin = 3 if level == 0 else 1          # the coarse grid on a third of the points and samples
        k, cost = _best(prims, X.astype(np.float32), pts32[::thin], samples[::thin], free)
        yield cost, X[k]
        centre = np.array([gx.ravel()[k], gy.ravel()[k]])
        yaw_c = gyaw.ravel()[k]
        span, step = step, step / 4
        if yaw_step:
            yaw_step /= 4
            yaws = yaw_c + np.array([-2, -1, 0, 1, 2]) * yaw_step


def fit(kind: str, pts: np.ndarray, free: FreeSpace, z0: float, towards_camera: np.ndarray):
    """(cost, pose X_WO, lying) of the kind's solid best explaining the visible points `pts`
    (N, 3) without entering free space; `towards_camera` is the unit (x, y) direction from the
    points to the camera (the hidden part lies away from it). The lowest cost of every level
    of every rest (`_levels`); a cup's rests are searched coarsely first, and one whose coarse
    cost exceeds the other's refined cost by more than `REFINE_MARGIN` is not refined (the
    refinement lowered a cost by at most 0.31 on the bench's frames, and the coarse costs of
    the rests a cup is not in were at least 0.59 above the refined one). The cost is computed
    in float32 (its terms are means of values in [0, 1]; on the bench's frames the poses are
    those of float64)."""
    pts32 = np.asarray(pts, np.float32)
    centre = np.median(pts[:, :2], axis=0) - 0.02 * towards_camera
    searches = {lying: _levels(kind, lying, pts32, free, z0, centre)
                for lying in ((False, True) if kind == "cup" else (False,))}
    coarse = {lying: next(s) for lying, s in searches.items()}
    best = (math.inf, None, False)
    for lying in sorted(coarse, key=lambda r: coarse[r][0]):
        if coarse[lying][0] > best[0] + REFINE_MARGIN:
            continue
        for cost, X in itertools.chain([coarse[lying]], searches[lying]):
            if cost < best[0]:
                best = (cost, X, lying)
    return best


# ----------------------------------------------------------------------------- completion

def object_points(depth, K, X_WC, mask: np.ndarray, stride: int = 2):
    """(points (N, 3) world, flat pixel indices (N,)) of the mask's pixels with a depth, every
    `stride`-th row and column (only those rows and columns are read)."""
    depth = np.asarray(depth)
    d = depth[::stride, ::stride]
    m = mask[::stride, ::stride] & np.isfinite(d) & (d > 0)
    rx, ry, rz = (r[::stride, ::stride][m] for r in world_rays(depth.shape, np.asarray(K, float), np.asarray(X_WC, float)))
    t = np.asarray(X_WC, float)[:3, 3]
    d = d[m].astype(float)
    rows, cols = np.nonzero(m)
    pix = rows * (stride * depth.shape[1]) + cols * stride
    return np.stack([t[0] + d * rx, t[1] + d * ry, t[2] + d * rz], axis=1), pix


def table_height(plane) -> float:
    """The table top's height (world z) from perception's plane (n . p + offset = 0)."""
    if plane is None:
        return 0.0
    return float(-plane.offset / plane.normal[2])


def visible_hull(pts: np.ndarray, z0: float) -> np.ndarray:
    """The visible points and their drop onto the table (what the checks used before)."""
    drop = pts.copy()
    drop[:, 2] = z0
    return np.vstack([pts, drop])


def complete(frame, perception) -> list[Completion]:
    """Each of `perception.objects` completed (module docstring), in order."""
    free = FreeSpace(frame.depth, frame.K, frame.X_WC)
    z0 = table_height(perception.plane)
    cam_xy = np.asarray(frame.X_WC, float)[:2, 3]
    rgb = np.asarray(frame.rgb)[:, :, :3].reshape(-1, 3)
    out = [complete_one(o.mask, frame, rgb, free, z0, cam_xy) for o in perception.objects]
    # one object seen as two segments (a block's front face and its top face at a grazing
    # view): fitted solids of one kind whose centroids lie within SAME_OBJECT are refitted to
    # the segments' union, which the largest segment carries (the others' `same_as`)
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(out):
        if not c.fitted:
            continue
        for root, members in groups.items():
            r = out[root]
            if r.kind == c.kind and any(np.linalg.norm(out[m].centroid - c.centroid) < SAME_OBJECT for m in members):
                members.append(i)
                break
        else:
            groups[i] = [i]
    for members in groups.values():
        if len(members) < 2:
            continue
        carrier = max(members, key=lambda m: perception.objects[m].pixels)
        mask = np.logical_or.reduce([perception.objects[m].mask for m in members])
        merged = complete_one(mask, frame, rgb, free, z0, cam_xy)
        if not merged.fitted:
            continue
        out[carrier] = merged
        for m in members:
            if m != carrier:
                out[m].same_as = carrier
    # space another object fills is not this one's: a fitted extent loses the samples that lie
    # inside another fitted solid (the visible hulls of unfitted objects stay as they are)
    solids = [c.solid() if c.fitted and c.same_as is None else None for c in out]
    for i, c in enumerate(out):
        if not c.fitted or c.same_as is not None:
            continue
        keep = np.ones(len(c.hull), bool)
        for j, s in enumerate(solids):
            if j != i and s is not None and out[j].same_as is None:
                keep &= s.sdf(c.hull) > -OTHER_DEPTH
        if len(c.hull) and keep.sum() >= 4:
            c.hull = c.hull[keep]
    _cut_overlaps(out, solids)
    _add_straws(out, frame, z0)
    return out


_PAD = STRAW_PAD * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))   # a cube's corners


@lru_cache(maxsize=None)
def _straw_reach() -> tuple[np.ndarray, np.ndarray]:
    """(heights, radii): how far from a cup's axis its straws (scene/shapes.py STRAWS) reach at
    each height above its base, in 1 cm bins (the cup is round: its yaw, so the straws'
    direction, is unknown)."""
    s = shapes.Solid(shapes.STRAWS, np.eye(4)).samples(0.003)
    r = np.hypot(s[:, 0], s[:, 1])
    edges = np.arange(0.0, float(s[:, 2].max()) + 0.01, 0.01)
    idx = np.clip(np.digitize(s[:, 2], edges) - 1, 0, len(edges) - 1)
    reach = np.zeros(len(edges))
    np.maximum.at(reach, idx, r)
    return edges, reach


def straw_mask(rgb: np.ndarray) -> np.ndarray:
    """(N,) whether each pixel (N, 3 uint8) has a straw's colour (`STRAW_HUES`)."""
    from scene.perception.dirt import lab

    if len(rgb) == 0:
        return np.zeros(0, bool)
    c = lab(np.asarray(rgb, np.uint8).reshape(-1, 3))
    hue = np.degrees(np.arctan2(c[:, 2], c[:, 1])) % 360.0
    out = np.hypot(c[:, 1], c[:, 2]) >= CHROMA_NEUTRAL
    return out & np.logical_or.reduce([(hue >= lo) & (hue < hi) for lo, hi in STRAW_HUES])


def _add_straws(out: list[Completion], frame, z0: float) -> None:
    """A fitted cup's straws (issue 24): the cup's prior has none (a cup may hold them or not),
    yet they stand up to 11 cm above its rim and 2 cm past it, where a neighbour's grasp
    descends. The visible points of a straw's colour (anywhere in the image: a straw's top is
    above perception's band, in no segment) more than `STRAW_ABOVE_RIM` above an upright
    fitted cup's rim and within `STRAW_REACH` of where its straws can reach (at any yaw) join
    that cup's extent, among the cups some of them are seen leaving (`STRAW_LOW`): each
    connected piece the cup's it is seen leaving, a piece whose foot is hidden point by point
    the nearest cup's; nothing but a straw is of those colours up
    there (the block is 6 cm high). Each piece is a part of the extent of its own
    (scene/grasping.py `Extent`): the convex hull of a cup and a straw leaning over a
    neighbour covered the space under the straw, down into the neighbour (gen-0-071, -109,
    -127). In place."""
    cups = [i for i, c in enumerate(out) if c.fitted and c.same_as is None and c.kind == "cup"
            and not c.lying and c.pose is not None]
    if not cups:
        return
    depth = np.asarray(frame.depth)
    rgb = np.asarray(frame.rgb)[::2, ::2, :3]
    m = np.zeros(depth.shape, bool)
    m[::2, ::2] = straw_mask(rgb.reshape(-1, 3)).reshape(rgb.shape[:2])
    if not m.any():
        return
    pts, _ = object_points(depth, frame.K, frame.X_WC, m)
    pts = pts[pts[:, 2] > z0 + shapes.CUP_HEIGHT + STRAW_ABOVE_RIM]
    if not len(pts):
        return
    edges, reach = _straw_reach()
    slack = np.full((len(cups), len(pts)), np.inf)
    low = np.zeros((len(cups), len(pts)), bool)
    for k, i in enumerate(cups):
        X = out[i].pose
        loc = (pts - X[:3, 3]) @ X[:3, :3]
        b = np.digitize(loc[:, 2], edges) - 1
        ok = (b >= 0) & (b < len(edges))
        s = np.hypot(loc[:, 0], loc[:, 1]) - reach[np.clip(b, 0, len(edges) - 1)]
        slack[k] = np.where(ok & (s <= STRAW_REACH), s, np.inf)
        # straws leave the cup near its axis: a cup none are seen leaving has none (the tops of
        # a neighbour's straws leaning over it are not its own)
        low[k] = np.isfinite(slack[k]) & (loc[:, 2] < shapes.CUP_HEIGHT + STRAW_LOW)
        if low[k].sum() < STRAW_MIN_POINTS:
            slack[k] = np.inf
            low[k] = False
    # a straw is one piece from the rim up: each connected piece (points `STRAW_LINK` apart) is
    # the cup's it is seen leaving (most of its points just above the rim), and only a piece
    # seen leaving none (its foot hidden) goes point by point to the nearest cup's reach
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(pts).query_pairs(STRAW_LINK, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(pts), len(pts)))
    _, piece = connected_components(graph, directed=False)
    best = np.argmin(slack, axis=0)
    for c in np.unique(piece):
        sel = piece == c
        feet = low[:, sel].sum(axis=1)
        if feet.max() > 0:
            best[sel] = int(np.argmax(feet))      # (its points within that cup's reach)
    from scipy.spatial import ConvexHull

    from scene.grasping import Extent

    for k, i in enumerate(cups):
        sel = (best == k) & np.isfinite(slack[k])
        if sel.sum() < STRAW_MIN_POINTS:
            continue
        # each piece of straw a part of its own (grasping.Extent), not in the body's convex hull:
        # the hull of a cup and a straw leaning over a neighbour covers the space under the
        # straw, which the camera sees empty or as the neighbour. A straw is straight and the
        # cup holds it: a piece is continued down its line to the rim (`_straw_foot`: its part
        # hidden between them, by the cup's rim or a neighbour, is there too); a flat piece (a
        # line of points one column wide is no solid) has each point padded by `STRAW_PAD`
        X = out[i].pose
        parts = []
        for c in np.unique(piece[sel]):
            q = pts[sel & (piece == c)]
            foot = _straw_foot(q, X)
            if foot is not None:
                q = np.vstack([q, foot])
            try:        # only their hull's vertices: the part's convex hull is the same
                q = q[ConvexHull(q).vertices]
            except Exception:  # noqa: BLE001 - flat (a line of points): padded, a solid
                q = (q[:, None, :] + _PAD[None]).reshape(-1, 3)
            parts.append(q)
        body = np.asarray(out[i].hull)
        out[i].hull = Extent(np.vstack([body] + parts), len(body), [len(q) for q in parts])


def _straw_foot(q: np.ndarray, X: np.ndarray) -> np.ndarray | None:
    """Where the line of a piece of straw (its points `q`, their principal axis) meets the rim
    plane of the upright cup at pose `X` (1, 3), or None when it leans less than 45 degrees
    from the table or meets that plane outside the rim (not this cup's straw's line), or the
    piece is too short to give a line."""
    if len(q) < STRAW_MIN_POINTS:
        return None
    m = q.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((q - m).T))
    d = v[:, -1]
    if np.ptp((q - m) @ d) < 2 * STRAW_LINK or abs(d[2]) < math.sqrt(0.5):
        return None
    rim = X[2, 3] + shapes.CUP_HEIGHT
    foot = m + d * (rim - m[2]) / d[2]
    if np.hypot(*(foot[:2] - X[:2, 3])) > shapes.CUP_RADIUS:
        return None
    return foot[None]


def _cut_overlaps(out: list[Completion], solids: list) -> None:
    """Fitted solids that enter each other more than `CUT_DEPTH` (objects do not): the space
    both claim is neither's for sure, and dropping one extent's samples inside the other solid
    (above) is not enough, since a hull is convex and spans the samples left on either side of
    it (a lying cup's hull reached 34 mm into the block it was fitted through). Each extent of
    such a pair is cut by the vertical plane of the other solid's face towards it (normal to the
    line between their centroids on the table, through the other's surface sample farthest
    towards it): its hull then stays on its own side, its drop onto the table too (the plane is
    vertical). Any entering counts: two cups 1 mm apart, each fitted a few mm off, entered each
    other 1.3 mm, and the hull of the more hidden one reached 5.7 mm into the other true cup
    (gen-0-035; its grasp refused as blocked). In place."""
    idx = [i for i, s in enumerate(solids) if s is not None]
    if len(idx) < 2:
        return
    surf = {i: _prior(out[i].kind, out[i].lying)[0] @ out[i].pose[:3, :3].T + out[i].pose[:3, 3] for i in idx}
    reach = {i: float(np.linalg.norm(surf[i][:, :2] - out[i].centroid[:2], axis=1).max()) for i in idx}
    cuts: dict[int, list] = {i: [] for i in idx}
    for a, b in itertools.combinations(idx, 2):
        n = out[b].centroid[:2] - out[a].centroid[:2]
        dist = float(np.linalg.norm(n))
        if dist > reach[a] + reach[b] or dist < 1e-9:
            continue
        if not (solids[a].sdf(surf[b]).min() < -CUT_DEPTH or solids[b].sdf(surf[a]).min() < -CUT_DEPTH):
            continue
        n = n / dist
        cuts[a].append((n, float((surf[b][:, :2] @ n).min())))       # b's face towards a
        cuts[b].append((-n, float((-surf[a][:, :2] @ n).min())))     # a's face towards b
    for i, planes in cuts.items():
        c = out[i]
        if not planes or not len(c.hull):
            continue
        keep = np.ones(len(c.hull), bool)
        for n, face in planes:
            keep &= c.hull[:, :2] @ n <= face
        if keep.sum() >= 4:
            c.hull = c.hull[keep]


def complete_one(mask, frame, rgb_flat, free: FreeSpace, z0: float, cam_xy) -> Completion:
    pts, pix = object_points(frame.depth, frame.K, frame.X_WC, mask)
    if len(pts) == 0:
        return Completion("unknown", False, np.zeros((0, 3)), np.zeros(3), np.zeros(3), reason="no points")
    colours = rgb_flat[pix]
    vis_c = pts.mean(axis=0)
    if len(pts) < MIN_POINTS:          # a speck: no shape is fitted to it (nor is it an obstacle)
        return Completion("unknown", False, visible_hull(pts, z0), vis_c, vis_c, reason=f"only {len(pts)} points")
    kind, votes = classify(colours)
    if kind == "unknown":
        return Completion(kind, False, visible_hull(pts, z0), vis_c, vis_c, votes=votes,
                          reason="its colour is no known kind's")
    sel = np.linspace(0, len(pts) - 1, min(MAX_POINTS, len(pts))).astype(int)
    to_cam = cam_xy - vis_c[:2]
    to_cam = to_cam / max(float(np.linalg.norm(to_cam)), 1e-9)
    cost, X, lying = fit(kind, pts[sel], free, z0, to_cam)
    solid = shapes.Solid(_prims(kind), X)
    d = solid.sdf(pts)
    inliers = float(np.mean(np.abs(d) <= INLIER))
    if inliers < MIN_INLIER_FRACTION:
        return Completion(kind, False, visible_hull(pts, z0), vis_c, vis_c, X, lying, cost, inliers, votes,
                          reason=f"the {kind} fits only {inliers:.0%} of its points")
    samples, c_local = _prior(kind, lying)
    s_W = samples @ X[:3, :3].T + X[:3, 3]
    centroid = X[:3, :3] @ c_local + X[:3, 3]
    hull = s_W[~free.free(s_W)]
    return Completion(kind, True, hull, centroid, vis_c, X, lying, cost, inliers, votes)


def completed_extents(frame, perception, ids) -> tuple[dict, dict, dict]:
    """(clouds, axes, centres) of each perceived object (`ids[i]` names
    `perception.objects[i]`; None ids are skipped):
    - clouds: track id -> the completed extent's points, what the grasp check's obstacles are
      built from (scene/grasping.py `obstacle_hulls`: the convex hull of these points and their
      drop onto the table, or their base's drop alone where the whole drop reaches into
      another). A segment whose object another segment carries (`Completion.same_as`) gets
      none: it is no obstacle of its own;
    - axes: track id -> the axis (unit (2,) in the table plane) of each object fitted as a lying
      cup, along which a grasp closes (scene/grasping.py, `GraspPlanner.plan`'s `along`);
    - centres: track id -> the completed centroid (3,) of each object fitted as a cup, lying or
      upright, where a grasp of it aims once it is partly hidden (`scene.grasping.aim`): a lying
      cup seen in part had its visible points' mean 5 cm from its middle in gen-1-000, the
      completion's 1.9 cm; a partly hidden upright cup's grasp lands a median 2.3 mm off its axis
      aimed at the completion, 5.5 mm aimed at the visible points (`dishbot bench perception
      --generated 200 --seed 3`, "grasp aim"; docs/drake-world.md, "The hand closes around the
      target point")."""
    clouds, axes, centres = {}, {}, {}
    for c, tid in zip(complete(frame, perception), ids):
        if tid is None or c.same_as is not None:
            continue
        if len(c.hull):
            clouds[tid] = c.hull
        if not (c.fitted and c.kind == "cup" and c.pose is not None):
            continue
        if c.lying:
            a = np.asarray(c.pose, float)[:2, 2]
            if np.linalg.norm(a) <= 1e-6:
                continue
            axes[tid] = a / np.linalg.norm(a)
        centres[tid] = np.asarray(c.centroid, float)
    return clouds, axes, centres


def completed_clouds(frame, perception, ids) -> dict:
    """Track id -> the completed extent's points (`completed_extents`' clouds)."""
    return completed_extents(frame, perception, ids)[0]


# ----------------------------------------------------------------------------- the image

OUTLINE_RING = 32          # points per circle of a frustum's outline (`image_silhouette`)
OUTLINE_SPHERE = 96        # points on a sphere's outline samples


def _outline(q) -> np.ndarray:
    """Points (M, 3, object frame) whose convex hull is the primitive `q` (convex itself): a
    frustum's two rims, a box's corners, points on a sphere."""
    if isinstance(q, shapes.Frustum):
        t = np.linspace(0.0, 2 * math.pi, OUTLINE_RING, endpoint=False)
        ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
        p = np.vstack([ring * [q.r0, q.r0, 0.0] + [0.0, 0.0, q.z0], ring * [q.r1, q.r1, 0.0] + [0.0, 0.0, q.z1]])
        return p @ np.asarray(q.R).T + np.asarray(q.t)
    if isinstance(q, shapes.Box):
        corners = np.array(list(itertools.product((-0.5, 0.5), repeat=3)))
        return np.asarray(q.c) + corners * np.asarray(q.size)
    k = np.arange(OUTLINE_SPHERE) + 0.5                 # a Fibonacci sphere, as Sphere.samples
    phi = np.arccos(1 - 2 * k / OUTLINE_SPHERE)
    th = math.pi * (1 + 5 ** 0.5) * k
    return np.asarray(q.c) + q.r * np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def image_silhouette(c: Completion, K, X_WC, shape) -> np.ndarray | None:
    """(H, W) bool: where the fitted solid of `c` would be seen if nothing hid it - each of its
    primitives (convex) projected through the camera (K, X_WC) and filled as the convex hull
    of its projected outline, their union. None when `c` has no fitted solid or a primitive
    reaches behind the camera."""
    import cv2

    if not c.fitted or c.pose is None:
        return None
    K = np.asarray(K, np.float64)
    X_WC = np.asarray(X_WC, np.float64)
    X = np.asarray(c.pose, np.float64)
    out = np.zeros(shape, np.uint8)
    for q in _prims(c.kind):
        p_W = _outline(q) @ X[:3, :3].T + X[:3, 3]
        p_C = (p_W - X_WC[:3, 3]) @ X_WC[:3, :3]
        if np.any(p_C[:, 2] <= 1e-6):
            return None
        uv = np.stack([K[0, 0] * p_C[:, 0] / p_C[:, 2] + K[0, 2], K[1, 1] * p_C[:, 1] / p_C[:, 2] + K[1, 2]], axis=1)
        cv2.fillConvexPoly(out, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return out.astype(bool)


def image_depth(c: Completion, K, X_WC, v: np.ndarray, u: np.ndarray, steps: int = 40) -> np.ndarray:
    """(N,) the camera depth (z) at which the rays of pixels (v, u) enter the fitted solid of
    `c` (sphere-traced on its signed distance), NaN where they miss it (or nothing is fitted)."""
    s = c.solid()
    out = np.full(len(v), np.nan)
    if not c.fitted or s is None or not len(v):
        return out
    K = np.asarray(K, np.float64)
    X_WC = np.asarray(X_WC, np.float64)
    d_C = np.stack([(np.asarray(u, float) - K[0, 2]) / K[0, 0], (np.asarray(v, float) - K[1, 2]) / K[1, 1],
                    np.ones(len(v))], axis=1)
    d_W = np.einsum("nj,kj->nk", d_C, X_WC[:3, :3])     # world direction per unit camera depth
    o = X_WC[:3, 3]
    step = np.linalg.norm(d_W, axis=1)
    # from 0.25 m nearer than the solid's origin (the solid lies within 0.2 m of it) to 0.25 m
    # beyond, along each ray (the distances along the ray are z * step)
    reach = float(np.linalg.norm(np.asarray(c.pose)[:3, 3] - o))
    z = np.maximum(reach - 0.25, 0.01) / step
    for _ in range(steps):
        dist = s.sdf(o + z[:, None] * d_W)
        going = (dist > 5e-4) & (z * step < reach + 0.25)
        if not going.any():
            break
        z = np.where(going, z + dist / step, z)
    hit = s.sdf(o + z[:, None] * d_W) <= 1e-3
    out[hit] = z[hit]
    return out
