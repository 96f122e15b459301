"""Scenarios: the Drake world as data.

A scenario is a YAML file loaded into the typed dataclasses below with Drake's
`pydrake.common.yaml.yaml_load_typed` (the convention of Drake's `examples/hardware_sim`).
Before handing the text to Drake, the raw YAML is checked against the same dataclasses so
that a bad file gives one line naming the file, the key (``objects[2].x``) and the value;
after loading, the values are checked for physical sense (sizes, reach, overlaps).

World frame (see docs/drake-world.md): z up, the table top is the plane z = 0, the arm's
base stands at the origin on the table's back edge, +x points from the arm across the
table towards the camera at the front edge, +y is the camera's right; the dishwasher is at
the far left of the camera view (negative y, near the arm).
"""

# No `from __future__ import annotations`: yaml_load_typed reads the real field types.

import dataclasses
import math
import typing
from pathlib import Path

from planning.errors import InputError
from scene import shapes
from scene.layout import CAMERA_POSITION, CAMERA_TARGET, CENTROID_BIAS
from scene.reach_map import shipped_map
from scene.shapes import CUP_BOTTOM_RADIUS, CUP_HEIGHT, CUP_RADIUS, TOY_SHAPES  # noqa: F401 - re-exported

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

# The objects' dimensions live in scene/shapes.py (one home, held to the model files); the
# overlap test uses their outlines (`object_footprint`).
TOY_RADIUS = {"block": 0.043, "duck": 0.035, "tower": 0.035}  # the toys' body radius (m), for placing them
DEFAULT_MASS = {"cup": 0.15, "block": 0.12, "duck": 0.08, "tower": 0.10}

# Where objects may be placed (the region of the table the default camera sees; a cup is
# fully in view in the trapezoid of docs/drake-world.md). Within it, the measured reach map
# (scene/reach_map.py) decides whether the arm can grasp the object; see `_check_reach`.
WORKSPACE_X = (0.30, 0.72)
WORKSPACE_Y = (-0.25, 0.25)
# An object marked `reachable: false` (out of reach on purpose) may stand up to here: beyond the
# arm's reach at the far edge, where the camera still sees its top.
UNREACHABLE_X_MAX = 0.80
# Where perception puts an object's centroid (the target point of its grasp), relative to its
# base: the camera sees its top and near side, so the centroid lies high and nearer the camera
# (measured for the default camera: a standing cup 7.5 cm up; nearer the camera by
# scene.layout.CENTROID_BIAS).
CENTROID_HEIGHT = {"cup": 0.075, "lying": 0.065, "block": 0.035, "duck": 0.04, "tower": 0.05}
MAX_SEED = 2 ** 32 - 1  # as the command line's --seed
NOISE_MODELS = ("kinect", "none")
MIN_GAP_M = 0.001                  # objects may stand this close (rims touching, nearly)
# A dirty cup's patch (models/objects/cup.sdf: three boxes on the side facing the cup's +x): an
# arc of DIRT_ARC_DEG about the azimuth, from DIRT_BOTTOM to DIRT_TOP above the cup's bottom.
# Scenarios may move and size it (`dirt_*`); these defaults are the model file's patch itself.
DIRT_ARC_DEG = 54.0
DIRT_BOTTOM = 0.008
DIRT_TOP = 0.040
DIRT_LIMITS = {"dirt_arc_deg": (5.0, 360.0), "dirt_azimuth_deg": (-360.0, 360.0),
               "dirt_bottom": (0.002, 0.088), "dirt_top": (0.007, 0.093)}


class ScenarioError(InputError):
    """A scenario file (or a built-in name) is invalid."""


