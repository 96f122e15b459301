"""`dishbot calibrate`: trials in generated, randomised Drake scenes, then the fit.

The paper (section 4.2, "Estimating initial parameters") lifted cups on the table, occluded
and not, and estimated the grasp parameters from the success rates, and the observation
parameters from the observation success rates. Here every trial is one generated scene: a
target cup and 0-2 occluders (cups, toys) placed between it and the camera, nearer to or
farther from the line of sight, so that the target's occlusion ratio - measured by
perception in the rendered frame, exactly as the planner gets it in the world model -
sweeps from 0 to high values. Families (planning/experiments/calibration.py):

- `grasp`: LIFT of the target, as the episode does it (sessions.drake_env: the perceived
  centroid, the world's grasp and its outcome); label = `grasp_held` (the one place that
  decides what the hand held);
- `dirty`, `clean`: a dirty or clean target; label = what perception observed (the
  world model's observation of the target in its current occlusion setting).

A trial's scene and world are a pure function of (seed, family, trial): the same seed gives
the same trials on any executor, and a rerun with the same --out resumes. A trial whose
target perception did not find (merged, or hidden entirely) or whose grasp was known
infeasible before moving has no label and is counted as excluded, by reason.
"""

from __future__ import annotations

import json
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planning.experiments import calibration as cal
from planning.harness import ExecutorSpec, Progress, RunStore, run_into
from planning.harness.executors import check_reachable
from planning.seeds import split_seed
from sessions import perception_runs

GENERATOR = "v1"          # the scene generator's version (part of a trial's key)
TARGET = "target"
CAMERA_XY = (0.95, 0.0)   # the default camera's position over the table (scene/scenario.py CameraSpec)
TARGET_X = (0.42, 0.56)   # where the target stands (well inside the reach; occluders stand in front)
TARGET_Y = (-0.14, 0.14)
GAP = 0.006               # between footprints (the scenario check needs 0.004)
OCCLUDERS = (("cup", ""), ("toy", "block"), ("toy", "duck"), ("toy", "tower"))
OCCLUDER_P = (0.6, 0.15, 0.1, 0.15)
LEVELS = 10               # occlusion levels cycled over the trials: trial t aims at level t % 10
TRIES = 30                # scene draws until one passes the scenario check


def _seeds(seed: int, family: str, trial: int) -> tuple[int, int]:
    """(scene seed, world seed) of a trial."""
    fam = list(cal.FAMILIES).index(family)
    return split_seed(seed, fam, trial)


def _radius(kind: str, shape: str) -> float:
    from scene.scenario import CUP_RADIUS, TOY_RADIUS

    return CUP_RADIUS if kind == "cup" else TOY_RADIUS[shape]


def _draw(rng: np.random.Generator, family: str, trial: int) -> list[dict]:
    """One candidate scene: the target and its occluders (scenario object dicts)."""
    dirty = {"grasp": bool(rng.random() < 0.5), "dirty": True, "clean": False}[family]
    tx, ty = rng.uniform(*TARGET_X), rng.uniform(*TARGET_Y)
    objects = [{"name": TARGET, "kind": "cup", "x": round(float(tx), 4), "y": round(float(ty), 4),
                "dirty": dirty}]
    level = ((trial % LEVELS) + rng.random()) / LEVELS  # 0 = in plain view .. 1 = hemmed in
    # level < 0.1: no occluder; < 0.5: one, from beside the line of sight (edges just touching
    # in the image) to straight in front (r up to about 0.4); above: two side by side in front,
    # from apart to almost touching (r up to about 0.75)
    n = 0 if level < 0.1 else (1 if level < 0.5 else 2)
    to_cam = np.array(CAMERA_XY) - (tx, ty)
    u = to_cam / np.linalg.norm(to_cam)
    v = np.array([-u[1], u[0]])
    sides = {0: [], 1: [float(rng.choice([-1.0, 1.0]))], 2: [-1.0, 1.0]}[n]
    rt = _radius("cup", "")
    for j, side in enumerate(sides):
        kind, shape = OCCLUDERS[rng.choice(len(OCCLUDERS), p=OCCLUDER_P)]
        ro = _radius(kind, shape)
        ahead = rt + ro + GAP + rng.uniform(0.0, 0.04 if n == 1 else 0.02)
        if n == 1:
            lateral = (rt + ro) * (0.5 - level) / 0.4
        else:  # apart enough that the two do not touch: ro + GAP / 2 at least
            lateral = ro + GAP / 2 + 0.02 * (1.0 - level) / 0.5
        p = np.array([tx, ty]) + ahead * u + side * lateral * v
        obj = {"name": f"occluder{j + 1}", "kind": kind, "x": round(float(p[0]), 4), "y": round(float(p[1]), 4),
               "yaw_deg": round(float(rng.uniform(-180, 180)), 1)}
        if shape:
            obj["shape"] = shape
        objects.append(obj)
    return objects


