"""`DrakeEnvironment`: the Environment contract on the Drake world, seen through perception.

What the robot knows comes only from the camera: each frame is rendered, perceived and
tracked (`scene.perception.Tracker`), and the tracker's world model is the belief from the
real history. Actions go to `DrakeWorld.execute(kind, centroid of the tracked object)`; a
LIFT's frame taken while the object is held up is the frame the observation is made in.

The reward comes from the simulation's ground truth (model.md's table), not from what the
robot believes:
- LIFT: `rewards.lift`, whatever happened;
- WASH: for each object that entered the dishwasher during the action, `wash_dirty` if it is
  truly dirty and `wash_clean` if not; `failed_grasp` when nothing entered it;
- at FINISH or after the last step: `dirty_left` for each truly dirty object that is not in
  the dishwasher. The paper says "on the table"; an object knocked onto the floor is counted
  too (it was not washed, and knocking dirty cups off the table must not pay).

Faults - the action aborted (no IK solution, a collision, a drop, diverging physics), an
object knocked over or pushed, an object lost from view or appearing - are reported in the
step's `fault` (one line) and `info["events"]`; the episode goes on from what the camera sees
(the paper: "the POMDP approach adapted to these unexpected situations because it always
planned actions based on the belief estimated from current sensor readings"). A failed grasp
is an outcome the model expects, not a fault.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from planning.actions import Action
from planning.simulation import StepResult
from planning.world import Rewards
from sessions.errors import EpisodeError

# Tracker events that are faults of the step (others - "hidden", "washed" - are expected).
FAULT_EVENTS = ("vanished", "moved", "appeared", "unknown-target")
TRUTH_MATCH_M = 0.06   # a track and a true object are the same when this close in (x, y)


def load_scenario_source(source):
    """(Scenario, name, data to record) from a scenario name, a YAML file or recorded data.

    The recorded data is the scenario's YAML text, so a session re-runs the world it was
    recorded in even if the file changed since (`{"name", "source", "yaml", "resolved_yaml"}`):
    `resolved_yaml` is the scenario with every default written out (the camera's noise model
    and its parameters, the per-seed variation ranges), and a re-run uses it when present, so
    changed defaults in the code do not change a recorded world either.
    """
    from pydrake.common.yaml import yaml_dump_typed

    from scene.scenario import SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario

    if isinstance(source, dict):
        key = "resolved_yaml" if isinstance(source.get("resolved_yaml"), str) else "yaml"
        if not isinstance(source.get(key), str):
            raise ScenarioError("session /meta", "scenario_data.yaml", "missing")
        name = str(source.get("name") or "recorded scenario")
        return parse_scenario(source[key], f"session scenario {name}"), name, dict(source)
    scenario = load_scenario(source)  # validates, and raises ScenarioError for bad input
    p = Path(source)
    if not (p.suffix in (".yaml", ".yml") or p.exists()):
        p = SCENARIO_DIR / f"{source}.yaml"
    text = p.read_text(encoding="utf-8")
    return scenario, str(source), {"name": str(source), "source": str(p), "yaml": text,
                                   "resolved_yaml": yaml_dump_typed(scenario)}


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


class DrakeEnvironment:
    """The Drake world + perception + tracking (docs/architecture.md, "Environments").

    `frame_png` is the annotated image of the latest frame (after the last step; at start,
    the first frame). `init_timing` holds the seconds spent building the world, rendering and
    perceiving the first frame. Extra keyword arguments: `perception_params`
    (scene.perception.params.PerceptionParams), `model_params`, `rewards` (planning.world),
    `aim_noise_mm`. `names` maps each tracked id to the simulator's name of that object
    (sessions/naming.py: for people, never for the robot's decisions).
    """

    def __init__(self, scenario, seed: int, *, steps: int = 10, meshcat=None,
                 perception_params=None, model_params=None, rewards: Rewards | None = None,
                 aim_noise_mm: float = 0.0):
        from scene.perception.params import PerceptionParams
        from scene.perception.tracker import Tracker
        from scene.world import DrakeWorld

        if steps < 1:
            raise EpisodeError(f"an episode needs at least one step (got steps={steps})")
        self.steps = int(steps)
        # `dishbot act --noise-mm`: extra error on the perceived target point (a random direction)
        self.aim_noise_m = float(aim_noise_mm) / 1000.0
        self._aim_rng = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(1)[0])
        self.rewards = rewards if rewards is not None else Rewards()
        self.sim, build_s = _timed(DrakeWorld, scenario, seed, meshcat=meshcat)
        self.scenario = self.sim.scenario
        self.tracker = Tracker(perception_params if perception_params is not None else PerceptionParams(),
                               name=self.scenario.name, model_params=model_params,
                               rewards=self.rewards, episode_steps=self.steps)
        frame, render_s = _timed(self.sim.render)
        report, perceive_s = _timed(self.tracker.observe, frame)
        self._world = self.tracker.world_model()
        self.frame_png, draw_s = _timed(self._annotate, frame, report)
        self.init_timing = {"build_s": build_s, "render_s": render_s, "perceive_s": perceive_s,
                            "draw_s": draw_s}
        self.init_warnings = list(report.warnings)
        self.init_perception = self._perception_json(report)
        # The simulator's name of each tracked object (id -> ground-truth name), kept over the
        # episode: for people reading reports and the console, never for the robot's decisions.
        self.names: dict[str, str] = {}
        self._learn_names(self.sim.ground_truth())
        self.step_count = 0
        self.done = False
        self.total_reward = 0.0

    # ---- Environment contract --------------------------------------------------------
    def world_model(self):
        return self._world

    def execute(self, action: Action) -> StepResult:
        if self.done:
            raise EpisodeError("the episode is over: no more steps")
        truth_before = {o.name: o for o in self.sim.ground_truth()}
        lifted: list = []

        def observe(frame):  # called by DrakeWorld while a LIFT holds the object up
            lifted.append(frame)

        if action.kind == "FINISH":
            outcome = self.sim.execute("FINISH")
        else:
            if action.target not in self._world.ids:
                raise EpisodeError(f"{action}: no tracked object {action.target!r}")
            centroid = np.asarray(self._world.object(action.target).centroid, dtype=float)
            if self.aim_noise_m > 0:
                d = self._aim_rng.normal(size=3)
                centroid = centroid + d / np.linalg.norm(d) * self.aim_noise_m
            outcome = self.sim.execute(action.kind, centroid,
                                       observe=observe if action.kind == "LIFT" else None)
        frame, render_s = _timed(self.sim.render)
        step_report, perceive_s = _timed(self.tracker.after_action, action, frame,
                                         lifted[0] if lifted else None)
        self._world = self.tracker.world_model()
        after_report = step_report.reports[-1] if step_report.reports else None
        self.frame_png, draw_s = _timed(self._annotate, frame, after_report)
        lifted_png = None
        if lifted and action.kind == "LIFT" and step_report.reports:  # reports[0]: the lifted frame
            lifted_png, lifted_draw_s = _timed(self._annotate, lifted[0], step_report.reports[0])
            draw_s += lifted_draw_s
        truth_after = self.sim.ground_truth()
        self._learn_names(truth_after)

        reward, washed = self._reward(action, truth_before, truth_after)
        self.step_count += 1
        self.done = action.kind == "FINISH" or self.step_count >= self.steps
        if self.done:
            reward += self._terminal(truth_after)
        self.total_reward += reward

        events = list(step_report.events)
        fault = self._fault(outcome, events)
        info = {
            "outcome": {"ok": bool(outcome.ok), "reason": outcome.reason, "held": bool(outcome.held),
                        "hand_target": outcome.target, "sim_s": float(outcome.sim_s),
                        "lifted_time": float(lifted[0].time) if lifted else None},  # simulated s
            "events": events,
            "observed": list(step_report.observed),
            "washed": washed,
            "perception": [self._perception_json(r) for r in step_report.reports],
            "truth": [o.to_json() for o in truth_after],
            "tracked": self.track_truth(truth_after),
            "names": dict(self.names),
            "frame_png": self.frame_png,
            "lifted_png": lifted_png,
            "timing": {"sim_wall_s": float(outcome.wall_s), "sim_s": float(outcome.sim_s),
                       "render_s": render_s, "perceive_s": perceive_s, "draw_s": draw_s},
        }
        if fault:
            info["fault"] = fault
        return StepResult(self._padded(step_report.observation), reward, step_report.grasp,
                          self.done, info)

    def final_summary(self) -> dict:
        truth = self.sim.ground_truth()
        in_dw = [o.name for o in truth if o.location == "dishwasher"]
        return {
            "in_dishwasher": in_dw,
            "dirty_on_table": [o.name for o in truth if o.dirty and o.location == "table"],
            "dirty_elsewhere": [o.name for o in truth if o.dirty and o.location not in ("table", "dishwasher")],
            "clean_in_dishwasher": [o.name for o in truth if not o.dirty and o.location == "dishwasher"],
            "dirty_total": sum(1 for o in truth if o.dirty),
            "total_reward": self.total_reward,
            "tracked": self.track_truth(truth),
            "names": dict(self.names),
        }

    # ---- helpers ---------------------------------------------------------------------
    def _padded(self, observation):
        """The observation with k symbols, "-" for missing objects (model.md: "fewer than k
        such objects pad with a none symbol"), as the planners' observation space has it."""
        if observation is None:
            return None
        from planning.actions import NONE_SYMBOL, Observation

        k = self._world.params.k
        symbols = tuple(observation.symbols)[:k]
        return Observation(observation.grasp, symbols + (NONE_SYMBOL,) * (k - len(symbols)))

    def _annotate(self, frame, report) -> bytes:
        from scene.perception.draw import draw, to_png

        return to_png(draw(frame, report.perception, report.ids, lifted=report.lifted))

    @staticmethod
    def _perception_json(report) -> dict:
        out = report.perception.summary()
        out["ids"] = list(report.ids)
        out["lifted"] = report.lifted
        return out

    def _reward(self, action: Action, before: dict, after: list) -> tuple[float, list[str]]:
        r = self.rewards
        if action.kind == "FINISH":
            return 0.0, []
        if action.kind == "LIFT":
            return float(r.lift), []
        washed = [o.name for o in after
                  if o.location == "dishwasher" and before[o.name].location != "dishwasher"]
        if not washed:
            return float(r.failed_grasp), []
        return float(sum(r.wash_dirty if before[n].dirty else r.wash_clean for n in washed)), washed

    def _terminal(self, truth: list) -> float:
        left = sum(1 for o in truth if o.dirty and o.location != "dishwasher")
        return float(self.rewards.dirty_left) * left

    @staticmethod
    def _fault(outcome, events: list[dict]) -> str | None:
        parts = []
        if not outcome.ok and not outcome.reason.startswith("grasp failed"):
            parts.append(outcome.reason)
        for e in events:
            if e.get("event") in FAULT_EVENTS:
                extra = f" {e['distance_m'] * 100:.0f} cm" if "distance_m" in e else ""
                parts.append(f"{e['id']} {e['event']}{extra}")
        return "; ".join(parts) if parts else None

    def _learn_names(self, truth: list) -> None:
        """Remember which true object each tracked object on the table is (`names`)."""
        for tid, name in self.track_truth(truth).items():
            if name is not None:
                self.names[tid] = name

    def track_truth(self, truth: list | None = None) -> dict:
        """Which true object each tracked object is (nearest in the table plane), for reports."""
        return track_truth(self.tracker, truth if truth is not None else self.sim.ground_truth())


def track_truth(tracker, truth: list) -> dict:
    """tracked id -> the name of the true object within TRUTH_MATCH_M of it in the table plane
    (None if none), for the tracks on the table: for people reading reports, never the robot."""
    out = {}
    for tid, t in tracker.tracks.items():
        if t.location != "table":
            continue
        best, bd = None, TRUTH_MATCH_M
        for o in truth:
            d = float(np.linalg.norm(np.asarray(o.pose)[:2, 3] - np.asarray(t.position)[:2]))
            if d < bd:
                best, bd = o.name, d
        out[tid] = best
    return out