@dataclasses.dataclass
class ObjectSpec:
    """One object on the table; `dirty`, `straws`, `handle`, `mass`, `friction`, `lying` are
    hidden truths the robot does not know (perception must find out what it can). A cup with
    a `handle` is a mug (the handle on the cup's +y side, scene/shapes.py); a dirty cup's patch
    is where `dirt_*` say (default: the model file's, facing the cup's +x)."""

    name: str = ""
    kind: str = "cup"                  # "cup" or "toy"
    shape: str = ""                    # toys: "block", "duck" or "tower"; cups: ""
    x: float = 0.5                     # position of the object's base centre on the table (m)
    y: float = 0.0
    yaw_deg: float = 0.0               # about z; a cup's dirt patch faces its +x (the camera at yaw 0)
    dirty: bool = False
    straws: bool = False               # cups only: two drinking straws leaning out of the cup
    lying: bool = False                # cups only: lying on its side, axis along the yaw direction
    handle: bool = False               # cups only: a mug's handle on the cup's +y side (standing cups)
    dirt_arc_deg: float = DIRT_ARC_DEG     # dirty cups: the patch's width around the cup (degrees) ...
    dirt_azimuth_deg: float = 0.0          # ... its middle's direction from the cup's +x (about its axis)
    dirt_bottom: float = DIRT_BOTTOM       # ... and its height on the side (m above the cup's bottom)
    dirt_top: float = DIRT_TOP
    mass: typing.Optional[float] = None      # kg; None = the kind's default
    friction: float = 0.8              # Coulomb friction of the object's surfaces
    reachable: bool = True             # false: out of the arm's reach on purpose (not checked; x up to 0.80)


@dataclasses.dataclass
class KinectSpec:
    """The Kinect v1 sensor model's parameters (scene/sensor.py, docs/drake-world.md "Sensor").

    Depth: axial noise sigma_z(z, theta) = axial_a + axial_b (z - axial_z0)^2
    + axial_angle / sqrt(z) * theta^2 / (pi/2 - theta)^2 (Nguyen, Izadi and Lovell 2012),
    lateral edge noise lateral_px + lateral_angle * theta / (pi/2 - theta) pixels, depth
    quantised in disparity steps of `disparity_step_px` over the IR baseline (Khoshelham and
    Elberink 2012), no return in the projector's shadow (computed from `baseline_m`), at
    grazing angles and outside [min_range_m, max_range_m]. Colour: exposure, white balance,
    shot and read noise in linear intensity."""

    baseline_m: float = 0.075          # IR projector to IR camera, along the image's +x
    disparity_step_px: float = 0.125   # disparity resolution (1/8 pixel)
    axial_a: float = 0.0012            # m
    axial_b: float = 0.0019            # 1/m
    axial_z0: float = 0.4              # m
    axial_angle: float = 0.0001        # m^1.5
    lateral_px: float = 0.8
    lateral_angle: float = 0.035
    edge_jump_rel: float = 0.02        # a depth step larger than this fraction of z is an edge
    grazing_start_deg: float = 70.0    # no-return probability rises from 0 here ...
    grazing_end_deg: float = 85.0      # ... to 1 here (angle between surface normal and ray)
    min_range_m: float = 0.4
    max_range_m: float = 4.0
    exposure: float = 0.15             # per world: gain uniform in [1 - e, 1 + e]
    exposure_jitter: float = 0.03      # per frame: gain uniform in [1 - j, 1 + j]
    white_balance: float = 0.05        # per world: red and blue gains uniform in [1 - w, 1 + w]
    white_balance_jitter: float = 0.01  # per frame
    shot_noise: float = 0.0001         # variance per unit linear intensity
    read_noise: float = 0.004          # standard deviation, linear intensity (0..1)


@dataclasses.dataclass
class CameraSpec:
    """A Kinect-like RGB-D camera: pinhole looking from `position` at `target`. `noise` is
    `kinect` (the sensor model with the parameters in `kinect`) or `none` (exact images)."""

    position: typing.List[float] = dataclasses.field(default_factory=lambda: list(CAMERA_POSITION))
    target: typing.List[float] = dataclasses.field(default_factory=lambda: list(CAMERA_TARGET))
    width: int = 640
    height: int = 480
    fov_y_deg: float = 43.0            # Kinect v1: about 43 degrees vertical, 57 horizontal
    near: float = 0.1
    far: float = 3.0
    noise: str = "kinect"
    kinect: KinectSpec = dataclasses.field(default_factory=KinectSpec)


