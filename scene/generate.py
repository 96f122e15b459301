"""Generated tabletop scenes for evaluation: seeded, physically valid, YAML the loader accepts.

`generate(count, seed, objects=(2, 16))` gives `count` scenes, scene k drawn from
`numpy.random.default_rng([seed, k, attempt])` alone, so the same seed gives the same bytes
and scene k does not depend on how many were asked for (`dishbot scenes generate`,
`dishbot bench perception --generated N`). Each scene has:

- **a camera** within `CAMERA_RANGE` (docs/drake-world.md, "Generated scenes"): looking at a
  point of the table near the middle of the placement box from 0.42-0.70 m away horizontally,
  from up to 35 degrees either side of the default camera's direction, 0.22-0.65 m above the
  table; a third of the scenes are low (0.22-0.32 m: the camera looks along the table, objects
  hide each other more);
- **2-16 objects** (`objects`): standing cups, mugs (a cup with a handle), cups with straws,
  lying cups, the three toys; each cup dirty with probability 1/2, its patch the model's or
  one of another width (20-140 degrees), direction and height; every yaw;
- **a layout**: `scatter` (anywhere), `pairs` (toys and cups put just in front of or behind a
  cup as the camera sees it, many touching: 1-4 mm apart) or `rows` (rows across the view,
  1-10 mm gaps: the dense grids).

Validity, for every scene (not only a sample): every object stands where the loader allows
(the placement box, within the arm's reach, `scene.scenario`), entirely in the camera's image
and at least `MIN_RANGE_M` from it (the Kinect returns nothing nearer than 0.4 m); no two
objects' collision shapes come closer than the loader's 1 mm on the table (`footprint_gap` of
their collision outlines: the solids of scene/shapes.py, exact for discs, the block's square, a
lying cup's trapezoid, the duck's spheres and beak, a mug's handle; so the visual outlines the
loader checks are 1 mm apart too); every object rests in its stable pose on the table
(nothing stands on anything), so nothing interpenetrates and nothing can topple another. The
text is parsed back with `parse_scenario` before it is returned. Settling in Drake is checked
on samples (`tests/test_generate.py`, `dishbot scenes generate --check N`: scene/settle.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from scene.camera import camera_pose, intrinsics
from scene.shapes import rest_pose
from scene.scenario import (MIN_GAP_M, WORKSPACE_X, WORKSPACE_Y, ObjectSpec, Scenario, footprint_centre,
                            footprint_gap, object_footprint, object_solid, parse_scenario, reachable)

# The documented range of camera poses (docs/drake-world.md, "Generated scenes").
CAMERA_RANGE = {
    "target_x": (0.45, 0.58), "target_y": (-0.08, 0.08),     # the point it looks at, on the table (m)
    "azimuth_deg": (-35.0, 35.0),                              # its direction from the target, from +x
    "distance_m": (0.42, 0.70),                                # horizontal distance to the target
    "height_m": (0.22, 0.65),                                  # above the table
    "low_height_m": (0.22, 0.32), "low_fraction": 1 / 3,       # the low cameras
    "min_base_distance_m": 0.88,                               # from the arm's base: out of its reach
}
MIN_RANGE_M = 0.45          # every point of every object at least this far from the camera
IMAGE_MARGIN_PX = 4         # and this far inside the image's edges
OBJECTS = (2, 16)
# the benches' rows of generated scenes by object count (11-16: "clutter", issue 24)
SIZES = (("2-5", 2, 5), ("6-10", 6, 10), ("11-16", 11, 16))
LAYOUTS = ("scatter", "pairs", "rows")
LAYOUT_WEIGHTS = (0.35, 0.40, 0.25)
# (what, weight): the mix of objects
KINDS = (("cup", 0.28), ("mug", 0.15), ("straws", 0.05), ("lying", 0.12), ("block", 0.14), ("duck", 0.12),
         ("tower", 0.14))
DIRTY_FRACTION = 0.5
OWN_PATCH_FRACTION = 0.4    # a dirty cup keeps the model's patch this often
TOUCH_GAP_M = (MIN_GAP_M, 0.004)
NEAR_GAP_M = (0.004, 0.03)
ROW_GAP_M = (MIN_GAP_M, 0.010)
TRIES = 80                  # placements tried per object
ATTEMPTS = 20               # scenes drawn until one has at least the lower object count


@dataclasses.dataclass
class Generated:
    name: str
    text: str                # the YAML
    scenario: Scenario       # as the loader reads the text
    layout: str
    low_camera: bool


def size_class(objects: int) -> str:
    """The SIZES row of a scene of `objects` objects (its count itself outside them)."""
    for name, lo, hi in SIZES:
        if lo <= objects <= hi:
            return name
    return f"{objects}"


def generate(count: int, seed: int, objects: tuple[int, int] = OBJECTS) -> list[Generated]:
    """`count` scenes from `seed` (scene k depends on (seed, k) only)."""
    lo, hi = objects
    if not (1 <= lo <= hi <= 20):
        raise ValueError(f"objects {lo}-{hi}: need 1 <= LO <= HI <= 20")
    return [generate_one(seed, k, objects) for k in range(count)]


def generate_one(seed: int, k: int, objects: tuple[int, int] = OBJECTS) -> Generated:
    lo, hi = objects
    for attempt in range(ATTEMPTS):
        rng = np.random.default_rng([seed, k, attempt])
        g = _draw(rng, seed, k, lo, hi)
        if g is not None:
            return g
    raise ValueError(f"scene {k} of seed {seed}: could not place {lo} objects in {ATTEMPTS} attempts "
                     f"(the placement box holds about 16 with room to spare)")


# ----------------------------------------------------------------------------- drawing

class _View:
    """The camera's view: whether an object is entirely in the image and far enough away."""

    def __init__(self, position, target, width=640, height=480, fov_y_deg=43.0):
        self.p = np.asarray(position, float)
        self.X = camera_pose(position, target)
        self.K = intrinsics(width, height, fov_y_deg)
        self.w, self.h = width, height

    _local: dict = {}

    def sees(self, o: ObjectSpec) -> bool:
        key = (o.kind, o.shape, o.lying, o.handle)
        if key not in self._local:        # the solid's points at the origin, yaw 0 (then turned and moved)
            self._local[key] = object_solid(dataclasses.replace(o, x=0.0, y=0.0, yaw_deg=0.0), straws=False).samples(0.01)
        X = rest_pose(o.x, o.y, o.yaw_deg)
        pts = self._local[key] @ X[:3, :3].T + X[:3, 3]
        if np.min(np.linalg.norm(pts - self.p, axis=1)) < MIN_RANGE_M:
            return False
        pc = (pts - self.X[:3, 3]) @ self.X[:3, :3]
        if np.any(pc[:, 2] <= 0.05):
            return False
        u = self.K[0, 0] * pc[:, 0] / pc[:, 2] + self.K[0, 2]
        v = self.K[1, 1] * pc[:, 1] / pc[:, 2] + self.K[1, 2]
        m = IMAGE_MARGIN_PX
        return bool(np.all((u >= m) & (u <= self.w - 1 - m) & (v >= m) & (v <= self.h - 1 - m)))

    def towards(self, xy) -> np.ndarray:
        """Unit vector in the table plane from `xy` towards the camera."""
        d = self.p[:2] - np.asarray(xy, float)
        return d / np.linalg.norm(d)


