"""One name per object, everywhere a person reads one.

An object's name is the robot's own id: the tracker's `obj1`, `obj2`, ... in the Drake world
(the order perception first saw them), the world model's id in the simulated dynamics. Where
the simulator knows which true object a track is, its ground-truth name (the scenario's
`front`, `cup3`, ...) is shown beside it: `obj2 (back)`. The robot never decides from those
names; they are for people reading the console, the logs and the summaries.

`names` is the mapping the Drake environment keeps (`DrakeEnvironment.names`, recorded in a
session's /meta and each step's info): robot id -> ground-truth name.
"""

from __future__ import annotations

from typing import Iterable, Mapping


def label(oid: str, names: Mapping[str, str] | None = None) -> str:
    """`obj2 (back)`: the robot's id with the simulator's name beside it, or just the id."""
    truth = (names or {}).get(oid)
    return f"{oid} ({truth})" if truth and truth != oid else str(oid)


def truth_label(truth_name: str, names: Mapping[str, str] | None = None) -> str:
    """A ground-truth object (as the simulator's summaries list them) under the robot's id.

    With no names (the simulated dynamics, whose ids are the robot's) the name is returned as
    it is; a true object no track was ever matched to says so."""
    if not names:
        return str(truth_name)
    ids = [tid for tid, name in names.items() if name == truth_name]
    if not ids:
        return f"({truth_name}, never tracked)"
    return f"{'/'.join(sorted(ids, key=_id_order))} ({truth_name})"


def robot_id(truth_name: str, names: Mapping[str, str] | None) -> str | None:
    """The robot's id of a true object: the latest track matched to it (a track lost and
    found again gets a new id), or None when no track ever was."""
    ids = [tid for tid, name in (names or {}).items() if name == truth_name]
    return max(ids, key=_id_order) if ids else None


def labels(items: Iterable[str], names: Mapping[str, str] | None = None) -> str:
    """A summary list as one line: `obj2 (back), obj3 (cup1)`, or `none`. Its items are robot
    ids (the final summaries since issue 25); a simulator's name (a true object that was never
    tracked, or a session recorded before) is shown under the robot's id where there is one."""
    names = names or {}
    shown = [label(n, names) if n in names else truth_label(n, names) for n in items]
    return ", ".join(shown) if shown else "none"


def names_line(names: Mapping[str, str] | None) -> str:
    """`obj1 = front, obj2 = back` (empty when there are no ground-truth names)."""
    return ", ".join(f"{tid} = {name}" for tid, name in sorted((names or {}).items(), key=lambda kv: _id_order(kv[0])))


def _id_order(oid: str):
    """obj2 before obj10."""
    head = oid.rstrip("0123456789")
    tail = oid[len(head):]
    return head, int(tail) if tail else -1


def load_world_model(source):
    """`planning.world.load_world(source)`; when `source` is not a world model but names a
    Drake scenario, the error says so and how to get the world model the robot perceives there.

    Different things have different names: built-in world models named like a scenario
    (`sim-1` .. `sim-10`) are that scenario's capture (`dishbot capture`); hand-written ones
    (`worked-example`, `eight-cups`, `single-cup`) share no name with a scenario."""
    from pathlib import Path

    from planning.errors import WorldModelError
    from planning.world import load_world
    from scene.scenario import SCENARIO_DIR

    def exists(path) -> bool:  # a name too long for the filesystem is not a file either
        try:
            return path.exists()
        except (OSError, ValueError):
            return False

    try:
        return load_world(source)
    except WorldModelError:
        if not exists(Path(str(source))) and exists(SCENARIO_DIR / f"{source}.yaml"):
            raise WorldModelError(
                str(source), None,
                "is a Drake scenario, not a world model: the console and `dishbot run` plan on what "
                f"the robot perceives in it (`dishbot capture {source} -o FILE.json` writes that "
                "world model; `--env simulated` and `plan` take world models)") from None
        if Path(str(source)).suffix.lower() in (".yaml", ".yml") and exists(Path(str(source))):
            raise WorldModelError(
                str(source), None,
                "is YAML (a Drake scenario?), not a world model (JSON): `plan`, `simulate` and "
                f"`--env simulated` take world models (`dishbot capture {source} -o FILE.json` "
                "writes the one the robot perceives in a scenario)") from None
        raise