@dataclasses.dataclass
class VariationSpec:
    """How a world varies with its seed around the scenario's nominal values (scene/variation.py,
    docs/drake-world.md "Randomised worlds"). Offsets are uniform in [-a, a]; fractions f scale
    a value by a factor uniform in [1 - f, 1 + f]."""

    object_position_m: float = 0.01    # x and y of every object
    object_yaw_deg: float = 10.0
    friction_fraction: float = 0.15
    mass_fraction: float = 0.10
    camera_position_m: float = 0.003   # the true camera pose; the robot keeps the nominal one
    camera_rotation_deg: float = 0.3   # about each camera axis
    arm_gain_fraction: float = 0.20    # PD gains (kp and kd) of each arm joint
    joint_offset_deg: float = 0.1      # constant offset of each arm joint from its command
    room_light: bool = True            # a directional room light beside the camera's headlight
    light_elevation_deg: typing.List[float] = dataclasses.field(default_factory=lambda: [40.0, 75.0])
    light_azimuth_deg: float = 180.0   # azimuth uniform in [-a, a] (0: from the camera's side)
    light_intensity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.3, 0.7])
    headlight_intensity: typing.List[float] = dataclasses.field(default_factory=lambda: [0.6, 0.9])


@dataclasses.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    seed: int = 0                      # the default seed of a run (`--seed` overrides it)
    time_step: float = 0.005           # MultibodyPlant discrete step (s); see scene/diagram.py
    objects: typing.List[ObjectSpec] = dataclasses.field(default_factory=list)
    camera: CameraSpec = dataclasses.field(default_factory=CameraSpec)
    variation: VariationSpec = dataclasses.field(default_factory=VariationSpec)

    def object(self, name: str) -> ObjectSpec:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def with_noise(self, noise: str) -> "Scenario":
        """This scenario seen through another camera model: 'kinect' or 'none' (exact images)."""
        if noise not in NOISE_MODELS:
            raise ScenarioError(None, "camera.noise", f"must be one of {', '.join(NOISE_MODELS)}, got {noise!r}")
        return dataclasses.replace(self, camera=dataclasses.replace(self.camera, noise=noise))

    def with_variation(self, variation: "VariationSpec") -> "Scenario":
        """This scenario with other per-seed variation ranges (e.g. scene.variation.MINIMAL)."""
        return dataclasses.replace(self, variation=variation)


# ----------------------------------------------------------------------------- checking

MAX_INT = 2 ** 63 - 1   # yaml-cpp reads integers into 64 bits
MAX_TEXT = 10_000       # characters of a name or description


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _type_name(t) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(t, str(t))


def _check_raw(value, schema, source: str, path: str) -> None:
    """Check raw YAML data against a dataclass type, naming the key of the first problem."""
    origin = typing.get_origin(schema)
    if dataclasses.is_dataclass(schema):
        if not isinstance(value, dict):
            raise ScenarioError(source, path or "(top level)", f"expected a mapping, got {value!r}")
        fields = {f.name: f for f in dataclasses.fields(schema)}
        hints = typing.get_type_hints(schema)
        for key, sub in value.items():
            where = f"{path}.{key}" if path else str(key)
            if key not in fields:
                raise ScenarioError(source, where, f"unknown key (known: {', '.join(fields)})")
            _check_raw(sub, hints[key], source, where)
        return
    if origin is typing.Union:
        args = [a for a in typing.get_args(schema) if a is not type(None)]
        if value is None:
            return
        _check_raw(value, args[0], source, path)
        return
    if origin in (list, typing.List):
        (item,) = typing.get_args(schema)
        if not isinstance(value, list):
            raise ScenarioError(source, path, f"expected a list, got {value!r}")
        for i, sub in enumerate(value):
            _check_raw(sub, item, source, f"{path}[{i}]")
        return
    ok = {
        float: isinstance(value, (int, float)) and not isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        str: isinstance(value, str),
        bool: isinstance(value, bool),
    }[schema]
    if not ok:
        raise ScenarioError(source, path, f"expected {_type_name(schema)}, got {_short(value)}")
    if schema in (int, float) and isinstance(value, int) and abs(value) > MAX_INT:
        raise ScenarioError(source, path, f"out of range, got an integer of {len(str(abs(value)))} digits")
    if schema is float and not math.isfinite(float(value)):
        raise ScenarioError(source, path, f"expected a finite number, got {_short(value)}")
    if schema is str and (len(value) > MAX_TEXT or any(not c.isprintable() and c not in "\n\t" for c in value)):
        raise ScenarioError(source, path, f"at most {MAX_TEXT} printable characters, got {_short(value)}")


