"""The world model: what the robot knows about the table, as the planning core reads it.

A world model is the planner's input and perception's output. It is a JSON document
(format in docs/world-model.md) holding, for each object, its semantic location, the
centroid of its point cloud, the perimeter of its image mask (TOT), its occluders with
the touching-edge pixel counts (TOU), the observation memory (occlusion setting ->
observed symbol) and the grasp counts; and the model parameters and rewards.

`load_world` accepts a file path or the name of a built-in world (`builtin_worlds()`),
validates everything and raises `WorldModelError('file', 'field', 'problem')`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping

from planning.errors import InputError, WorldModelError
from planning.safeio import parse_json, read_bytes, read_text, write_atomic

FORMAT = "dishbot-world-model"
VERSION = 1
LOCATIONS = ("table", "dishwasher")
SYMBOLS = ("dirty", "clean")
KINDS = ("cup", "toy")
MAX_OCCLUDERS = 8  # per object: the observation memory has 2^m settings
# Bounds of what a file may say (values beyond them are not a table of cups, and some would
# overflow the planners' arithmetic or memory): see docs/world-model.md.
MAX_OBJECTS = 500
MAX_PERIMETER = 10 ** 8            # pixels (a 4096 x 4096 image has 1.7e7)
MAX_COUNT = 10 ** 6                # grasp successes / failures
MAX_EVIDENCE = 1000                # per object: observations kept from settings that no longer exist
MAX_EPISODE_STEPS = 1000
MAX_REWARD = 1e6                   # |reward|: 1000 steps of it stay far from overflow
MAX_THETA = 1e3                    # |theta_i| of p = exp(theta_1 r + theta_2)
MAX_N_PRIOR = 1e6
MAX_COORDINATE = 1e3               # |centroid|, metres
MAX_NAME = 200                     # characters of a name or id
WORLDS_DIR = Path(__file__).with_name("worlds")
REQUIRED_OBJECT_FIELDS = ("id", "location", "centroid", "perimeter")


@dataclass(frozen=True)
class ModelParams:
    """The model's parameters, with the paper's estimates as defaults (model.md's reading:
    p = exp(theta_1 * r + theta_2), clipped to [0, 1])."""

    theta_grasp: tuple[float, float] = (-0.904, -0.087)
    theta_dirty: tuple[float, float] = (-0.895, -0.087)
    theta_clean: tuple[float, float] = (-0.193, 0.0)
    n_prior: float = 0.5
    k: int = 2
    sample_beta: bool = False  # sample p_succ from the Beta instead of its mean (paper: off)
    # the paper ignores it: when an occluder A of B is gone, an object C that hid A may hide B
    # (ObjectModel.inherited); off: `inherited` is kept but never used (the paper's model)
    occlusion_inheritance: bool = False


@dataclass(frozen=True)
class Rewards:
    """The paper's rewards (section 4); the reward scenarios vary wash_clean and lift/failed_grasp."""

    wash_dirty: float = 5.0
    wash_clean: float = -10.0
    lift: float = -0.5
    failed_grasp: float = -0.5
    dirty_left: float = -5.0

    def of_action(self, kind: str, washed_dirty=()) -> float:
        """What one executed action earns (docs/model.md's table): LIFT `lift`; WASH, for each
        object it put in the dishwasher, `wash_dirty` if that object is dirty and `wash_clean`
        if not (`washed_dirty`: one bool per object), `failed_grasp` when it put none there;
        FINISH 0 (its penalty is `left`)."""
        if kind == "LIFT":
            return float(self.lift)
        if kind != "WASH":
            return 0.0
        if not washed_dirty:
            return float(self.failed_grasp)
        return float(sum(self.wash_dirty if dirty else self.wash_clean for dirty in washed_dirty))

    def left(self, dirty_not_washed: int) -> float:
        """The episode's end (FINISH or the last step): `dirty_left` per dirty object not washed."""
        return float(self.dirty_left) * dirty_not_washed