def scene_yaml(seed: int, family: str, trial: int, noise: str) -> tuple[str, list[dict]]:
    """The trial's scenario as YAML text, and its objects. The first draw that passes the
    scenario check (workspace, reach, overlaps) is the scene; a pure function of the arguments."""
    import yaml

    from scene.scenario import ScenarioError, parse_scenario

    rng = np.random.default_rng(_seeds(seed, family, trial)[0])
    last = None
    for _ in range(TRIES):
        objects = _draw(rng, family, trial)
        doc = {"name": f"calibration-{family}-{trial}",
               "description": f"dishbot calibrate: {family} trial {trial} (seed {seed}, generator {GENERATOR})",
               "seed": 0, "objects": objects}
        doc["camera"] = {"noise": noise}          # the Kinect-like sensor model or exact images
        text = yaml.safe_dump(doc, sort_keys=False)
        try:
            parse_scenario(text, doc["name"])
            return text, objects
        except ScenarioError as exc:
            last = exc
    raise RuntimeError(f"no valid {family} scene for trial {trial} in {TRIES} draws (last: {last})")


def grasp_held(result, target: str = TARGET) -> bool:
    """The label of a grasp trial: did the hand hold the target after LIFT?

    The one place that decides it: what the hand sensed (`StepResult.info["hand"]["holding"]`,
    finger joint positions after closing, lifting and holding up: issue 11), and, for runs
    without the hand's report, the world's outcome (`info["outcome"]["held"]`). A grasp that
    picks up a neighbour (`outcome.hand_target`, the object the hand went for) is not a
    success for the target."""
    outcome = result.info.get("outcome") or {}
    hand = result.info.get("hand")
    held = hand["holding"] if isinstance(hand, dict) and "holding" in hand else outcome.get("held")
    return bool(held) and outcome.get("hand_target") in (None, target)


def run_trial(chunk: dict) -> list[dict]:
    """One trial -> one row (the pure task function; runs in a worker)."""
    from planning.harness.provenance import episode_code_sha

    key = chunk["key"]
    t0 = time.perf_counter()
    row = {**key, "trial_seed": "", "target_dirty": "", "n_occluders": "", "scene": "", "perceived": "0",
           "target_id": "", "ratio": "", "tot": "", "tou": "", "label": "", "excluded": "", "observed": "",
           "grasp_observed": "", "reason": "", "code": episode_code_sha(), "host": socket.gethostname()}
    try:
        row.update(_trial(key, chunk.get("perception_file")))
    except Exception as exc:  # noqa: BLE001 - an error is a row (retried on resume), never hidden
        row["excluded"] = f"error: {type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_s"] = f"{time.perf_counter() - t0:.3f}"
    return [row]


def _trial(key: dict, perception_file: dict | None = None) -> dict:
    from planning.actions import Action
    from planning.model import current_observation, ratio_of
    from scene.scenario import parse_scenario
    from sessions.drake_env import DrakeEnvironment

    family, trial, seed = key["family"], int(key["trial"]), int(key["seed"])
    text, objects = scene_yaml(seed, family, trial, key["noise"])
    _, world_seed = _seeds(seed, family, trial)
    out = {"trial_seed": str(world_seed), "target_dirty": str(int(objects[0]["dirty"])),
           "n_occluders": str(len(objects) - 1),
           "scene": json.dumps([{k: o[k] for k in ("name", "kind", "x", "y") if k in o}
                                | ({"shape": o["shape"]} if "shape" in o else {}) for o in objects],
                               separators=(",", ":"))}
    perception = None
    if perception_file:  # --perception: the trials perceive with its parameters
        from scene.perception.params_file import perception_params

        perception = perception_params(perception_file)
    env = DrakeEnvironment(parse_scenario(text, f"calibration-{family}-{trial}"), world_seed, steps=1,
                           perception_params=perception)
    world = env.world_model()
    tid = next((t for t, name in env.track_truth().items() if name == TARGET), None)
    if tid is None:
        return {**out, "excluded": "target not perceived"}
    obj = world.object(tid)
    setting = world.present_occluders(tid)
    out.update(perceived="1", target_id=tid, ratio=repr(float(ratio_of(world, tid))), tot=str(obj.perimeter),
               tou=str(sum(obj.occluders[a] for a in setting)))
    if family == "grasp":
        result = env.execute(Action("LIFT", tid))
        reason = (result.info.get("outcome") or {}).get("reason", "")
        out.update(reason=reason, grasp_observed="" if result.grasp is None else ("S" if result.grasp else "F"))
        if result.info.get("infeasible"):  # known before moving (issue 11): not a grasp attempt
            return {**out, "excluded": f"infeasible: {result.info['infeasible']}"}
        return {**out, "label": str(int(grasp_held(result)))}
    observed = current_observation(world, tid) or ""
    want = "dirty" if family == "dirty" else "clean"
    return {**out, "observed": observed, "label": str(int(observed == want)) if observed else "",
            "excluded": "" if observed else "target not observed"}


# ---- the command ----------------------------------------------------------------------------