def object_solid(o: ObjectSpec, *, straws: bool = True, collision: bool = False) -> "shapes.Solid":
    """The object's solid where the scenario puts it (scene/shapes.py); `straws` False leaves
    a cup's straws out (they lean out above every object: the outline on the table ignores
    them); `collision`: the solid that holds its collision shape."""
    kind = o.shape if o.kind == "toy" else "cup"
    return shapes.solid(kind, o.x, o.y, o.yaw_deg, lying=o.lying, handle=o.handle, straws=o.straws and straws,
                        collision=collision)


_OUTLINES: dict = {}


def object_footprint(o: ObjectSpec, collision: bool = False) -> list:
    """The object's outline on the table as convex parts (scene/shapes.py `footprint`), from
    the outline of its kind at the origin turned and moved (computed once per kind); of the
    visual solid, or with `collision` of the one holding the collision shape."""
    key = (o.kind, o.shape, o.lying, o.handle, collision)
    if key not in _OUTLINES:
        _OUTLINES[key] = shapes.footprint(object_solid(dataclasses.replace(o, x=0.0, y=0.0, yaw_deg=0.0),
                                                       straws=False, collision=collision))
    return shapes.moved_footprint(_OUTLINES[key], o.x, o.y, o.yaw_deg)


def footprint_gap(a: ObjectSpec, b: ObjectSpec, fa: list | None = None, fb: list | None = None) -> float:
    """The smallest distance (m) between the (visual) outlines of two objects on the table,
    negative when they overlap: the loader's and the randomised worlds' test of `MIN_GAP_M`.
    `fa`, `fb`: the outlines when the caller has them (the scene generator passes the
    collision shapes' outlines). A cup's collision shape reaches 0.8 mm beyond its rim
    (scene/shapes.py), so two cups the loader lets stand 1 mm apart may start with their
    collision shapes 0.6 mm into each other (Drake pushes them apart as they settle)."""
    if fa is None or fb is None:        # far apart: the bounding circles say enough
        d = math.dist(footprint_centre(a), footprint_centre(b)) - footprint_bound(a) - footprint_bound(b)
        if d > 0.01:
            return d
    fa = object_footprint(a) if fa is None else fa
    fb = object_footprint(b) if fb is None else fb
    return shapes.footprint_gap(fa, fb)


_BOUNDS: dict = {}


def footprint_bound(o: ObjectSpec) -> float:
    """The radius about `footprint_centre(o)` that holds the object's whole outline (visual)."""
    key = (o.kind, o.shape, o.lying, o.handle)
    if key not in _BOUNDS:
        at = dataclasses.replace(o, x=0.0, y=0.0, yaw_deg=0.0)
        _BOUNDS[key] = shapes.footprint_reach(object_footprint(at), footprint_centre(at)) + 1e-6
    return _BOUNDS[key]


def footprint_centre(o: ObjectSpec) -> tuple[float, float]:
    """Centre of the object's footprint on the table (a lying cup extends along its yaw)."""
    if o.kind == "cup" and o.lying:
        c = math.radians(o.yaw_deg)
        return o.x + CUP_HEIGHT / 2 * math.cos(c), o.y + CUP_HEIGHT / 2 * math.sin(c)
    return o.x, o.y