@dataclass(frozen=True)
class MemoryEntry:
    occluders: frozenset[str]  # the occlusion setting: occluders present when observed
    observed: str  # "dirty" | "clean"


@dataclass(frozen=True)
class Evidence:
    """An observation made in an occlusion setting that no longer exists as it was seen (the
    object or an occluder of that setting has moved since): it still tells about the object's
    dirtiness, at the occlusion ratio it was seen at, but no longer what a look in that
    setting shows (docs/world-model.md, `objects[].evidence`)."""

    ratio: float
    observed: str  # "dirty" | "clean"


@dataclass(frozen=True)
class ObjectModel:
    id: str
    kind: str = "cup"
    location: str = "table"
    centroid: tuple[float, float, float] = (0.0, 0.0, 0.0)
    perimeter: int = 0  # TOT
    occluders: Mapping[str, int] = field(default_factory=dict)  # occluder id -> TOU
    memory: tuple[MemoryEntry, ...] = ()
    evidence: tuple[Evidence, ...] = ()   # observations of settings that moved away (Evidence)
    # occlusion inheritance (used only with params.occlusion_inheritance): occluder A -> {C:
    # TOU}: this object's pixels that C (nearer the camera) would touch once A is gone
    inherited: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    grasp_success: int = 0
    grasp_failure: int = 0
    # Why LIFT/WASH of this object is known infeasible now ("out of reach ...", "blocked by
    # obj3 ..."), None when it is not: then those actions are not legal (docs/world-model.md).
    infeasible: str | None = None

    @property
    def on_table(self) -> bool:
        return self.location == "table"

    @property
    def can_be_dirty(self) -> bool:
        """Only a cup can be dirty (a toy is no dish: the scenario loader's rule, and perception
        tells a toy by its colour): a toy's P(dirty) is 0 in every planner's belief, while it
        still occludes and can be LIFTed to look behind it (docs/world-model.md)."""
        return self.kind == "cup"

    @property
    def actionable(self) -> bool:
        """LIFT/WASH of it are legal: on the table and not known infeasible."""
        return self.location == "table" and self.infeasible is None

    def setting_members(self, inheritance: bool) -> tuple[str, ...]:
        """The objects whose presence decides this object's occlusion setting: its occluders
        (in their order), then, with inheritance, the inherited occluders that are not
        occluders already (in order of first mention). A setting is a subset of these."""
        members = list(self.occluders)
        if inheritance:
            for by in self.inherited.values():
                members += [c for c in by if c not in members]
        return tuple(members)

    def canonical(self, setting: Iterable[str], inheritance: bool) -> frozenset[str]:
        """The occlusion setting as the camera sees it: the occluders in `setting`, plus - with
        inheritance - the inherited occluders in it that inherit from an occluder absent from
        it. An inherited occluder changes nothing while the occluder it inherits from is in
        place, so two settings that differ only in it are one setting (one memory entry)."""
        setting = frozenset(setting)
        if not inheritance or not self.inherited:
            return setting
        out = {a for a in setting if a in self.occluders}
        for a, by in self.inherited.items():
            if a not in setting:
                out.update(c for c in by if c in setting)
        return frozenset(out)

    def remembered(self, setting: Iterable[str]) -> str | None:
        key = frozenset(setting)
        for entry in self.memory:
            if entry.occluders == key:
                return entry.observed
        return None


