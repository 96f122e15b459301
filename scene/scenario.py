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

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

CUP_RADIUS = 0.04                  # at the rim (the cup is a frustum, like a real cup)
CUP_BOTTOM_RADIUS = 0.033
CUP_HEIGHT = 0.095
TOY_SHAPES = ("block", "duck", "tower")
TOY_RADIUS = {"block": 0.043, "duck": 0.035, "tower": 0.035}  # footprint radius (m)
DEFAULT_MASS = {"cup": 0.15, "block": 0.12, "duck": 0.08, "tower": 0.10}

# Where objects may stand: the arm reaches them with a top grasp and the camera sees them.
WORKSPACE_X = (0.30, 0.72)
WORKSPACE_Y = (-0.25, 0.25)
NOISE_MODELS = ("kinect", "none")
MIN_GAP_M = 0.001                  # objects may stand this close (rims touching, nearly)


class ScenarioError(InputError):
    """A scenario file (or a built-in name) is invalid."""


@dataclasses.dataclass
class ObjectSpec:
    """One object on the table; `dirty`, `straws`, `mass`, `friction`, `lying` are hidden
    truths the robot does not know (perception must find out what it can)."""

    name: str = ""
    kind: str = "cup"                  # "cup" or "toy"
    shape: str = ""                    # toys: "block", "duck" or "tower"; cups: ""
    x: float = 0.5                     # position of the object's base centre on the table (m)
    y: float = 0.0
    yaw_deg: float = 0.0               # about z; a cup's dirt patch faces its +x (the camera at yaw 0)
    dirty: bool = False
    straws: bool = False               # cups only: two drinking straws leaning out of the cup
    lying: bool = False                # cups only: lying on its side, axis along the yaw direction
    mass: typing.Optional[float] = None      # kg; None = the kind's default
    friction: float = 0.8              # Coulomb friction of the object's surfaces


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

    position: typing.List[float] = dataclasses.field(default_factory=lambda: [0.95, 0.0, 0.50])
    target: typing.List[float] = dataclasses.field(default_factory=lambda: [0.55, 0.0, 0.0])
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
    seed: int = 0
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
        raise ScenarioError(source, path, f"expected {_type_name(schema)}, got {value!r}")
    if schema is float and not math.isfinite(float(value)):
        raise ScenarioError(source, path, f"expected a finite number, got {value!r}")


def footprint_radius(o: ObjectSpec) -> float:
    if o.kind == "toy":
        return TOY_RADIUS[o.shape]
    return CUP_HEIGHT / 2 if o.lying else CUP_RADIUS


def footprint_centre(o: ObjectSpec) -> tuple[float, float]:
    """Centre of the object's footprint on the table (a lying cup extends along its yaw)."""
    if o.kind == "cup" and o.lying:
        c = math.radians(o.yaw_deg)
        return o.x + CUP_HEIGHT / 2 * math.cos(c), o.y + CUP_HEIGHT / 2 * math.sin(c)
    return o.x, o.y


def _validate(sc: Scenario, source: str) -> None:
    if not sc.name:
        raise ScenarioError(source, "name", "missing (every scenario needs a name)")
    if sc.seed < 0:
        raise ScenarioError(source, "seed", f"must be >= 0, got {sc.seed}")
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
        if not (WORKSPACE_X[0] <= o.x <= WORKSPACE_X[1]):
            raise ScenarioError(source, f"{key}.x", f"{o.x} is outside the workspace {WORKSPACE_X} m")
        if not (WORKSPACE_Y[0] <= o.y <= WORKSPACE_Y[1]):
            raise ScenarioError(source, f"{key}.y", f"{o.y} is outside the workspace {WORKSPACE_Y} m")
        if o.mass is not None and not (0.01 <= o.mass <= 2.0):
            raise ScenarioError(source, f"{key}.mass", f"must be in [0.01, 2] kg, got {o.mass}")
        if not (0.05 <= o.friction <= 2.0):
            raise ScenarioError(source, f"{key}.friction", f"must be in [0.05, 2], got {o.friction}")
    for i, a in enumerate(sc.objects):
        for j in range(i):
            b = sc.objects[j]
            (ax, ay), (bx, by) = footprint_centre(a), footprint_centre(b)
            d = math.hypot(ax - bx, ay - by)
            if d < footprint_radius(a) + footprint_radius(b) + MIN_GAP_M:
                raise ScenarioError(source, f"objects[{i}]",
                                    f"{a.name!r} overlaps {b.name!r} (centres {d:.3f} m apart)")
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


def parse_scenario(text: str, source: str) -> Scenario:
    """Parse and validate scenario YAML text; `source` names it in error messages."""
    import yaml  # pyyaml: only to pre-check the raw data with key paths

    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise ScenarioError(source, where, f"not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if raw is None:
        raise ScenarioError(source, None, "empty file")
    _check_raw(raw, Scenario, source, "")
    from pydrake.common.yaml import yaml_load_typed

    try:
        sc = yaml_load_typed(schema=Scenario, data=text)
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
    p = Path(path_or_name)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise ScenarioError(str(p), None, "no such file")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(str(p), None, f"cannot read: {exc}") from None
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