def expected_target(o: ObjectSpec, camera_position) -> tuple[float, float, float]:
    """Where perception will put the object's centroid (its grasp's target point), roughly:
    its footprint centre moved towards the camera, at the kind's centroid height."""
    cx, cy = footprint_centre(o)
    kind = o.shape if o.kind == "toy" else ("lying" if o.lying else "cup")
    dx, dy = camera_position[0] - cx, camera_position[1] - cy
    d = math.hypot(dx, dy) or 1.0
    return (cx + CENTROID_BIAS * dx / d, cy + CENTROID_BIAS * dy / d, CENTROID_HEIGHT[kind])


def reachable(o: ObjectSpec, camera_position) -> bool:
    """Whether some grasp candidate reaches the object's expected target (the shipped reach map)."""
    return shipped_map().reachable(*expected_target(o, camera_position))


def _check_reach(o: ObjectSpec, key: str, sc: Scenario, source: str) -> None:
    """Refuse an object no grasp candidate can reach (the shipped reach map, scene/reach_map.py)."""
    m = shipped_map()
    x, y, z = expected_target(o, sc.camera.position)
    if not reachable(o, sc.camera.position):
        raise ScenarioError(source, f"{key}", f"{o.name!r} at ({o.x:.3f}, {o.y:.3f}) is out of the arm's reach: "
                            f"{m.describe(x, y, z)}; no grasp candidate (tilt 0-{max(m.tilts_deg):.0f} deg) has "
                            f"IK solutions (set `reachable: false` to place it there on purpose)")


