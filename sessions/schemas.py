"""The JSON schemas of a session file's channels, and a small checker for what we read back.

A session file is MCAP with JSON-encoded messages, each channel with a JSON schema
(schema encoding ``jsonschema``) so that Foxglove shows them with their structure:

| topic      | schema                    | one message                                          |
| ---------- | ------------------------- | ---------------------------------------------------- |
| `/meta`    | `dishbot.SessionMeta`     | at the start: scenario, seed, planner, versions      |
| `/camera`  | `foxglove.CompressedImage`| per step: the annotated camera frame (PNG, base64)   |
| `/camera/lifted` | `foxglove.CompressedImage` | per LIFT: the frame taken with the object held up |
| `/step`    | `dishbot.Step`            | per step: a `StepRecord` without its image           |
| `/belief`  | `dishbot.Belief`          | per step: P(dirty), P(grasp), occlusion, location    |
| `/summary` | `dishbot.Summary`         | at a clean close: totals and the final state         |

plus, from the Drake world, the robot log in Foxglove's protobuf schemas (`FOXGLOVE_TOPICS`:
`/tf`, `/joint_states`, `/scene`; sessions/robot_log.py).

The checker (`check`) is deliberately small: it verifies the fields the reader relies on
(presence and JSON type, recursively for nested objects in the schema) so that a foreign or
damaged file is refused with the field that is wrong. It is not a general JSON-schema
validator and the project does not depend on one.
"""

from __future__ import annotations

import json
from typing import Any

SESSION_FORMAT = "dishbot-session"
SESSION_VERSION = 1

_NUMBER = {"type": "number"}
_STRING = {"type": "string"}
_OBJECT = {"type": "object"}

META_SCHEMA: dict[str, Any] = {
    "title": "dishbot.SessionMeta",
    "description": "How the session was run: enough to re-run it (`dishbot replay --verify`).",
    "type": "object",
    "required": ["format", "version", "env", "seed", "steps", "planner"],
    "properties": {
        "format": {"type": "string", "const": SESSION_FORMAT},
        "version": {"type": "integer"},
        "env": {"type": "string", "description": "drake | simulated"},
        "scenario": {"type": ["string", "null"], "description": "Drake scenario name or file"},
        "scenario_data": {"type": ["object", "null"], "description": "the scenario as loaded"},
        "world": {"type": ["string", "null"], "description": "world-model name or file (simulated)"},
        "initial_world": {"type": ["object", "null"], "description": "world-model JSON at step 0"},
        "seed": {"type": "integer"},
        "steps": {"type": "integer"},
        "planner": {
            "type": "object",
            "required": ["name", "params"],
            "properties": {"name": _STRING, "params": _OBJECT},
        },
        "env_params": {"type": "object"},
        "versions": {"type": "object", "description": "package versions"},
        "created": {"type": "string", "description": "UTC time the run started (ISO 8601)"},
        "command": {"type": ["string", "null"]},
        "names": {"type": "object", "description": "robot id -> the simulator's name (for people)"},
        "initial_perception": {"type": ["object", "null"], "description": "the first frame's perception summary"},
        "params_file": {"type": "object", "description": "--params FILE: path, sha256, params"},
        "perception_file": {"type": "object", "description": "--perception FILE: path, sha256, params"},
        "world_sample": {"type": "object", "description": "the seed's randomised world (scene.variation)"},
        "sensor": {"type": "object", "description": "the camera model"},
        "clock": {"type": "string", "description": "log times: simulated (seconds of the Drake "
                                                   "world's clock) or step (1 s per step)"},
    },
}

_TIMESTAMP = {
    "type": "object",
    "required": ["sec", "nsec"],
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}