@dataclass(frozen=True)
class WorldModel:
    name: str
    objects: tuple[ObjectModel, ...]
    params: ModelParams = ModelParams()
    rewards: Rewards = Rewards()
    episode_steps: int = 10
    step: int = 0

    # ---- queries -------------------------------------------------------------------
    @property
    def ids(self) -> list[str]:
        return [o.id for o in self.objects]

    def index(self, object_id: str) -> int:
        for i, o in enumerate(self.objects):
            if o.id == object_id:
                return i
        raise KeyError(object_id)

    def object(self, object_id: str) -> ObjectModel:
        return self.objects[self.index(object_id)]

    def present_occluders(self, object_id: str, lifted: str | None = None) -> frozenset[str]:
        """The occlusion setting of an object now: its occluders (with occlusion inheritance:
        and its inherited occluders) on the table, not lifted."""
        obj = self.object(object_id)
        inh = self.params.occlusion_inheritance
        return obj.canonical((a for a in obj.setting_members(inh) if a != lifted and self.object(a).on_table), inh)

    def geometry_key(self) -> tuple:
        """What a compiled model (`planning.pomdp.CupsPOMDP`) depends on besides the history:
        objects, occlusion (with the inherited occluders), feasibility, parameters, rewards."""
        return (tuple((o.id, o.perimeter, tuple(sorted(o.occluders.items())), tuple(o.centroid), o.infeasible,
                       tuple(sorted((a, tuple(sorted(by.items()))) for a, by in o.inherited.items())))
                      for o in self.objects),
                self.params, self.rewards)

    @property
    def steps_left(self) -> int:
        return max(0, self.episode_steps - self.step)

    def with_objects(self, objects: Iterable[ObjectModel], **changes: Any) -> "WorldModel":
        return replace(self, objects=tuple(objects), **changes)

    # ---- JSON ----------------------------------------------------------------------
    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "name": self.name,
            "objects": [
                {
                    "id": o.id,
                    "kind": o.kind,
                    "location": o.location,
                    "centroid": [float(c) for c in o.centroid],
                    "perimeter": int(o.perimeter),
                    "occluders": {a: int(n) for a, n in o.occluders.items()},
                    "memory": [
                        {"occluders": sorted(e.occluders), "observed": e.observed}
                        for e in o.memory
                    ],
                    **({"evidence": [{"ratio": float(e.ratio), "observed": e.observed} for e in o.evidence]}
                       if o.evidence else {}),
                    "grasps": {"success": int(o.grasp_success), "failure": int(o.grasp_failure)},
                    **({"inherited": {a: {c: int(n) for c, n in by.items()} for a, by in o.inherited.items()}}
                       if o.inherited else {}),
                    **({"infeasible": o.infeasible} if o.infeasible is not None else {}),
                }
                for o in self.objects
            ],
            "params": params_to_json(self.params),
            "rewards": {
                "wash_dirty": self.rewards.wash_dirty,
                "wash_clean": self.rewards.wash_clean,
                "lift": self.rewards.lift,
                "failed_grasp": self.rewards.failed_grasp,
                "dirty_left": self.rewards.dirty_left,
            },
            "episode_steps": self.episode_steps,
            "step": self.step,
        }

    @classmethod
    def from_json(cls, data: Any, source: str = "<world model>") -> "WorldModel":
        return _parse_world(data, source)


# ---- loading and validation ------------------------------------------------------------