def _validate(sc: Scenario, source: str) -> None:
    if not sc.name:
        raise ScenarioError(source, "name", "missing (every scenario needs a name)")
    if len(sc.name) > 200 or not sc.name.isprintable():
        raise ScenarioError(source, "name", f"a single line of at most 200 characters, got {_short(sc.name)}")
    if not 0 <= sc.seed <= MAX_SEED:
        raise ScenarioError(source, "seed", f"must be a whole number in 0..{MAX_SEED}, got {sc.seed}")
    if not (0.0005 <= sc.time_step <= 0.02):
        raise ScenarioError(source, "time_step", f"must be in [0.0005, 0.02] s, got {sc.time_step}")
    if not sc.objects:
        raise ScenarioError(source, "objects", "empty: a scenario needs at least one object")
    names = set()
    for i, o in enumerate(sc.objects):
        key = f"objects[{i}]"
        if not o.name or not o.name.replace("_", "").replace("-", "").isalnum():
            raise ScenarioError(source, f"{key}.name", f"must be a non-empty identifier, got {o.name!r}")
        if o.name in names:
            raise ScenarioError(source, f"{key}.name", f"duplicate object name {o.name!r}")
        names.add(o.name)
        if o.kind not in ("cup", "toy"):
            raise ScenarioError(source, f"{key}.kind", f"must be 'cup' or 'toy', got {o.kind!r}")
        if o.kind == "toy":
            if o.shape not in TOY_SHAPES:
                raise ScenarioError(source, f"{key}.shape", f"toys need a shape in {TOY_SHAPES}, got {o.shape!r}")
            for flag in ("dirty", "straws", "lying"):
                if getattr(o, flag):
                    raise ScenarioError(source, f"{key}.{flag}", "only cups can be dirty, hold straws or lie down")
        elif o.shape:
            raise ScenarioError(source, f"{key}.shape", f"cups have no shape, got {o.shape!r}")
        if o.straws and o.lying:
            raise ScenarioError(source, f"{key}.straws", "a lying cup cannot hold straws")
        if o.handle and o.kind != "cup":
            raise ScenarioError(source, f"{key}.handle", "only cups (mugs) have a handle")
        if o.handle and o.lying:
            raise ScenarioError(source, f"{key}.handle", "a mug stands: the lying pose is the bare cup's")
        _validate_dirt(o, key, source)
        x_range = WORKSPACE_X if o.reachable else (WORKSPACE_X[0], UNREACHABLE_X_MAX)
        if not (x_range[0] <= o.x <= x_range[1]):
            raise ScenarioError(source, f"{key}.x", f"{o.x} is outside the workspace {x_range} m"
                                + ("" if o.reachable else " (for `reachable: false` objects)"))
        if not (WORKSPACE_Y[0] <= o.y <= WORKSPACE_Y[1]):
            raise ScenarioError(source, f"{key}.y", f"{o.y} is outside the workspace {WORKSPACE_Y} m")
        if o.mass is not None and not (0.01 <= o.mass <= 2.0):
            raise ScenarioError(source, f"{key}.mass", f"must be in [0.01, 2] kg, got {o.mass}")
        if not (0.05 <= o.friction <= 2.0):
            raise ScenarioError(source, f"{key}.friction", f"must be in [0.05, 2], got {o.friction}")
        if o.reachable:
            _check_reach(o, key, sc, source)
    outlines = [object_footprint(o) for o in sc.objects]
    for i, a in enumerate(sc.objects):
        for j in range(i):
            b = sc.objects[j]
            gap = footprint_gap(a, b, outlines[i], outlines[j])
            if gap < MIN_GAP_M:
                d = math.dist(footprint_centre(a), footprint_centre(b))
                what = "overlaps" if gap < 0 else f"stands {gap * 1000:.1f} mm from"
                raise ScenarioError(source, f"objects[{i}]",
                                    f"{a.name!r} {what} {b.name!r} (centres {d:.3f} m apart; objects need "
                                    f"{MIN_GAP_M * 1000:.0f} mm between their outlines)")
    cam = sc.camera
    if len(cam.position) != 3:
        raise ScenarioError(source, "camera.position", f"needs 3 numbers, got {cam.position}")
    if len(cam.target) != 3:
        raise ScenarioError(source, "camera.target", f"needs 3 numbers, got {cam.target}")
    if math.dist(cam.position, cam.target) < 0.1:
        raise ScenarioError(source, "camera.target", "must be at least 0.1 m from camera.position")
    if not (16 <= cam.width <= 4096):
        raise ScenarioError(source, "camera.width", f"must be in [16, 4096], got {cam.width}")
    if not (16 <= cam.height <= 4096):
        raise ScenarioError(source, "camera.height", f"must be in [16, 4096], got {cam.height}")
    if not (10.0 <= cam.fov_y_deg <= 120.0):
        raise ScenarioError(source, "camera.fov_y_deg", f"must be in [10, 120] degrees, got {cam.fov_y_deg}")
    if not (0.0 < cam.near < cam.far):
        raise ScenarioError(source, "camera.near", f"need 0 < near < far, got near={cam.near}, far={cam.far}")
    if cam.noise not in NOISE_MODELS:
        raise ScenarioError(source, "camera.noise", f"must be one of {', '.join(NOISE_MODELS)}, got {cam.noise!r}")
    _validate_kinect(cam.kinect, source)
    _validate_variation(sc.variation, source)


def dirt_patch_default(o: ObjectSpec) -> bool:
    """Whether the object's dirt patch is the model file's own (no `dirt_*` changed)."""
    return (o.dirt_arc_deg, o.dirt_azimuth_deg, o.dirt_bottom, o.dirt_top) == (DIRT_ARC_DEG, 0.0, DIRT_BOTTOM,
                                                                             DIRT_TOP)


def _validate_dirt(o: ObjectSpec, key: str, source: str) -> None:
    if dirt_patch_default(o):
        return
    if not o.dirty:
        field = next(f for f in DIRT_LIMITS if getattr(o, f) != getattr(ObjectSpec, f))
        raise ScenarioError(source, f"{key}.{field}", "only a dirty cup has a dirt patch (set `dirty: true`)")
    for name, (lo, hi) in DIRT_LIMITS.items():
        _check_range(source, f"{key}.{name}", getattr(o, name), lo, hi, " degrees" if name.endswith("deg") else " m")
    if o.dirt_top < o.dirt_bottom + 0.005:
        raise ScenarioError(source, f"{key}.dirt_top", f"must be at least 5 mm above dirt_bottom "
                            f"({o.dirt_bottom}), got {o.dirt_top}")


