"""What the panels show, computed from the domain objects (no Textual here).

Both modes build the same `Snapshot`: the operator mode from a live `sessions.episode.Episode`,
the replay mode from a recorded session's steps. Every number comes from the planning
core (`planning.model`); this module only arranges them for display.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planning.world import WorldModel


@dataclass(frozen=True)
class BeliefRow:
    id: str
    location: str
    p_dirty: float
    p_grasp: float | None  # None once the object is in the dishwasher
    successes: int
    failures: int
    ratio: float  # occlusion ratio for the occluders present now
    occluded_by: tuple[str, ...]  # occluders present now (on the table)
    last_observation: str


@dataclass(frozen=True)
class LegendRow:
    """One perceived object of a camera frame, as the annotated image labels it."""

    id: str  # the robot's id (`#i` for an object perception found but the tracker did not keep)
    label: str  # the id with the simulator's name beside it: `obj2 (back)`
    ratio: float  # occlusion ratio in this frame
    occluders: tuple[str, ...]  # ids of the objects occluding it in this frame
    observed: str  # "D" (dirt seen) or "C"
    held: bool = False  # the object held up in this frame (a LIFT's observation frame)


@dataclass(frozen=True)
class Frame:
    """A camera image on screen: the PNG, what perception found in it, and what it is."""

    png: bytes
    legend: list[LegendRow]
    step: int  # the image after this many steps
    lifted: str | None = None  # a LIFT's observation frame: the action (e.g. "LIFT:obj1")


ActionValues = dict  # action text -> (value, standard error or None): `Episode.action_values()`


@dataclass(frozen=True)
class PlanView:
    """The proposal on screen. `value` is the planner's estimate of the proposal: its entry
    in the decision's root action values when there is one (the override list shows the same
    entry), else the decision's own value. It is the expected reward of the look-ahead
    (`horizon` steps), counting `dirty_left` (the world's reward, -5) for each dirty object
    still on the table after it; `finish_value` is the planner's value of FINISH now, the
    baseline that makes a negative value readable."""

    action: str
    value: float | None
    plan_s: float | None
    graph: dict | None  # PolicyGraph.to_json()
    chooser: str | None = None  # in replay: who chose the action that was taken
    value_se: float | None = None  # the value's standard error, when the planner gives one
    finish_value: float | None = None  # the planner's value of FINISH now (None: not known)
    dirty_left: float | None = None  # reward per dirty object left on the table (world.rewards)
    horizon: int | None = None  # steps of the look-ahead the value counts (None: not known)


@dataclass
class Snapshot:
    """Everything on screen at one moment of an episode."""

    step: int
    steps: int
    done: bool
    rows: list[BeliefRow]
    plan: PlanView | None
    rewards: list[float] = field(default_factory=list)  # reward of each finished step
    last: dict[str, Any] | None = None  # the last step: action, chooser, observation, reward, fault
    timing: dict[str, float] = field(default_factory=dict)
    frame_png: bytes | None = None
    world: WorldModel | None = None  # the belief shown
    frame: Frame | None = None  # the camera image after the last step (with its legend)
    lifted: Frame | None = None  # after a LIFT: the frame taken while the object was held up
    names: dict[str, str] = field(default_factory=dict)  # robot id -> the simulator's name

    @property
    def total_reward(self) -> float:
        return float(sum(self.rewards))


def legend_rows(perception: dict | None, names: dict[str, str] | None = None) -> list[LegendRow]:
    """The legend of an annotated frame from its recorded perception summary
    (`Perception.summary()` with the tracker's `ids` and `lifted`, as the Drake environment
    records it in each step's info): one row per perceived object."""
    from sessions.naming import label

    if not perception:
        return []
    ids = list(perception.get("ids") or [])

    def name(index) -> str:
        i = int(index)
        return ids[i] if i < len(ids) and ids[i] else f"#{i}"

    rows = []
    for obj in perception.get("objects", []):
        oid = name(obj["index"])
        rows.append(LegendRow(
            id=oid, label=label(oid, names), ratio=float(obj.get("ratio", 0.0)),
            occluders=tuple(sorted(name(k) for k in (obj.get("occluders") or {}))),
            observed="D" if obj.get("observed") == "dirty" else "C",
        ))
    held = perception.get("lifted")
    if held:
        rows.append(LegendRow(id=held, label=label(held, names), ratio=0.0, occluders=(),
                              observed="-", held=True))
    return rows


def names_at(meta_names: dict | None, records: list, position: int) -> dict[str, str]:
    """Robot id -> the simulator's name, as known after `position` steps."""
    names = dict(meta_names or {})
    for rec in records[:position]:
        names.update((getattr(rec, "info", None) or {}).get("names") or {})
    return names


def belief_rows(world: WorldModel, last_seen: dict[str, str] | None = None) -> list[BeliefRow]:
    """One row per object of `world`; `last_seen` maps id -> the last observation's text."""
    from planning import model

    p_dirty = model.dirty_probability(world)
    rows = []
    for i, obj in enumerate(world.objects):
        present = world.present_occluders(obj.id)
        on_table = obj.on_table
        rows.append(
            BeliefRow(
                id=obj.id,
                location=obj.location,
                p_dirty=float(p_dirty[i]),
                p_grasp=float(model.grasp_probability(world, obj.id)) if on_table else None,
                successes=obj.grasp_success,
                failures=obj.grasp_failure,
                ratio=float(model.ratio_of(world, obj.id, present)) if on_table else 0.0,
                occluded_by=tuple(sorted(present)) if on_table else (),
                last_observation=(last_seen or {}).get(obj.id) or _from_memory(obj),
            )
        )
    return rows


def _from_memory(obj) -> str:
    """The observation the world model started with ("@0": before the first step)."""
    if not obj.memory:
        return "-"
    entry = obj.memory[-1]
    return f"{entry.observed} @0"


def last_seen(steps: list[tuple[WorldModel, str, str | None]]) -> dict[str, str]:
    """Per object, the latest observation of it: `steps` are (world before, action, observation).

    The observation's dirt symbols belong to `planning.model.observed_objects(world, target)`,
    in that order; the grasp symbol belongs to the action's target.
    """
    from planning import model
    from planning.actions import Action, Observation

    seen: dict[str, str] = {}
    for index, (world, action_text, obs_text) in enumerate(steps, start=1):
        action = Action.parse(action_text)
        if action.target is None or not obs_text:
            continue
        obs = Observation.parse(obs_text)
        seen[action.target] = f"{'grasped' if obs.grasp else 'grasp failed'} @{index}"
        for oid, symbol in zip(model.observed_objects(world, action.target), obs.symbols):
            if symbol in ("D", "C"):
                seen[oid] = f"{'dirty' if symbol == 'D' else 'clean'} @{index}"
    return seen


def plan_view(decision: Any, chooser: str | None = None, values: ActionValues | None = None,
              world: WorldModel | None = None) -> PlanView | None:
    """A `planning.planner.Decision` (live) or a recorded decision's JSON as a `PlanView`.
    `values`: the decision's root action values (`Episode.action_values()`), the one source of
    the proposal's value when it has an entry; `world`: the belief planned on (its rewards)."""
    if decision is None:
        return None
    if isinstance(decision, dict):
        action, value = str(decision.get("action", "?")), decision.get("value")
        plan_s, graph = decision.get("plan_s"), decision.get("graph")
    else:
        graph = getattr(decision, "graph", None)
        action, value = str(decision.action), decision.value
        plan_s, graph = getattr(decision, "plan_s", None), None if graph is None else graph.to_json()
    value_se = (graph or {}).get("value_se") if value is not None else None
    if values and action in values:  # the same entry as the override list's
        value, value_se = values[action]
    finish = values.get("FINISH") if values else None
    horizon = (graph or {}).get("horizon")  # the look-ahead (the planner cuts it at the episode's end)
    return PlanView(
        action=action, value=None if value is None else float(value), plan_s=plan_s, graph=graph,
        chooser=chooser, value_se=None if value_se is None else float(value_se),
        finish_value=None if finish is None else float(finish[0]),
        dirty_left=None if world is None else float(world.rewards.dirty_left),
        horizon=None if horizon is None else int(horizon),
    )


def world_at(initial_world: WorldModel, records: list, position: int) -> WorldModel:
    """The belief after `position` finished steps."""
    if position == 0:
        return initial_world
    rec = records[position - 1]
    return WorldModel.from_json(rec.world_after, source=f"step {rec.index + 1}")


def rows_at(initial_world: WorldModel, records: list, position: int) -> list[BeliefRow]:
    history = [
        (
            WorldModel.from_json(r.world_before, source=f"step {r.index + 1}"),
            str(r.action),
            None if r.observation is None else str(r.observation),
        )
        for r in records[:position]
    ]
    return belief_rows(world_at(initial_world, records, position), last_seen(history))


def snapshot_at(
    initial_world: WorldModel,
    records: list,
    position: int,
    *,
    plan: PlanView | None,
    steps: int,
    done: bool,
    initial_frame: bytes | None = None,
    initial_perception: dict | None = None,
    names: dict[str, str] | None = None,
) -> tuple[Snapshot, list[BeliefRow] | None]:
    """The screen after `position` of `records` (StepRecords), and the rows one step before.
    `names` are the ground-truth names known at the start (a session's /meta names)."""
    done_records = records[:position]
    last = done_records[-1] if done_records else None
    known = names_at(names, records, position)
    snap = Snapshot(
        step=position,
        steps=steps,
        done=done,
        rows=rows_at(initial_world, records, position),
        world=world_at(initial_world, records, position),
        plan=plan,
        rewards=[float(r.reward) for r in done_records],
        last=None if last is None else {
            "action": str(last.action),
            "chooser": last.chooser,
            "observation": None if last.observation is None else str(last.observation),
            "reward": float(last.reward),
            "fault": last.fault,
        },
        timing=dict(last.timing) if last is not None else {},
        frame_png=_frame_at(records, position, initial_frame),
        frame=frame_at(records, position, initial_frame, initial_perception, known),
        lifted=lifted_frame(last, known),
        names=known,
    )
    previous = rows_at(initial_world, records, position - 1) if position > 0 else None
    return snap, previous


def frame_at(records: list, position: int, initial_frame: bytes | None,
             initial_perception: dict | None, names: dict[str, str]) -> Frame | None:
    """The latest camera frame up to `position`, with the legend of what perception found in it."""
    for rec in reversed(records[:position]):
        if rec.frame_png is not None:
            reports = (rec.info or {}).get("perception") or []
            return Frame(rec.frame_png, legend_rows(reports[-1] if reports else None, names), rec.index + 1)
    if initial_frame is None:
        return None
    return Frame(initial_frame, legend_rows(initial_perception, names), 0)


def lifted_frame(record, names: dict[str, str]) -> Frame | None:
    """A LIFT's observation frame (taken while the object was held up), if `record` has one."""
    png = getattr(record, "lifted_png", None) if record is not None else None
    if png is None:
        return None
    reports = (record.info or {}).get("perception") or []
    return Frame(png, legend_rows(reports[0] if reports else None, names), record.index + 1,
                 lifted=str(record.action))


def _frame_at(records: list, position: int, initial_frame: bytes | None) -> bytes | None:
    """The latest camera frame up to `position` (steps without a frame keep the last one)."""
    for rec in reversed(records[:position]):
        if rec.frame_png is not None:
            return rec.frame_png
    return initial_frame


WHO = {"planner": "auto", "operator-approve": "approved", "operator-override": "OVERRIDE",
       "operator": "operator"}


def action_label(action, names: dict[str, str] | None = None) -> str:
    """`LIFT:obj2 (back)`: an action with the simulator's name of its object beside the id."""
    from sessions.naming import label

    text = str(action)
    kind, _, target = text.partition(":")
    return f"{kind}:{label(target, names)}" if target else text


def step_line(record, names: dict[str, str] | None = None) -> str:
    """One short log line for a finished step (the log panel is narrow)."""
    grasp = {True: "grasped", False: "grasp FAILED", None: ""}[record.grasp]
    obs = "" if record.observation is None else f" obs {record.observation}"
    fault = f"  FAULT: {record.fault}" if record.fault else ""
    return (f"{record.index + 1:2d} {action_label(record.action, names):<11s} {WHO.get(record.chooser, record.chooser)}"
            f" {grasp}{obs}  {record.reward:+.2f} (total {record.total_reward:+.2f}){fault}")


@dataclass(frozen=True)
class ActionChoice:
    """One legal action in the override list, with what the operator needs to decide."""

    action: str  # the action's text (LIFT:obj1)
    label: str  # with the simulator's name: LIFT:obj1 (back)
    value: float | None  # the planner's estimate (None: this planner gives none)
    value_se: float | None  # its standard error (None: the planner gives none)
    p_dirty: float | None  # of the action's object (None for FINISH)
    p_grasp: float | None
    ratio: float | None  # its occlusion ratio now
    proposed: bool  # the planner's proposal
    as_good: bool = False  # not the proposal, but within the estimates' noise of it


NOISE_SE = 2.0  # two values closer than this many standard errors of their difference are "equal"


def within_noise(a: tuple[float, float | None], b: tuple[float, float | None]) -> bool:
    """The planner cannot tell the two estimates apart: equal, or closer than NOISE_SE standard
    errors of their difference (the errors taken as independent, which overstates the noise
    of estimates made on common random numbers: a conservative "equal")."""
    (va, sa), (vb, sb) = a, b
    if va == vb:
        return True
    if sa is None or sb is None:
        return False
    return abs(va - vb) <= NOISE_SE * (sa * sa + sb * sb) ** 0.5


def action_choices(actions: list[str], rows: list[BeliefRow], values: ActionValues | None,
                   proposed: str | None, names: dict[str, str] | None = None) -> list[ActionChoice]:
    """The override list's rows, in the order of `actions` (the legal actions)."""
    from sessions.naming import label

    by_id = {r.id: r for r in rows}
    best = (values or {}).get(proposed) if proposed else None
    out = []
    for text in actions:
        kind, _, target = text.partition(":")
        row = by_id.get(target) if target else None
        value = (values or {}).get(text)
        out.append(ActionChoice(
            action=text,
            label=f"{kind}:{label(target, names)}" if target else text,
            value=None if value is None else float(value[0]),
            value_se=None if value is None or value[1] is None else float(value[1]),
            p_dirty=None if row is None else row.p_dirty,
            p_grasp=None if row is None else row.p_grasp,
            ratio=None if row is None else row.ratio,
            proposed=text == proposed,
            as_good=text != proposed and best is not None and value is not None and within_noise(value, best),
        ))
    return out