def _err(source: str, fld: str, problem: str) -> WorldModelError:
    return WorldModelError(source, fld, problem)


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(source, fld, value, *, integer=False, minimum=None, maximum=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(source, fld, f"expected a number, got {_short(value)}")
    if isinstance(value, int) and not integer:
        try:
            float(value)
        except OverflowError:
            raise _err(source, fld, f"out of range, got an integer of {len(str(abs(value)))} digits") from None
    if isinstance(value, int) and maximum is not None and abs(value) > 10 ** 30:
        raise _err(source, fld, f"must be <= {maximum}, got an integer of {len(str(abs(value)))} digits")
    if isinstance(value, float) and not math.isfinite(value):
        raise _err(source, fld, f"must be finite, got {value!r}")
    if integer and (isinstance(value, float) and not value.is_integer()):
        raise _err(source, fld, f"expected a whole number, got {value!r}")
    if minimum is not None and value < minimum:
        raise _err(source, fld, f"must be >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise _err(source, fld, f"must be <= {maximum}, got {value!r}")
    return int(value) if integer else float(value)


def _boolean(source, fld, value) -> bool:
    if not isinstance(value, bool):
        raise _err(source, fld, f"expected true or false, got {_short(value)}")
    return value


def _name(source, fld, value, *, what: str, strict: bool) -> str:
    """A name or an id: a non-empty string, at most MAX_NAME characters, no control
    characters; ids (`strict`) also no whitespace, ':' or ','."""
    if not isinstance(value, str) or not value:
        raise _err(source, fld, f"expected a non-empty {what}, got {_short(value)}")
    if len(value) > MAX_NAME:
        raise _err(source, fld, f"at most {MAX_NAME} characters, got {len(value)}")
    bad = next((c for c in value if not c.isprintable() or (strict and (c.isspace() or c in ":,"))), None)
    if bad is not None:
        rule = "no spaces, line breaks, control characters, ':' or ','" if strict else \
            "no line breaks or control characters"
        raise _err(source, fld, f"{what} {_short(value)}: {rule}")
    return value


def _mapping(source, fld, value) -> dict:
    if not isinstance(value, dict):
        raise _err(source, fld, f"expected an object, got {type(value).__name__}")
    return value


def _check_keys(source, fld, data: dict, allowed: Iterable[str]) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        prefix = f"{fld}." if fld else ""
        raise _err(source, f"{prefix}{unknown[0]}", "unknown field")


def _pair(source, fld, value) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise _err(source, fld, f"expected [theta_1, theta_2], got {value!r}")
    return (_number(source, f"{fld}[0]", value[0], minimum=-MAX_THETA, maximum=MAX_THETA),
            _number(source, f"{fld}[1]", value[1], minimum=-MAX_THETA, maximum=MAX_THETA))


def _parse_params(source, data, fld: str = "params") -> ModelParams:
    data = _mapping(source, fld or "params", data)
    pre = f"{fld}." if fld else ""
    _check_keys(source, fld, data, ModelParams.__dataclass_fields__)
    d = ModelParams()
    p = ModelParams(
        theta_grasp=_pair(source, f"{pre}theta_grasp", data.get("theta_grasp", d.theta_grasp)),
        theta_dirty=_pair(source, f"{pre}theta_dirty", data.get("theta_dirty", d.theta_dirty)),
        theta_clean=_pair(source, f"{pre}theta_clean", data.get("theta_clean", d.theta_clean)),
        n_prior=_number(source, f"{pre}n_prior", data.get("n_prior", d.n_prior), minimum=1e-9,
                        maximum=MAX_N_PRIOR),
        k=_number(source, f"{pre}k", data.get("k", d.k), integer=True, minimum=0, maximum=4),
        sample_beta=_boolean(source, f"{pre}sample_beta", data.get("sample_beta", d.sample_beta)),
        occlusion_inheritance=_boolean(source, f"{pre}occlusion_inheritance",
                                       data.get("occlusion_inheritance", d.occlusion_inheritance)),
    )
    return p


def _parse_rewards(source, data) -> Rewards:
    data = _mapping(source, "rewards", data)
    _check_keys(source, "rewards", data, Rewards.__dataclass_fields__)
    d = Rewards()
    return Rewards(**{
        k: _number(source, f"rewards.{k}", data.get(k, getattr(d, k)), minimum=-MAX_REWARD,
                   maximum=MAX_REWARD)
        for k in Rewards.__dataclass_fields__
    })


def _required(source, fld, data: dict, key: str):
    if key not in data:
        raise _err(source, f"{fld}.{key}", "missing (it has no default)")
    return data[key]


def _parse_object(source, i, data) -> ObjectModel:
    fld = f"objects[{i}]"
    data = _mapping(source, fld, data)
    oid = _name(source, f"{fld}.id", data.get("id"), what="id", strict=True)
    fld = f"objects[{oid}]"
    _check_keys(source, fld, data, ("id", "kind", "location", "centroid", "perimeter",
                                    "occluders", "memory", "evidence", "grasps", "ratio", "infeasible",
                                    "inherited"))
    kind = data.get("kind", "cup")
    if kind not in KINDS:
        raise _err(source, f"{fld}.kind", f"expected one of {', '.join(KINDS)}, got {_short(kind)}")
    loc = _required(source, fld, data, "location")
    if loc not in LOCATIONS:
        raise _err(source, f"{fld}.location", f"expected one of {', '.join(LOCATIONS)}, got {_short(loc)}")
    cen = _required(source, fld, data, "centroid")
    if not isinstance(cen, (list, tuple)) or len(cen) != 3:
        raise _err(source, f"{fld}.centroid", f"expected [x, y, z] in metres, got {_short(cen)}")
    centroid = tuple(_number(source, f"{fld}.centroid[{j}]", c, minimum=-MAX_COORDINATE,
                             maximum=MAX_COORDINATE) for j, c in enumerate(cen))
    perimeter = _number(source, f"{fld}.perimeter", _required(source, fld, data, "perimeter"),
                        integer=True, minimum=0,
                        maximum=MAX_PERIMETER)
    occ = _mapping(source, f"{fld}.occluders", data.get("occluders", {}))
    occluders = {}
    for a, n in occ.items():
        _name(source, f"{fld}.occluders", a, what="occluder id", strict=True)
        if a == oid:
            raise _err(source, f"{fld}.occluders.{a}", "an object cannot occlude itself")
        occluders[a] = _number(source, f"{fld}.occluders.{a}", n, integer=True, minimum=0,
                               maximum=max(perimeter, 0))
    if len(occluders) > MAX_OCCLUDERS:
        raise _err(source, f"{fld}.occluders", f"at most {MAX_OCCLUDERS} occluders per object, got {len(occluders)}")
    if "ratio" in data:
        _number(source, f"{fld}.ratio", data["ratio"], minimum=0.0, maximum=1.0)
    inh = _mapping(source, f"{fld}.inherited", data.get("inherited", {}))
    inherited = {}
    for a, by in inh.items():
        if a not in occluders:
            raise _err(source, f"{fld}.inherited.{a}", f"{a!r} is not one of this object's occluders")
        by = _mapping(source, f"{fld}.inherited.{a}", by)
        inherited[a] = {}
        for c, n in by.items():
            _name(source, f"{fld}.inherited.{a}", c, what="occluder id", strict=True)
            if c in (oid, a):
                raise _err(source, f"{fld}.inherited.{a}.{c}",
                           "an inherited occluder is neither the object itself nor the occluder that is gone")
            inherited[a][c] = _number(source, f"{fld}.inherited.{a}.{c}", n, integer=True, minimum=0,
                                      maximum=max(perimeter, 0))
    members = set(occluders).union(*inherited.values()) if inherited else set(occluders)
    if len(members) > MAX_OCCLUDERS:
        raise _err(source, f"{fld}.inherited", f"at most {MAX_OCCLUDERS} occluders and inherited occluders "
                   f"per object together, got {len(members)}")
    mem_raw = data.get("memory", [])
    if not isinstance(mem_raw, list):
        raise _err(source, f"{fld}.memory", "expected a list of {occluders, observed}")
    memory = []
    seen = set()
    for j, e in enumerate(mem_raw):
        efld = f"{fld}.memory[{j}]"
        e = _mapping(source, efld, e)
        _check_keys(source, efld, e, ("occluders", "observed"))
        setting = e.get("occluders", [])
        if not isinstance(setting, list) or not all(isinstance(a, str) for a in setting):
            raise _err(source, f"{efld}.occluders", f"expected a list of occluder ids, got {setting!r}")
        for a in setting:
            if a not in members:
                raise _err(source, f"{efld}.occluders", f"{a!r} is not one of this object's occluders")
        sym = e.get("observed")
        if sym not in SYMBOLS:
            raise _err(source, f"{efld}.observed", f"unknown symbol {_short(sym)} (expected 'dirty' or 'clean')")
        key = frozenset(setting)
        if key in seen:
            raise _err(source, f"{efld}.occluders", f"setting {sorted(key)} appears twice")
        seen.add(key)
        memory.append(MemoryEntry(key, sym))
    ev_raw = data.get("evidence", [])
    if not isinstance(ev_raw, list):
        raise _err(source, f"{fld}.evidence", "expected a list of {ratio, observed}")
    if len(ev_raw) > MAX_EVIDENCE:
        raise _err(source, f"{fld}.evidence", f"at most {MAX_EVIDENCE} entries, got {len(ev_raw)}")
    evidence = []
    for j, e in enumerate(ev_raw):
        efld = f"{fld}.evidence[{j}]"
        e = _mapping(source, efld, e)
        _check_keys(source, efld, e, ("ratio", "observed"))
        r = _number(source, f"{efld}.ratio", _required(source, efld, e, "ratio"), minimum=0.0, maximum=1.0)
        sym = e.get("observed")
        if sym not in SYMBOLS:
            raise _err(source, f"{efld}.observed", f"unknown symbol {_short(sym)} (expected 'dirty' or 'clean')")
        evidence.append(Evidence(float(r), sym))
    infeasible = data.get("infeasible")
    if infeasible is not None and (not isinstance(infeasible, str) or not infeasible.strip()):
        raise _err(source, f"{fld}.infeasible", f"expected null or a reason (a non-empty string), got {infeasible!r}")
    grasps = _mapping(source, f"{fld}.grasps", data.get("grasps", {}))
    _check_keys(source, f"{fld}.grasps", grasps, ("success", "failure"))
    return ObjectModel(
        id=oid, kind=kind, location=loc, centroid=centroid, perimeter=perimeter,
        occluders=occluders, memory=tuple(memory), evidence=tuple(evidence), inherited=inherited,
        grasp_success=_number(source, f"{fld}.grasps.success", grasps.get("success", 0), integer=True,
                              minimum=0, maximum=MAX_COUNT),
        grasp_failure=_number(source, f"{fld}.grasps.failure", grasps.get("failure", 0), integer=True,
                              minimum=0, maximum=MAX_COUNT),
        infeasible=infeasible,
    )


def occlusion_cycle(objects: list[ObjectModel], inheritance: bool = False) -> list[str] | None:
    """A cycle a -> b -> ... -> a of "is occluded by" (None if there is none), as ids with
    the first repeated at the end; mutual occlusion (length two) is reported before this.
    With inheritance, inherited occluders count as occluders (each is nearer the camera)."""
    occluders = {o.id: sorted(o.setting_members(inheritance)) for o in objects}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for start in occluders:
        if state.get(start):
            continue
        path = [start]
        state[start] = 1
        stack = [iter(occluders[start])]
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt) and nxt in occluders:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(occluders[nxt]))
    return None


