"""`DrakeEnvironment`: the Environment contract on the Drake world, seen through perception.

What the robot knows comes only from the camera: each frame is rendered, perceived and
tracked (`scene.perception.Tracker`), and the tracker's world model is the belief from the
real history. Actions go to `DrakeWorld.execute(kind, centroid of the tracked object)`; a
LIFT's frame taken while the object is held up is the frame the observation is made in.

The reward is planning's (`planning.world.Rewards.of_action` and `.left`: model.md's table),
counted on the simulation's ground truth, not on what the robot believes: a WASH is paid for
each object that entered the dishwasher during the action, as truly dirty or clean; at FINISH
or after the last step each truly dirty object not in the dishwasher is charged. The paper says
"on the table"; an object knocked onto the floor is counted too (it was not washed, and
knocking dirty cups off the table must not pay).

Feasibility (contract 1 and 3 of the helpers' contracts; docs/world-model.md): after every
frame, each object on the table gets a grasp plan (`DrakeWorld.plan_grasp`: the candidates of
scene/grasping.py checked by IK and against the other objects' perceived point clouds - the
clouds of the last frame, or the last one seen for a hidden object). An object no candidate
can grasp carries the reason in the world model's `infeasible`, so its LIFT/WASH are not legal
actions; it is re-checked every step (washing a neighbour can free it). Asked to act on it
anyway, the environment does not move the arm: `info["infeasible"]` holds the reason, the
reward is 0 (nothing was attempted: no failed-grasp penalty, no grasp count), the observation
is None and the step counts. Otherwise the plan found for the target is the one executed.

Grasp success comes from the hand (finger positions after closing, `info["hand"]`) checked
against vision (`Tracker.after_action(..., hand=...)`).

What the hand felt (docs/drake-world.md, "Learning from what the hand senses"): a grasp whose
descent stopped short is a failure whose cause the robot sensed (`info["sensed"]`, from the
wrist's wrench: scene.motion.felt_contact). It is recorded for that object as an obstacle
("what the hand felt in step N") that every later grasp check of the object keeps clear of,
so the next attempt uses another candidate, or none avoids it and the object is known
infeasible, "blocked by what the hand felt in step N"; the failure is reported in the step's
events ("grasp-failed" with "sensed") but not counted in the grasp counts. After
`FELT_MAX_STOPS` such stops held at one object it is known infeasible whatever the candidates
("the hand was stopped short on 2 approaches ..."): a third approach into what stopped two is
a step thrown away. What was felt holds while the scene there is unchanged. When the front
of the hand was over the object's own perceived extent (within `FELT_OWN_M`, nearer to it
than to any other), the hand felt a part of the object itself that the camera does not show
in full (its straws): only the object itself leaving or moving changes that (generated scene
gen-1-005: the same straws stopped five descents while the LIFTs between them moved a duck
beside the cup). Otherwise it is forgotten
("felt-forgotten") and the object checked afresh when a neighbour that could have been what
the hand felt moves (more than `FELT_MOVED_M`) or leaves the table: a tracked neighbour within
`FELT_NEAR_M` whose perceived extent comes within `FELT_CAUSE_M` of the felt points in the
table plane, or one with no extent yet; when an object appears within `FELT_NEAR_M`; or when
the object leaves the table or moves more than `FELT_CARRY_M`. A neighbour whose extent is
far from what was felt cannot have stopped the hand: washing it changes nothing there (a
cup's own straws, which the camera sees only in part, stop every top grasp of it).
When only the object moved (the hand pressed on what it felt and pushed the object: the
straws' cup slides 3-4 cm), what was felt is the object's own and moves with it
("felt-moved"); a lying cup or a toy has no straws, so there it was its body, and it is
forgotten. The stretch of the felt line the camera sees empty after the action is left out
(`felt_not_seen_free`).

Faults - the action aborted (a collision, a drop, diverging physics), an object knocked over
or pushed, the target neither in the hand nor at its place ("lost"), the hand and vision
disagreeing, an object lost from view or appearing, an object still moving - are reported in
the step's `fault` (one line) and `info["events"]`; an object that left the table is named
with where the simulator has it (`info["left_table"]`). The episode goes on from what the
camera sees (the paper: "the POMDP approach adapted to these unexpected situations because it
always planned actions based on the belief estimated from current sensor readings"). A failed
grasp is an outcome the model expects, not a fault.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from planning.actions import Action
from planning.planner import StepResult
from planning.world import Rewards
from sessions.errors import EpisodeError

# Tracker events that are faults of the step (others - "hidden", "washed" - are expected).
FAULT_EVENTS = ("vanished", "moved", "appeared", "unknown-target", "lost", "hand-vision-mismatch")
TRUTH_MATCH_M = 0.06   # a track and a true object are the same when this close in (x, y)
# What the hand felt at an object (a blocked descent) holds while the scene there is the same:
# the object and every tracked object within FELT_NEAR_M of it (x, y) stay within FELT_MOVED_M.
FELT_NEAR_M = 0.2
FELT_MOVED_M = 0.03
FELT_CAUSE_M = 0.05    # a neighbour whose extent comes this close to the felt points (x, y) may be what was felt
FELT_OWN_M = 0.01      # the hand's front this close (x, y) to the object's own extent, nearer than to any other: its own part
FELT_MAX_STOPS = 2     # sensed stops held at one object that make it known infeasible
FELT_CARRY_M = 0.1     # the object itself moved up to this: what was felt moved with it (it is its own)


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


def felt_not_seen_free(points: np.ndarray, ring: int, frame) -> tuple[np.ndarray, int]:
    """What the hand felt (rings of `ring` points along the contact line, scene.motion.felt_contact)
    less the rings whose points the depth image of `frame` all proves empty (the camera sees
    beyond each: scene.perception.shape.FreeSpace): nothing there touched the hand. The line
    runs from the wrist to past the fingertips, and where along it the contact was is not
    measured; the stretch high above every object, which the camera sees empty, otherwise
    blocked every later top grasp of the object (gen-1-000: a lying cup left on the table,
    seen dirty). Unchanged, with 0, when fewer than two rings would be left (then nothing
    says where on the line the contact was). Returns (points, rings left out)."""
    from scene.perception.shape import FreeSpace

    points = np.asarray(points, float)
    if ring <= 0 or len(points) % ring or len(points) < 2 * ring:
        return points, 0
    rings = points.reshape(-1, ring, 3)
    free = FreeSpace(frame.depth, frame.K, frame.X_WC).free(rings).all(axis=1)
    if not free.any() or int((~free).sum()) < 2:
        return points, 0
    return rings[~free].reshape(-1, 3), int(free.sum())


class DrakeEnvironment:
    """The Drake world + perception + tracking (docs/architecture.md, "Environments").

    `frame_png` is the annotated image of the latest frame (after the last step; at start,
    the first frame). `init_timing` holds the seconds spent building the world, rendering and
    perceiving the first frame. Extra keyword arguments: `perception_params`
    (scene.perception.params.PerceptionParams), `model_params`, `rewards` (planning.world),
    `aim_noise_mm`. `names` maps each tracked id to the simulator's name of that object
    (sessions/naming.py: for people, never for the robot's decisions).

    `scenario` may also be a `scene.world.DrakeWorld`: it is reset to `seed` and this episode
    runs in it (one world serves many episodes: the same bits as a world built afresh).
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
        if isinstance(scenario, DrakeWorld):
            if meshcat is not None and scenario.meshcat is not meshcat:
                raise EpisodeError("a reused Drake world keeps the Meshcat it was built with")
            self.sim, build_s = scenario, _timed(scenario.reset, seed)[1]
        else:
            self.sim, build_s = _timed(DrakeWorld, scenario, seed, meshcat=meshcat)
        self.scenario = self.sim.scenario
        self.tracker = Tracker(perception_params if perception_params is not None else PerceptionParams(),
                               name=self.scenario.name, model_params=model_params,
                               rewards=self.rewards, episode_steps=self.steps)
        frame, render_s = _timed(self.sim.render)
        report, perceive_s = _timed(self.tracker.observe, frame)
        self._clouds: dict = {}                 # track id -> its completed extent's points (last seen)
        self._axes: dict = {}                   # track id -> a lying cup's perceived axis (last seen), to close along
        self._centres: dict = {}                # track id -> a lying cup's completed centroid (last seen), to aim at
        self._plans: dict = {}                  # track id -> GraspPlan | Infeasible (this step)
        self._felt: dict = {}                   # track id -> [what the hand felt there (_record_felt)]
        self._felt_events: list = []            # felt obstacles forgotten in the last feasibility update
        _, feasibility_s = _timed(self._update_feasibility, frame, report)
        self.frame_png, draw_s = _timed(self._annotate, frame, report)
        self.init_timing = {"build_s": build_s, "render_s": render_s, "perceive_s": perceive_s,
                            "feasibility_s": feasibility_s, "draw_s": draw_s}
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

    def execute(self, action: Action, progress=None) -> StepResult:
        """Execute `action` (see the module docstring); `progress(scene.datatypes.MotionProgress)` is
        called while the arm moves (contract 2)."""
        if self.done:
            raise EpisodeError("the episode is over: no more steps")
        if action.kind != "FINISH":
            if action.target not in self._world.ids:
                raise EpisodeError(f"{action}: no tracked object {action.target!r}")
            reason = self._world.object(action.target).infeasible
            if reason is not None:
                return self._refuse(action, reason)
        truth_before = {o.name: o for o in self.sim.ground_truth()}
        # truth names the robot tracked as separate objects (not the target): touching one of
        # them is a miss of the pre-check (a metric; the robot never sees this)
        separate = {n for tid, n in self.track_truth(list(truth_before.values())).items()
                    if n is not None and tid != action.target}
        lifted: list = []

        def observe(frame):  # called by DrakeWorld while a LIFT holds the object up
            lifted.append(frame)

        if action.kind == "FINISH":
            outcome = self.sim.execute("FINISH")
        else:
            centroid = self._grasp_target(self._world.object(action.target), self._world)
            plan, obstacles = self._plans.get(action.target), None
            if self.aim_noise_m > 0:
                d = self._aim_rng.normal(size=3)
                centroid = centroid + d / np.linalg.norm(d) * self.aim_noise_m
                # the grasp is chosen for the erroneous point, against the same perceived obstacles
                plan, obstacles = None, {k: v for k, v in self._clouds.items() if k != action.target}
            outcome = self.sim.execute(action.kind, centroid, observe=observe if action.kind == "LIFT" else None,
                                       obstacles=obstacles, plan=plan, progress=progress)
            if outcome.infeasible:      # found infeasible only now (e.g. no carry IK): nothing moved
                return self._refuse(action, outcome.reason)
        frame, render_s = _timed(self.sim.render)
        hand = outcome.hand if action.kind != "FINISH" else None
        sensed = outcome.sensed if action.kind != "FINISH" and not outcome.ok else None
        before = None if action.kind == "FINISH" else self._felt_scene(action.target, self._world)
        step_report, perceive_s = _timed(self.tracker.after_action, action, frame,
                                         lifted[0] if lifted else None, hand,
                                         sensed["cause"] if sensed else None)
        if sensed and step_report.grasp is False:
            sensed = dict(sensed)
            sensed["rings_seen_free"] = self._record_felt(action.target, sensed, before, frame)
        after_report = step_report.reports[-1] if step_report.reports else None
        _, feasibility_s = _timed(self._update_feasibility, frame, after_report)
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

        events = list(step_report.events) + self._felt_events
        fault = self._fault(outcome, events)
        info = {
            "outcome": {"ok": bool(outcome.ok), "reason": outcome.reason, "held": bool(outcome.held),
                        "hand_target": outcome.target, "sim_s": float(outcome.sim_s),
                        "collided": list(outcome.collided),
                        "collided_tracked": [n for n in outcome.collided if n in separate],
                        "tracked_separately": sorted(separate),
                        "lifted_time": float(lifted[0].time) if lifted else None},  # simulated s
            "grasp": outcome.grasp,
            "hand": outcome.hand,
            "sensed": None if not sensed else {k: (np.round(v, 4).tolist() if k == "points" else v)
                                               for k, v in sensed.items()},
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
                       "render_s": render_s, "perceive_s": perceive_s, "draw_s": draw_s,
                       "feasibility_s": feasibility_s},
        }
        if outcome.left_table:
            info["left_table"] = outcome.left_table
        if fault:
            info["fault"] = fault
        return StepResult(self._padded(step_report.observation), reward, step_report.grasp,
                          self.done, info)

    def final_summary(self) -> dict:
        """Where the objects really are (ground truth, for the reward's record and people),
        each listed under the robot's id as the steps name it, the simulator's names in
        `names` (robot id -> name). A true object the robot never had an id for keeps its
        simulator's name and is listed in `never_tracked`."""
        from sessions.naming import robot_id

        truth = self.sim.ground_truth()
        names = dict(self.names)
        never = [o.name for o in truth if robot_id(o.name, names) is None]

        def ids(objects) -> list[str]:
            return [robot_id(o.name, names) or o.name for o in objects]

        return {
            "in_dishwasher": ids(o for o in truth if o.location == "dishwasher"),
            "dirty_on_table": ids(o for o in truth if o.dirty and o.location == "table"),
            "dirty_elsewhere": ids(o for o in truth if o.dirty and o.location not in ("table", "dishwasher")),
            "clean_in_dishwasher": ids(o for o in truth if not o.dirty and o.location == "dishwasher"),
            "dirty_total": sum(1 for o in truth if o.dirty),
            "total_reward": self.total_reward,
            "tracked": self.track_truth(truth),
            "names": names,
            "never_tracked": never,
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
        """The action's reward and the objects it put in the dishwasher (truth)."""
        washed = [o.name for o in after if action.kind == "WASH"
                  and o.location == "dishwasher" and before[o.name].location != "dishwasher"]
        return self.rewards.of_action(action.kind, [before[n].dirty for n in washed]), washed

    def _terminal(self, truth: list) -> float:
        return self.rewards.left(sum(1 for o in truth if o.dirty and o.location != "dishwasher"))

    @staticmethod
    def _fault(outcome, events: list[dict]) -> str | None:
        parts = []
        if not outcome.ok and not outcome.reason.startswith("grasp failed") and not getattr(outcome, "infeasible", False):
            parts.append(outcome.reason)
        lost = {e.get("id") for e in events if e.get("event") == "lost"}
        for e in events:
            if e.get("event") == "vanished" and e.get("id") in lost:
                continue                    # said once, by the "lost" event
            if e.get("event") in FAULT_EVENTS:
                extra = f" {e['distance_m'] * 100:.0f} cm" if "distance_m" in e else ""
                if e.get("detail"):
                    extra += f": {e['detail']}"
                if e.get("event") in ("vanished", "lost") and e.get("last_position"):
                    extra += f" (last seen at {e['last_position'][:2]})"
                parts.append(f"{e['id']} {e['event']}{extra}")
        for name, where in sorted((getattr(outcome, "left_table", None) or {}).items()):
            parts.append(f"{name} left the table: on the {where['location']} at {where['position']} (simulator)")
        return "; ".join(parts) if parts else None

    # ---- feasibility -----------------------------------------------------------------
    def _update_feasibility(self, frame, report) -> None:
        """The world model from the tracker, with each table object's grasp checked (module
        docstring): the plans are kept for execution, the infeasible reasons go into the model."""
        from dataclasses import replace as dc_replace

        from scene.grasping import Infeasible
        from scene.perception.shape import completed_extents

        if report is not None and report.perception.usable and report.lifted is None:
            clouds, axes, centres = completed_extents(frame, report.perception, report.ids)    # extents: shape.py
            self._clouds.update(clouds)
            for k in clouds:                    # seen again: its axis and centre are this frame's (or none)
                self._axes.pop(k, None)
                self._centres.pop(k, None)
            self._axes.update(axes)
            self._centres.update(centres)
        world = self.tracker.world_model()
        on_table = [o.id for o in world.objects if o.on_table]
        self._clouds = {k: v for k, v in self._clouds.items() if k in on_table}
        self._axes = {k: v for k, v in self._axes.items() if k in on_table}
        self._centres = {k: v for k, v in self._centres.items() if k in on_table}
        self._forget_felt(world)
        self._plans = {}
        objects = []
        for o in world.objects:
            if o.on_table:
                held = self._felt.get(o.id, [])
                if len(held) >= FELT_MAX_STOPS:
                    steps = ", ".join(str(f["step"]) for f in held)
                    plan = Infeasible(f"the hand was stopped short on {len(held)} approaches (steps {steps}) "
                                      "by something the camera does not show")
                else:
                    felt = {f["name"]: f["points"] for f in held}
                    plan = self.sim.plan_grasp(self._grasp_target(o, world), self._clouds, exclude=o.id, felt=felt,
                                               along=self._axes.get(o.id))
                self._plans[o.id] = plan
                if isinstance(plan, Infeasible):
                    o = dc_replace(o, infeasible=plan.reason)
            objects.append(o)
        self._world = world.with_objects(objects)

    def _grasp_target(self, o, world) -> np.ndarray:
        """Where a grasp of tracked object `o` of the world model `world` aims
        (scene.grasping.aim): its centroid, at its perceived kind's grasp height
        (`grasp_target`: a duck by its neck), or a partly hidden fitted cup's completed centroid
        (`self._centres`; lying: it has an axis, `self._axes`), by its occlusion ratio now
        (`planning.model.ratio_of`)."""
        from planning.model import ratio_of
        from scene.grasping import aim, grasp_target

        track = self.tracker.tracks.get(o.id)
        t = grasp_target(np.asarray(o.centroid, dtype=float), None if track is None else track.kind)
        centre = self._centres.get(o.id)
        if centre is None:
            return t
        planner = self.sim.grasp_planner
        return aim(t, centre, ratio_of(world, o.id), planner.camera_xy, planner.centroid_bias,
                   lying=o.id in self._axes)

    @staticmethod
    def _felt_scene(tid: str, world) -> dict | None:
        """Where the object `tid` and its tracked neighbours within FELT_NEAR_M are (id -> (x,
        y)), in the world model `world`: the scene what the hand feels at `tid` holds in."""
        objs = {o.id: np.asarray(o.centroid, float)[:2] for o in world.objects if o.on_table}
        if tid not in objs:
            return None
        return {k: p for k, p in objs.items() if np.linalg.norm(p - objs[tid]) < FELT_NEAR_M}

    def _record_felt(self, tid: str, sensed: dict, scene: dict | None, frame=None) -> int:
        """Keep what the hand felt at `tid` (module docstring) with the scene it was felt in:
        where `tid` is and where the neighbours are that could have been what was felt; less
        the stretch of it the camera `frame` (taken after the action) sees empty
        (`felt_not_seen_free`). Returns how many of its rings that left out."""
        if scene is None:
            return 0
        points = np.asarray(sensed["points"], float)
        seen_free = 0
        if frame is not None:
            points, seen_free = felt_not_seen_free(points, int(sensed.get("ring", 0)), frame)
        clouds = getattr(self, "_clouds", {})
        own = _felt_on_own(tid, points, clouds)
        causes = {k: p for k, p in scene.items() if k == tid or not own and (
            k not in clouds or _xy_gap(clouds[k], points) < FELT_CAUSE_M)}
        self._felt.setdefault(tid, []).append({"name": f"what the hand felt in step {self.step_count + 1}",
                                               "step": self.step_count + 1, "points": points, "own": own,
                                               "scene": causes, "near": sorted(scene)})
        return seen_free

    def _forget_felt(self, world) -> None:
        """Forget what the hand felt at an object whose scene changed, or move it with the
        object (module docstring)."""
        self._felt_events = []
        objs = {o.id: np.asarray(o.centroid, float)[:2] for o in world.objects if o.on_table}
        # what has no part above it that the camera may miss (straws): a lying cup, a toy
        bare = {o.id for o in world.objects if o.kind == "toy"} | set(self._axes)
        for tid in sorted(self._felt):
            keep = []
            for f in self._felt[tid]:
                why = self._felt_changed(tid, f, objs)
                shift = None if tid not in objs else objs[tid] - f["scene"][tid]
                if why is None and np.linalg.norm(shift) > FELT_MOVED_M:
                    if np.linalg.norm(shift) > FELT_CARRY_M:
                        why = "it moved"
                    elif tid in bare:    # what the hand felt was its own body, now seen elsewhere
                        why = "it moved (what was felt was its own body: a lying cup or a toy has no straws)"
                    else:            # pushed by the hand and moved: what was felt is its own (straws)
                        f = dict(f, points=f["points"] + [shift[0], shift[1], 0.0],
                                 scene=dict(f["scene"], **{tid: objs[tid]}))
                        self._felt_events.append({"event": "felt-moved", "id": tid, "step": self.step_count,
                                                  "detail": f"{f['name']}: moved with it "
                                                            f"{np.linalg.norm(shift) * 100:.0f} cm"})
                if why is None:
                    keep.append(f)
                else:
                    self._felt_events.append({"event": "felt-forgotten", "id": tid, "step": self.step_count,
                                              "detail": f"{f['name']}: {why}"})
            if keep:
                self._felt[tid] = keep
            else:
                del self._felt[tid]

    def _felt_changed(self, tid: str, felt: dict, objs: dict) -> str | None:
        """Why the scene what was felt at `tid` holds in has changed (a neighbour that could
        have been what was felt moved or left the table; an object appeared near it; the object
        itself left the table), or None."""
        scene = felt["scene"]
        for k, p in sorted(scene.items()):
            if k not in objs:
                return f"{k} left the table" if k != tid else "it left the table"
            if k != tid and np.linalg.norm(objs[k] - p) > FELT_MOVED_M:
                return f"{k} moved"
        if felt.get("own"):             # the object's own part: only the object itself matters
            return None
        new = {k for k, p in objs.items() if np.linalg.norm(p - scene[tid]) < FELT_NEAR_M} - set(felt["near"])
        return f"{min(new)} appeared near it" if new else None

    def _refuse(self, action: Action, reason: str) -> StepResult:
        """An action known infeasible: not executed (contract 3)."""
        self.step_count += 1
        self.done = self.step_count >= self.steps
        reward = self._terminal(self.sim.ground_truth()) if self.done else 0.0
        self.total_reward += reward
        self.tracker.step += 1
        self._world = self._world.with_objects(self._world.objects, step=min(self.tracker.step, self.steps))
        info = {"infeasible": reason, "events": [], "observed": [], "washed": [], "perception": [],
                "truth": [o.to_json() for o in self.sim.ground_truth()], "tracked": self.track_truth(),
                "names": dict(self.names),
                "frame_png": self.frame_png, "lifted_png": None,
                "timing": {"sim_wall_s": 0.0, "sim_s": 0.0, "render_s": 0.0, "perceive_s": 0.0, "draw_s": 0.0}}
        return StepResult(None, reward, None, self.done, info)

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
    (None if none), for the tracks on the table: for people reading reports, never the robot.
    Measured to the middle of the true object's body (`ObjectTruth.centre`: a lying cup's
    pose origin is its base, 4.7 cm from its middle)."""
    out = {}
    centres = [(o.name, o.centre()[:2]) for o in truth]
    for tid, t in tracker.tracks.items():
        if t.location != "table":
            continue
        best, bd = None, TRUTH_MATCH_M
        for name, c in centres:
            d = float(np.linalg.norm(c - np.asarray(t.position)[:2]))
            if d < bd:
                best, bd = name, d
        out[tid] = best
    return out


def _felt_on_own(tid: str, points, clouds: dict) -> bool:
    """Did the hand feel a part of the object `tid` itself (a cup's straws)? The front of the
    hand (the felt points' lowest ring) is over the object's own perceived extent (within
    FELT_OWN_M in the table plane) and nearer to it than to any other extent."""
    if tid not in clouds:
        return False
    p = np.asarray(points, float).reshape(-1, 3)
    front = p[p[:, 2] <= p[:, 2].min() + 0.01]
    d_own = _xy_gap(clouds[tid], front)
    return d_own <= FELT_OWN_M and all(d_own < _xy_gap(c, front) for k, c in clouds.items() if k != tid)


def _xy_gap(cloud, points) -> float:
    """The least distance in the table plane between the points of an extent and felt points."""
    a = np.asarray(cloud, float).reshape(-1, 3)[:, :2]
    b = np.asarray(points, float).reshape(-1, 3)[:, :2]
    if not len(a) or not len(b):
        return float("inf")
    return float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2).min()))