@dataclass
class CalibrationSpec:
    out: Path
    trials: int = 200                      # per family
    families: list[str] = field(default_factory=lambda: list(cal.FAMILIES))
    seed: int = 0
    noise: str = "kinect"
    bootstrap: int = 1000
    executor: ExecutorSpec = ExecutorSpec()
    log_every: int = 10
    command: str | None = None
    perception_file: dict | None = None    # --perception: {"path", "sha256", "params"}; None: the defaults

    @property
    def key_columns(self) -> list[str]:
        """cal.KEY_COLUMNS, and `perception_sha` with a perception file (sessions/perception_runs.py)."""
        return perception_runs.key_columns(cal.KEY_COLUMNS, self.perception_file)


def chunks(spec: CalibrationSpec, done: set = frozenset()) -> list[dict]:
    """One chunk per trial not done yet; trials interleaved over the families (an
    interrupted calibration has about as many trials of each), grasp trials first in each
    round (they take longest)."""
    out = []
    for trial in range(spec.trials):
        for family in sorted(spec.families, key=lambda f: f != "grasp"):
            key = {"family": family, "trial": str(trial), "seed": str(spec.seed), "noise": spec.noise,
                   "generator": GENERATOR}
            if spec.perception_file:
                key[perception_runs.PERCEPTION_SHA] = perception_runs.perception_sha(spec.perception_file)
            if tuple(key[c] for c in spec.key_columns) not in done:
                out.append({"key": key, **({"perception_file": spec.perception_file} if spec.perception_file else {})})
    return out


def new_store(out: Path, key_columns: list[str] | None = None) -> RunStore:
    return RunStore(out, key_columns or cal.KEY_COLUMNS, cal.RESULT_COLUMNS, cal.TIMING_FIELDS,
                    retry=lambda r: r["excluded"].startswith("error"))


def run_spec(spec: CalibrationSpec, *, progress: bool = True) -> dict:
    """Run (or resume) the trials, fit, write the outputs; returns the results object."""
    import datetime
    import hashlib
    import platform

    t0 = time.perf_counter()
    check_reachable(spec.executor)
    perception_runs.check_store(spec.out, spec.perception_file)  # never mixes trials of other perception
    store = new_store(spec.out, spec.key_columns)
    todo = chunks(spec, store.done_keys())
    total = spec.trials * len(spec.families)
    bar = Progress(total, "calibrate", every=spec.log_every) if progress else None
    if bar:
        bar.skip(total - len(todo))
    try:
        ran = run_into(store, run_trial, todo, spec.executor, bar)
    finally:
        if bar:
            bar.close()
        store.close()
    store.finalize()
    keys = {tuple(c["key"][k] for k in spec.key_columns) for c in chunks(spec)}
    rows = [store.rows[k] for k in sorted(keys) if k in store.rows]
    wall = time.perf_counter() - t0
    settings = {"trials": spec.trials, "families": spec.families, "seed": spec.seed, "noise": spec.noise,
                "generator": GENERATOR, "bootstrap": spec.bootstrap, "executor": spec.executor.kind,
                "workers": spec.executor.workers}
    if spec.perception_file:
        settings["perception_file"] = spec.perception_file
    errors = [r for r in rows if r["excluded"].startswith("error")]
    provenance = {
        "command": spec.command, "seed": spec.seed, "noise": spec.noise, "generator": GENERATOR,
        "code": sorted({r["code"] for r in rows}),
        "runs_csv_sha256": hashlib.sha256(store.runs_path.read_bytes()).hexdigest(),
        "created": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": f"{platform.node()} ({platform.machine()}, {_cores()} cores)",
        "wall_s": round(wall, 1), "trials_run_now": ran,
        "sensor": describe_sensor(spec.noise),   # as a session's /meta.sensor (scene.sensor.describe)
    }
    if spec.perception_file:  # the parameters were measured through this perception
        provenance["perception_file"] = spec.perception_file
    obj = cal.write(rows, spec.out, spec.families, settings, provenance)
    obj.update(wall_s=wall, ran=ran, reused=len(keys) - ran,
               errors=[{k: r[k] for k in ("family", "trial", "excluded")} for r in errors])
    return obj


def _cores() -> int:
    import os

    return os.cpu_count() or 1


def describe_sensor(noise: str) -> dict:
    from scene.sensor import describe

    return describe(noise)


def format_result(obj: dict) -> str:
    lines = [Path(obj["files"]["report"]).read_text()]
    lines.append(f"{obj['ran']} trials run, {obj['reused']} reused; wall time {obj['wall_s']:.0f} s")
    lines.append("files: " + ", ".join([obj["files"]["params"], obj["files"]["report"], obj["files"]["runs"]]
                                       + obj["files"]["figures"]))
    if obj["errors"]:
        lines.append(f"{len(obj['errors'])} trials stopped with an error (rerun with the same --out to retry): "
                     + "; ".join(f"{e['family']} {e['trial']}: {e['excluded']}" for e in obj["errors"][:3]))
    return "\n".join(lines)