def _camera(rng) -> tuple[list, list, bool]:
    r = CAMERA_RANGE
    while True:
        tx, ty = rng.uniform(*r["target_x"]), rng.uniform(*r["target_y"])
        az = math.radians(rng.uniform(*r["azimuth_deg"]))
        dist = rng.uniform(*r["distance_m"])
        low = bool(rng.random() < r["low_fraction"])
        z = rng.uniform(*(r["low_height_m"] if low else (r["low_height_m"][1], r["height_m"][1])))
        x, y = tx + dist * math.cos(az), ty + dist * math.sin(az)
        if math.hypot(x, y) >= r["min_base_distance_m"]:
            return [round(x, 4), round(y, 4), round(z, 4)], [round(tx, 4), round(ty, 4), 0.0], low


def _kind(rng) -> str:
    names, weights = zip(*KINDS)
    return names[int(rng.choice(len(names), p=np.asarray(weights) / sum(weights)))]


def _object(rng, what: str, name: str, x: float, y: float, yaw: float) -> ObjectSpec:
    o = ObjectSpec(name=name, x=round(x, 4), y=round(y, 4), yaw_deg=round(yaw, 1))
    if what in ("block", "duck", "tower"):
        return dataclasses.replace(o, kind="toy", shape=what)
    o = dataclasses.replace(o, handle=what == "mug", straws=what == "straws", lying=what == "lying")
    if rng.random() < DIRTY_FRACTION:
        o = dataclasses.replace(o, dirty=True)
        if rng.random() >= OWN_PATCH_FRACTION:
            bottom = round(rng.uniform(0.004, 0.05), 4)
            o = dataclasses.replace(o, dirt_arc_deg=round(rng.uniform(20.0, 140.0), 1),
                                    dirt_azimuth_deg=round(rng.uniform(-180.0, 180.0), 1), dirt_bottom=bottom,
                                    dirt_top=round(min(0.09, bottom + rng.uniform(0.01, 0.04)), 4))
    return o