def _check_range(source: str, key: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    if not (lo <= value <= hi):
        raise ScenarioError(source, key, f"must be in [{lo:g}, {hi:g}]{unit}, got {value}")


def _validate_kinect(k: "KinectSpec", source: str) -> None:
    key = "camera.kinect."
    limits = {
        "baseline_m": (0.0, 0.5, " m"), "disparity_step_px": (0.0, 2.0, " px"),
        "axial_a": (0.0, 0.1, " m"), "axial_b": (0.0, 0.1, " 1/m"), "axial_z0": (0.0, 2.0, " m"),
        "axial_angle": (0.0, 0.01, ""), "lateral_px": (0.0, 5.0, " px"), "lateral_angle": (0.0, 1.0, ""),
        "edge_jump_rel": (0.001, 1.0, ""), "grazing_start_deg": (0.0, 90.0, " degrees"),
        "grazing_end_deg": (0.0, 90.0, " degrees"), "min_range_m": (0.0, 10.0, " m"),
        "max_range_m": (0.0, 100.0, " m"), "exposure": (0.0, 0.9, ""), "exposure_jitter": (0.0, 0.5, ""),
        "white_balance": (0.0, 0.5, ""), "white_balance_jitter": (0.0, 0.5, ""),
        "shot_noise": (0.0, 0.1, ""), "read_noise": (0.0, 0.2, ""),
    }
    for name, (lo, hi, unit) in limits.items():
        _check_range(source, key + name, getattr(k, name), lo, hi, unit)
    if k.grazing_end_deg < k.grazing_start_deg:
        raise ScenarioError(source, key + "grazing_end_deg",
                            f"must be >= grazing_start_deg ({k.grazing_start_deg}), got {k.grazing_end_deg}")
    if k.max_range_m <= k.min_range_m:
        raise ScenarioError(source, key + "max_range_m",
                            f"must be > min_range_m ({k.min_range_m}), got {k.max_range_m}")


def _validate_variation(v: "VariationSpec", source: str) -> None:
    key = "variation."
    limits = {
        "object_position_m": (0.0, 0.05, " m"), "object_yaw_deg": (0.0, 180.0, " degrees"),
        "friction_fraction": (0.0, 0.9, ""), "mass_fraction": (0.0, 0.9, ""),
        "camera_position_m": (0.0, 0.05, " m"), "camera_rotation_deg": (0.0, 5.0, " degrees"),
        "arm_gain_fraction": (0.0, 0.9, ""), "joint_offset_deg": (0.0, 2.0, " degrees"),
        "light_azimuth_deg": (0.0, 180.0, " degrees"),
    }
    for name, (lo, hi, unit) in limits.items():
        _check_range(source, key + name, getattr(v, name), lo, hi, unit)
    for name, lo, hi in (("light_elevation_deg", 5.0, 90.0), ("light_intensity", 0.0, 3.0),
                         ("headlight_intensity", 0.0, 3.0)):
        pair = getattr(v, name)
        if len(pair) != 2 or not (lo <= pair[0] <= pair[1] <= hi):
            raise ScenarioError(source, key + name, f"needs [low, high] with {lo:g} <= low <= high <= {hi:g}, got {pair}")


MAX_YAML_DEPTH = 32  # a scenario nests 4 levels deep


def _yaml_loader(source: str):
    """PyYAML's safe loader, made strict where YAML 1.1 is lax and read as YAML 1.2 reads:

    - a key twice in one mapping is an error (PyYAML silently keeps the last);
    - `5e-1`, `1.0e9`, `1e3` are numbers (YAML 1.1 wants a dot and a signed exponent, so
      PyYAML reads them as strings; YAML 1.2 and Drake's yaml-cpp read numbers);
    - only `true`/`false` are booleans (YAML 1.1 also takes yes/no/on/off);
    - aliases (`*a`) are refused: a scenario has no use for them and they make
      "billion laughs" files possible;
    - nesting deeper than MAX_YAML_DEPTH is refused.
    """
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                 list("tTfF"))
    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))

    def where(node) -> str:
        return f"line {node.start_mark.line + 1}"

    def construct_mapping(loader, node, deep=False):
        loader.flatten_mapping(node)
        seen = {}
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=True)
            if key in seen:
                raise ScenarioError(source, where(key_node),
                                    f"duplicate key {key!r} (also on line {seen[key]})")
            seen[key] = key_node.start_mark.line + 1
        return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)

    def compose_node(self, parent, index):
        if self.check_event(yaml.events.AliasEvent):
            raise ScenarioError(source, where(self.peek_event()), "aliases (*name) are not allowed")
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise ScenarioError(source, where(self.peek_event()),
                                    f"nested more than {MAX_YAML_DEPTH} levels deep")
            return yaml.SafeLoader.compose_node(self, parent, index)
        finally:
            self._depth -= 1

    Loader.compose_node = compose_node
    return Loader


