"""Perception files (`--perception FILE`): PerceptionParams from a JSON object.

A JSON object with PerceptionParams field names (any subset; the rest keep the defaults of scene/perception/params.py)
and an optional "description", e.g. {"dirty_pixels": 100} (the paper's dirt rule). Read like a
--params file (planning.world.read_params): strict JSON through planning.safeio, every field
typed and bounded, a bad one an InputError naming the file, the field and the value (exit 2).
"""

from __future__ import annotations

from dataclasses import fields

from planning.errors import InputError
from scene.perception.params import PerceptionParams

PERCEPTION_FILE_METADATA = ("description",)
NOT_IN_FILE = ("seed",)          # the command's (its --seed, where it has one), never a file's
MAX_COUNT = 1_000_000            # an integer field (pixels, iterations, cells): beyond this, no frame
MAX_ROUNDS = 100                 # ... and the fields that repeat a pass over the image
MAX_COLOURS = 256                # colour prototypes of dirt_colours / clean_colours


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _known_fields() -> list[str]:
    return [f.name for f in fields(PerceptionParams) if f.name not in NOT_IN_FILE]


def _file_value(source: str, name: str, value, default):
    """One field of a perception file, typed like its default (bool, int, float, a pair of
    numbers, a list of [r, g, b] colours); InputError(source, name, problem) otherwise."""
    import math

    def number(fld, v, integer=False, lo=None, hi=None):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(source, fld, f"expected {'a whole number' if integer else 'a number'}, got {_short(v)}")
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(source, fld, f"must be finite, got {v!r}")
        if integer and not isinstance(v, int):
            raise InputError(source, fld, f"expected a whole number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise InputError(source, fld, f"must be a whole number in {lo}..{hi}, got {v!r}")
        return v if integer else float(v)

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise InputError(source, name, f"expected true or false, got {_short(value)}")
        return value
    if isinstance(default, int):
        hi = MAX_ROUNDS if name.endswith("_rounds") else MAX_COUNT
        return number(name, value, integer=True, lo=0, hi=hi)
    if isinstance(default, float):
        return number(name, value)
    if isinstance(default, tuple) and default and isinstance(default[0], float):   # workspace_min / _max
        if not isinstance(value, list) or len(value) != len(default):
            raise InputError(source, name, f"expected [x, y] (metres), got {_short(value)}")
        return tuple(number(f"{name}[{i}]", v) for i, v in enumerate(value))
    if isinstance(default, tuple):                                                  # colour lists
        if not isinstance(value, list) or len(value) > MAX_COLOURS:
            raise InputError(source, name, f"expected a list of at most {MAX_COLOURS} colours [r, g, b] "
                                           f"(sRGB, 0..255), got {_short(value)}")
        out = []
        for i, c in enumerate(value):
            if not isinstance(c, list) or len(c) != 3:
                raise InputError(source, f"{name}[{i}]", f"expected a colour [r, g, b] (sRGB, 0..255), got {_short(c)}")
            out.append(tuple(number(f"{name}[{i}][{j}]", v, integer=True, lo=0, hi=255) for j, v in enumerate(c)))
        return tuple(out)
    raise InputError(source, name, "cannot be set from a file")   # a field of a type added later


def perception_changes(data, source: str) -> dict:
    """The PerceptionParams fields of a perception file's object (or of its record's `params`),
    typed (tuples for lists) and checked, alone and together (`PerceptionParams.__post_init__`);
    InputError naming `source`, the field and the value."""
    import difflib

    if not isinstance(data, dict):
        raise InputError(source, None, f"expected a JSON object with perception parameters, e.g. "
                                       f'{{"dirty_pixels": 100}}, got {type(data).__name__}')
    known = _known_fields()
    defaults = PerceptionParams()
    changes = {}
    for name, value in data.items():
        if name in PERCEPTION_FILE_METADATA:
            continue
        if name in NOT_IN_FILE:
            raise InputError(source, name, "not set by a perception file: the command decides perception's "
                                           "seed (with its --seed where it has one)")
        if name not in known:
            close = difflib.get_close_matches(str(name), known, n=3)
            hint = (f"did you mean {' or '.join(close)}?" if close else
                    "the fields are PerceptionParams' in scene/perception/params.py (docs/perception.md)")
            raise InputError(source, str(name), f"unknown perception parameter; {hint}")
        changes[name] = _file_value(source, name, value, getattr(defaults, name))
    try:
        PerceptionParams(**changes)
    except InputError as exc:
        raise InputError(source, exc.field, exc.problem) from None
    return changes


def perception_json(changes: dict) -> dict:
    """The JSON form of `perception_changes`' result (tuples as lists): a record's `params`."""
    def plain(v):
        return [plain(x) for x in v] if isinstance(v, tuple) else v

    return {k: plain(v) for k, v in changes.items()}


def read_perception_params(path) -> tuple[PerceptionParams, dict]:
    """A perception file (`--perception FILE`): a JSON object with PerceptionParams field names
    (missing ones keep the defaults) and an optional "description". Returns (params, record)
    where record is {"path", "sha256" (of the file's bytes), "params" (the file's fields, as
    used)} for sessions and results; the params' seed is the default's (the command sets its
    own with `perception_params(record, seed=...)`). A bad file raises InputError naming the
    file, the field and the value."""
    import hashlib

    from planning.safeio import read_json_file

    source = str(path)
    data, raw = read_json_file(path, "perception file")   # (at most 16 MB, strict JSON)
    changes = perception_changes(data, source)
    if not changes:
        raise InputError(source, None, "no perception parameters (a JSON object of PerceptionParams fields, "
                                       'e.g. {"dirty_pixels": 100})')
    record = {"path": source, "sha256": hashlib.sha256(raw).hexdigest(), "params": perception_json(changes)}
    return PerceptionParams(**changes), record


def perception_params(record: dict | None, *, seed: int = 0) -> PerceptionParams:
    """The PerceptionParams a --perception record (`read_perception_params`) stands for, with
    perception's seed `seed`; the defaults for None. The record's `params` are checked again (a
    session's recorded ones: InputError naming the record's file "(as recorded)")."""
    if not record:
        return PerceptionParams(seed=seed)
    source = f"{record.get('path', 'perception parameters')} (as recorded)"
    return PerceptionParams(seed=seed, **perception_changes(record.get("params"), source))


def describe_perception(record: dict) -> str:
    """One line for people: a --perception record's file, sha256 and fields (what `dishbot run`,
    `replay`, `perceive` and the benches print)."""
    params = record.get("params")
    fields_text = ", ".join(f"{k}={v}" for k, v in params.items()) if isinstance(params, dict) else _short(params)
    return (f"perception parameters from {record.get('path')} (sha256 {str(record.get('sha256', ''))[:16]}): "
            f"{fields_text}")


__all__ = ["read_perception_params", "perception_params", "perception_changes", "perception_json",
           "describe_perception"]