def _size(o: ObjectSpec) -> float:
    """Half the object's extent along the camera's line, roughly (for placing neighbours)."""
    if o.kind == "toy":
        return {"block": 0.032, "duck": 0.035, "tower": 0.035}[o.shape]
    return 0.045 if o.lying else 0.04


class _Placer:
    def __init__(self, rng, view: _View, camera_position):
        self.rng, self.view, self.cam = rng, view, camera_position
        self.placed: list[ObjectSpec] = []
        self.outlines: list = []

    def fits(self, o: ObjectSpec) -> bool:
        if not (WORKSPACE_X[0] <= o.x <= WORKSPACE_X[1] and WORKSPACE_Y[0] <= o.y <= WORKSPACE_Y[1]):
            return False
        f = object_footprint(o, collision=True)
        for p, fp in zip(self.placed, self.outlines):
            if math.dist(footprint_centre(o), footprint_centre(p)) < 0.2 and footprint_gap(o, p, f, fp) < MIN_GAP_M:
                return False
        if not reachable(o, self.cam) or not self.view.sees(o):
            return False
        self.placed.append(o)
        self.outlines.append(f)
        return True

    def anywhere(self, what: str, name: str) -> ObjectSpec | None:
        rng = self.rng
        for _ in range(TRIES):
            o = _object(rng, what, name, rng.uniform(*WORKSPACE_X), rng.uniform(*WORKSPACE_Y), rng.uniform(-180, 180))
            if self.fits(o):
                return o
        return None

    def beside(self, what: str, name: str, anchor: ObjectSpec) -> ObjectSpec | None:
        """In front of or behind `anchor` along the camera's line, touching or near it."""
        rng = self.rng
        for _ in range(TRIES):
            probe = _object(rng, what, name, 0.0, 0.0, rng.uniform(-180, 180))
            toward = self.view.towards(footprint_centre(anchor))
            side = 1.0 if rng.random() < 0.5 else -1.0           # in front (towards the camera) or behind
            gap = rng.uniform(*(TOUCH_GAP_M if rng.random() < 0.5 else NEAR_GAP_M))
            d = _size(anchor) + _size(probe) + gap
            lateral = rng.uniform(-0.03, 0.03)
            normal = np.array([-toward[1], toward[0]])
            c = np.asarray(footprint_centre(anchor)) + side * d * toward + lateral * normal
            # the object's (x, y) is its base centre: a lying cup's footprint centre is half its length along its yaw
            off = np.asarray(footprint_centre(probe))
            o = dataclasses.replace(probe, x=round(float(c[0] - off[0]), 4), y=round(float(c[1] - off[1]), 4))
            if self.fits(o):
                return o
        return None


def _draw(rng, seed: int, k: int, lo: int, hi: int) -> Generated | None:
    position, target, low = _camera(rng)
    view = _View(position, target)
    n = int(rng.integers(lo, hi + 1))
    layout = LAYOUTS[int(rng.choice(len(LAYOUTS), p=LAYOUT_WEIGHTS))]
    placer = _Placer(rng, view, position)
    kinds = [_kind(rng) for _ in range(n)]
    if layout == "rows":
        _rows(placer, kinds, view)
    else:
        for i, what in enumerate(kinds):
            name = f"{'toy' if what in ('block', 'duck', 'tower') else 'cup'}{i + 1}"
            anchors = [p for p in placer.placed if p.kind == "cup"] or placer.placed
            o = None
            if layout == "pairs" and anchors and rng.random() < 0.7:
                o = placer.beside(what, name, anchors[int(rng.integers(len(anchors)))])
            if o is None:
                placer.anywhere(what, name)
    if len(placer.placed) < lo:
        return None
    name = f"gen-{seed}-{k:03d}"
    text = _yaml(name, seed, k, layout, low, position, target, placer.placed, int(rng.integers(0, 2 ** 31)))
    sc = parse_scenario(text, name)
    return Generated(name, text, sc, layout, low)