def parse_scenario(text: str, source: str) -> Scenario:
    """Parse and validate scenario YAML text; `source` names it in error messages."""
    import yaml  # pyyaml: to check the raw data with key paths before Drake types it

    try:
        raw = yaml.load(text, Loader=_yaml_loader(source))  # noqa: S506 - a safe, stricter loader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise ScenarioError(source, where, f"not valid YAML ({getattr(exc, 'problem', exc)})") from None
    except RecursionError:
        raise ScenarioError(source, None, "nested too deeply") from None
    if raw is None:
        raise ScenarioError(source, None, "empty file")
    if isinstance(raw, dict) and raw.get("format") == "dishbot-world-model":
        raise ScenarioError(source, None, "is a world model, not a Drake scenario: `--env simulated`, "
                            "`plan` and `simulate` take world models; the Drake world needs a "
                            "scenario (`dishbot scenes` lists the built-in ones)")
    _check_raw(raw, Scenario, source, "")
    from pydrake.common.yaml import yaml_load_typed

    # Drake types the data we checked (dumped back as plain YAML), so both read the same values.
    try:
        sc = yaml_load_typed(schema=Scenario, data=yaml.safe_dump(raw, sort_keys=False))
    except (RuntimeError, ValueError, AssertionError) as exc:  # the pre-check should catch all
        raise ScenarioError(source, None, f"rejected by yaml_load_typed: {exc}") from None
    _validate(sc, source)
    return sc


def builtin_names() -> list[str]:
    """Built-in scenario names in natural order (sim-2 before sim-10)."""
    import re

    def key(name):
        return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]
    return sorted((p.stem for p in SCENARIO_DIR.glob("*.yaml")), key=key)


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario from a YAML file or by built-in name (`dishbot scenes` lists them)."""
    from planning.safeio import read_text

    p = Path(path_or_name)
    try:
        is_file_like = p.suffix in (".yaml", ".yml") or "/" in str(p) or p.exists()
    except (OSError, ValueError):  # a name too long for the filesystem, a NUL byte
        is_file_like = True
    if is_file_like:
        try:
            text = read_text(p, str(p))
        except InputError as exc:
            raise ScenarioError(exc.source, exc.field, exc.problem) from None
        return parse_scenario(text, str(p))
    name = str(path_or_name)
    f = SCENARIO_DIR / f"{name}.yaml"
    if not f.is_file():
        raise ScenarioError(None, "scenario", f"no built-in scenario or file {name!r} "
                            f"(built-ins: {', '.join(builtin_names())})")
    return parse_scenario(f.read_text(encoding="utf-8"), f"scenario {name}")


def builtin_scenarios() -> dict[str, Scenario]:
    """Every built-in scenario by name, in name order."""
    return {n: load_scenario(n) for n in builtin_names()}