def _parse_world(data: Any, source: str) -> WorldModel:
    data = _mapping(source, "", data) if isinstance(data, dict) else None
    if data is None:
        raise _err(source, "", "expected a JSON object at the top level")
    _check_keys(source, "", data, ("format", "version", "name", "objects", "params",
                                   "rewards", "episode_steps", "step"))
    if data.get("format", FORMAT) != FORMAT:
        raise _err(source, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version", VERSION) != VERSION:
        raise _err(source, "version", f"this dishbot reads version {VERSION}, got {data.get('version')!r}")
    objs_raw = data.get("objects")
    if not isinstance(objs_raw, list):
        raise _err(source, "objects", "expected a list of objects")
    if len(objs_raw) > MAX_OBJECTS:
        raise _err(source, "objects", f"at most {MAX_OBJECTS} objects, got {len(objs_raw)}")
    objects = [_parse_object(source, i, o) for i, o in enumerate(objs_raw)]
    ids = [o.id for o in objects]
    dup = {x for x in ids if ids.count(x) > 1}
    if dup:
        raise _err(source, "objects", f"duplicate object id {sorted(dup)[0]!r}")
    by_id = {o.id: o for o in objects}
    for o in objects:
        for a in o.occluders:
            if a not in by_id:
                raise _err(source, f"objects[{o.id}].occluders.{a}", "unknown object id")
            if o.id in by_id[a].occluders:
                raise _err(source, f"objects[{o.id}].occluders.{a}",
                           f"mutual occlusion: {a!r} occludes {o.id!r} and {o.id!r} occludes {a!r}")
    params = _parse_params(source, data.get("params", {}))
    for i, o in enumerate(objects):
        for a, by in o.inherited.items():
            for c in by:
                if c not in by_id:
                    raise _err(source, f"objects[{o.id}].inherited.{a}.{c}", "unknown object id")
                if params.occlusion_inheritance and o.id in by_id[c].setting_members(True):
                    raise _err(source, f"objects[{o.id}].inherited.{a}.{c}",
                               f"mutual occlusion: {c!r} would occlude {o.id!r} and {o.id!r} occludes {c!r}")
        if params.occlusion_inheritance and o.inherited:
            seen: set = set()
            for j, e in enumerate(o.memory):
                key = o.canonical(e.occluders, True)
                if key in seen:
                    raise _err(source, f"objects[{o.id}].memory[{j}].occluders",
                               f"setting {sorted(e.occluders)} is setting {sorted(key)}, which appears before "
                               "(an inherited occluder counts only while the occluder it inherits from is gone)")
                seen.add(key)
            objects[i] = replace(o, memory=tuple(MemoryEntry(o.canonical(e.occluders, True), e.observed)
                                                                for e in o.memory))
        if not params.occlusion_inheritance:
            for j, e in enumerate(o.memory):
                extra = sorted(e.occluders - set(o.occluders))
                if extra:
                    raise _err(source, f"objects[{o.id}].memory[{j}].occluders",
                               f"{extra[0]!r} is an inherited occluder, used only with params.occlusion_inheritance true")
    cycle = occlusion_cycle(objects, params.occlusion_inheritance)
    if cycle:
        raise _err(source, f"objects[{cycle[0]}].occluders.{cycle[1]}",
                   f"occlusion cycle {' -> '.join(map(repr, cycle))} (each occluder is nearer "
                   "the camera than the object it hides, so occlusion cannot go round)")
    steps = _number(source, "episode_steps", data.get("episode_steps", 10), integer=True, minimum=1,
                    maximum=MAX_EPISODE_STEPS)
    step = _number(source, "step", data.get("step", 0), integer=True, minimum=0, maximum=steps)
    name = _name(source, "name", data.get("name", Path(source).stem if source else "world"),
                 what="name", strict=False)
    return WorldModel(
        name=name, objects=tuple(objects),
        params=params,
        rewards=_parse_rewards(source, data.get("rewards", {})),
        episode_steps=steps, step=step,
    )


def builtin_names() -> list[str]:
    return sorted(p.stem for p in WORLDS_DIR.glob("*.json"))


def builtin_worlds() -> dict[str, WorldModel]:
    return {name: load_world(name) for name in builtin_names()}


def load_world(path_or_name: str | Path) -> WorldModel:
    """Load a world model from a JSON file or by built-in name (see `builtin_names()`)."""
    source = str(path_or_name)
    text_path = Path(path_or_name)
    builtin = WORLDS_DIR / f"{source}.json"
    try:
        exists = text_path.exists()
    except (OSError, ValueError):  # a name too long for the filesystem, a NUL byte
        exists = True  # let read_text say what is wrong with it
    if not exists and "/" not in source and source in builtin_names():
        text_path = builtin
    elif not exists:
        names = ", ".join(builtin_names())
        raise WorldModelError(source, None, f"no such file or built-in world (built-ins: {names})")
    try:
        text = read_text(text_path, source)
        data = parse_json(text, source)
    except InputError as exc:
        raise WorldModelError(exc.source, exc.field, exc.problem) from None
    return WorldModel.from_json(data, source=source)


# ---- params files (--params FILE) ---------------------------------------------------------

PARAMS_FORMAT = "dishbot-params"
# Keys a params file may hold besides the ModelParams fields (what `dishbot calibrate` writes).
PARAMS_METADATA = ("format", "version", "description", "trials", "intervals", "provenance")


def params_to_json(p: ModelParams) -> dict:
    """The `params` object of a world model (and of a params file)."""
    return {
        "theta_grasp": list(p.theta_grasp),
        "theta_dirty": list(p.theta_dirty),
        "theta_clean": list(p.theta_clean),
        "n_prior": p.n_prior,
        "k": p.k,
        "sample_beta": p.sample_beta,
        "occlusion_inheritance": p.occlusion_inheritance,
    }


def read_params(path: str | Path) -> tuple[ModelParams, dict]:
    """A params file: a JSON object with the world model's `params` field names (theta_grasp,
    theta_dirty, theta_clean, n_prior, ...; missing ones keep the paper's defaults) plus
    optional metadata (PARAMS_METADATA). Returns (params, record) where record is
    {"path", "sha256" (of the file's bytes), "params" (all fields, as used)} for sessions and
    results. Bad files raise WorldModelError naming the file, the field and the value."""
    import hashlib

    source = str(path)
    try:  # a regular file of at most 16 MB, strict JSON (planning.safeio)
        raw = read_bytes(path, source)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise WorldModelError(source, None, "not a UTF-8 text file") from None
        data = parse_json(text, source)
    except InputError as exc:
        problem = "no such params file" if exc.problem == "no such file" else exc.problem
        raise WorldModelError(exc.source, exc.field, problem) from None
    if not isinstance(data, dict):
        raise _err(source, "", f"expected a JSON object with model parameters, got {type(data).__name__}")
    if "format" in data and data["format"] != PARAMS_FORMAT:
        raise _err(source, "format", f"expected {PARAMS_FORMAT!r}, got {data['format']!r}")
    _check_keys(source, "", data, (*ModelParams.__dataclass_fields__, *PARAMS_METADATA))
    fields = {k: v for k, v in data.items() if k in ModelParams.__dataclass_fields__}
    if not fields:
        raise _err(source, "", "no model parameters (expected some of "
                               + ", ".join(ModelParams.__dataclass_fields__) + ")")
    params = _parse_params(source, fields, fld="")
    record = {"path": source, "sha256": hashlib.sha256(raw).hexdigest(), "params": params_to_json(params)}
    return params, record


def load_params(path: str | Path) -> ModelParams:
    """The ModelParams of a params file (`read_params` without the record)."""
    return read_params(path)[0]


def params_from_json(data: dict, source: str = "<params>") -> ModelParams:
    """ModelParams from a `params` object (as recorded in a session's metadata)."""
    return _parse_params(source, data, fld="")


def world_sha(world: WorldModel) -> str:
    """The world model's hash (16 hex digits of sha256 over its JSON form, keys sorted, no
    spaces): the `world_sha` key of the experiments' run stores (simulated, particle curve)
    and the `scenario_sha` of a robot experiment on the simulated environment. The one
    formula: the values in docs/experiments-simulated*/runs.csv are this one's."""
    text = json.dumps(world.to_json(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def save_world(world: WorldModel, path: str | Path) -> None:
    """Write atomically: a crash or a full disk never leaves a half-written world model, and
    no temporary file is left behind (`planning.safeio.write_atomic`)."""
    write_atomic(path, json.dumps(world.to_json(), indent=2, allow_nan=False) + "\n",
                 what="the world model")