def _rows(placer: _Placer, kinds: list[str], view: _View) -> None:
    """Rows across the camera's view, from the far side of the box to the near side."""
    rng = placer.rng
    centre = np.array([rng.uniform(0.45, 0.57), rng.uniform(-0.06, 0.06)])
    toward = view.towards(centre)
    across = np.array([-toward[1], toward[0]])
    per_row = int(rng.integers(2, 6))
    row_gap = rng.uniform(*ROW_GAP_M) + rng.uniform(0.0, 0.02)
    rows = math.ceil(len(kinds) / per_row)
    i = 0
    for r in range(rows):
        depth = (r - (rows - 1) / 2) * (0.085 + row_gap)     # row r from the far side (negative: far)
        line = kinds[i:i + per_row]
        width = sum(2 * _size(_object(rng, w, "probe", 0, 0, 0)) for w in line) + (len(line) - 1) * 0.004
        pos = -width / 2
        for what in line:
            i += 1
            name = f"{'toy' if what in ('block', 'duck', 'tower') else 'cup'}{i}"
            for _ in range(6):
                probe = _object(rng, what, name, 0.0, 0.0, rng.uniform(-180, 180))
                s = _size(probe)
                c = centre + (depth + rng.uniform(-0.004, 0.004)) * toward + (pos + s) * across
                off = np.asarray(footprint_centre(probe))
                o = dataclasses.replace(probe, x=round(float(c[0] - off[0]), 4), y=round(float(c[1] - off[1]), 4))
                if placer.fits(o):
                    break
                pos += 0.003                                    # nudge it along the row and try again
            pos += 2 * s + rng.uniform(*ROW_GAP_M)


# ----------------------------------------------------------------------------- the text

def _num(v: float, digits: int = 4) -> str:
    text = f"{v:.{digits}f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def _object_yaml(o: ObjectSpec) -> str:
    default = ObjectSpec()
    parts = [f"name: {o.name}", f"kind: {o.kind}"]
    if o.kind == "toy":
        parts.append(f"shape: {o.shape}")
    parts += [f"x: {_num(o.x)}", f"y: {_num(o.y)}", f"yaw_deg: {_num(o.yaw_deg, 1)}"]
    for flag in ("dirty", "straws", "lying", "handle"):
        if getattr(o, flag):
            parts.append(f"{flag}: true")
    for f, digits in (("dirt_arc_deg", 1), ("dirt_azimuth_deg", 1), ("dirt_bottom", 4), ("dirt_top", 4)):
        if getattr(o, f) != getattr(default, f):
            parts.append(f"{f}: {_num(getattr(o, f), digits)}")
    return "  - {" + ", ".join(parts) + "}"


def _yaml(name, seed, k, layout, low, position, target, objects, world_seed) -> str:
    counts = {}
    for o in objects:
        what = o.shape if o.kind == "toy" else ("mug" if o.handle else "lying cup" if o.lying else
                                               "cup with straws" if o.straws else "cup")
        counts[what] = counts.get(what, 0) + 1
    what = ", ".join(f"{n} {w}" for w, n in sorted(counts.items()))
    lines = [
        f"# generated: `dishbot scenes generate --seed {seed}`, scene {k} (scene/generate.py)",
        f"name: {name}",
        f'description: "{len(objects)} objects ({what}); layout {layout}; '
        f'{"low " if low else ""}camera at height {_num(position[2], 2)} m"',
        f"seed: {world_seed}",
        "camera: {position: [" + ", ".join(_num(v) for v in position) + "], target: ["
        + ", ".join(_num(v) for v in target) + "]}",
        "objects:",
    ]
    lines += [_object_yaml(o) for o in objects]
    return "\n".join(lines) + "\n"