COMPRESSED_IMAGE_SCHEMA: dict[str, Any] = {
    "title": "foxglove.CompressedImage",
    "description": "A compressed image (Foxglove's schema; PNG data base64-encoded in JSON)",
    "type": "object",
    "required": ["timestamp", "frame_id", "data", "format"],
    "properties": {
        "timestamp": _TIMESTAMP,
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}

STEP_SCHEMA: dict[str, Any] = {
    "title": "dishbot.Step",
    "description": "One step of the episode: what was known, decided, done and observed.",
    "type": "object",
    "required": ["index", "action", "chooser", "reward", "world_before", "world_after",
                 "timing", "info", "total_reward", "done"],
    "properties": {
        "index": {"type": "integer", "minimum": 0},
        "action": {"type": "string", "description": "LIFT:id | WASH:id | FINISH"},
        "chooser": {"type": "string",
                    "enum": ["planner", "operator-approve", "operator-override", "operator"]},
        "decision": {
            "type": ["object", "null"],
            "description": "the planner's proposal: action, value, plan_s, info, graph; replans: "
                           "the planner seeds of the operator's replans before it (console `r`); "
                           "action_values: the root action values the operator was shown, "
                           "action -> [value, standard error or null]",
            "properties": {"action": _STRING, "value": {"type": ["number", "null"]},
                           "plan_s": _NUMBER, "graph": {"type": ["object", "null"]},
                           "info": _OBJECT, "replans": {"type": "array"}, "action_values": _OBJECT},
        },
        "observation": {"type": ["string", "null"], "description": "e.g. S,D,C"},
        "grasp": {"type": ["boolean", "null"]},
        "reward": _NUMBER,
        "total_reward": _NUMBER,
        "done": {"type": "boolean"},
        "fault": {"type": ["string", "null"]},
        "world_before": _OBJECT,
        "world_after": _OBJECT,
        "timing": {"type": "object", "description": "seconds: plan_s, update_s, act_s, render_s, perceive_s"},
        "has_frame": {"type": "boolean"},
        "has_lifted_frame": {"type": "boolean"},
        "info": _OBJECT,
    },
}

SUMMARY_SCHEMA: dict[str, Any] = {
    "title": "dishbot.Summary",
    "description": "Written when a session closes cleanly.",
    "type": "object",
    "required": ["steps", "total_reward", "done", "ended"],
    "properties": {
        "steps": {"type": "integer"},
        "total_reward": _NUMBER,
        "done": {"type": "boolean"},
        "ended": {"type": "string", "description": "done | interrupted | closed"},
        "final": {"type": ["object", "null"], "description": "in_dishwasher, dirty_on_table, ..."},
    },
}

BELIEF_SCHEMA = {
    "title": "dishbot.Belief",
    "description": "The robot's belief after n steps (sequence n): per object, from its own sensing.",
    "type": "object",
    "required": ["step", "timestamp", "objects"],
    "properties": {
        "step": {"type": "integer", "minimum": 0, "description": "steps taken so far"},
        "timestamp": _TIMESTAMP,
        "objects": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["id", "location", "p_dirty", "p_grasp", "occlusion"],
                "properties": {
                    "id": {"type": "string"},
                    "location": {"type": "string", "description": "table | dishwasher | ..."},
                    "on_table": {"type": "boolean"},
                    "p_dirty": {"type": "number", "description": "P(dirty) from the observation memory"},
                    "p_grasp": {"type": ["number", "null"], "description": "P(grasp succeeds); null off the table"},
                    "occlusion": {"type": "number", "description": "occlusion ratio by the occluders present"},
                    "occluded_by": {"type": "array", "items": {"type": "string"}},
                    "grasp_success": {"type": "integer"},
                    "grasp_failure": {"type": "integer"},
                    "centroid": {"type": "array", "items": {"type": "number"}},
                },
            },
        },
    },
}


TOPICS: dict[str, dict[str, Any]] = {
    "/meta": META_SCHEMA,
    "/camera": COMPRESSED_IMAGE_SCHEMA,
    "/camera/lifted": COMPRESSED_IMAGE_SCHEMA,
    "/step": STEP_SCHEMA,
    "/belief": BELIEF_SCHEMA,
    "/summary": SUMMARY_SCHEMA,
}

# The robot log's Foxglove channels (protobuf, schemas from foxglove-sdk; sessions/robot_log.py).
# Replay does not need them; the reader checks their encoding and schema name and skips them.
FOXGLOVE_TOPICS: dict[str, str] = {
    "/tf": "foxglove.FrameTransforms",
    "/joint_states": "foxglove.JointStates",
    "/scene": "foxglove.SceneUpdate",
}


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, sort_keys=True).encode("utf-8")


_JSON_TYPES = {
    "object": dict,
    "array": list,
    "string": str,
    "boolean": bool,
}


def _is_type(value: Any, name: str) -> bool:
    if name == "null":
        return value is None
    if name == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if name == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, _JSON_TYPES[name])


def check(value: Any, schema: dict[str, Any], where: str = "") -> str | None:
    """The first problem of `value` against `schema` as "field: problem", or None.

    Checks `type`, `required`, `properties` and `items` (recursively), `const`, `enum`,
    `minimum` and `maximum` - the keywords the schemas above use.
    """
    types = schema.get("type")
    if types is not None:
        names = [types] if isinstance(types, str) else list(types)
        if not any(_is_type(value, t) for t in names):
            return f"{where or 'message'}: expected {' or '.join(names)}, got {type(value).__name__}"
    if "const" in schema and value != schema["const"]:
        return f"{where or 'message'}: expected {schema['const']!r}, got {value!r}"
    if "enum" in schema and value not in schema["enum"]:
        return f"{where or 'message'}: {value!r} is not one of {schema['enum']}"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if "minimum" in schema and value < schema["minimum"]:
            return f"{where}: {value} is below {schema['minimum']}"
        if "maximum" in schema and value > schema["maximum"]:
            return f"{where}: {value} is above {schema['maximum']}"
    if isinstance(value, dict):
        for key in schema.get("required", []):
            if key not in value:
                return f"{where + '.' if where else ''}{key}: missing"
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                problem = check(value[key], sub, f"{where + '.' if where else ''}{key}")
                if problem:
                    return problem
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            problem = check(item, schema["items"], f"{where or 'message'}[{i}]")
            if problem:
                return problem
    return None
