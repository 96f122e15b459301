"""The paper's robot experiments (section 4.2) in the Drake world: "Simple" vs POMDP (T = 3),
on the experiment harness (planning/harness), analysed by planning/experiments/robot.py.

For each scene `robot-<i>`, run r and set of model parameters ("theta": the paper's or a
`--params` file), both methods run one 10-step episode in a fresh Drake world built with the
same seed (common random numbers: the seed draws the world's variations - object poses,
friction, the camera's noise - like re-placing the objects by hand between runs; the paper
"reconstructed a scene after each run"). Every episode is recorded as a session file
(`sessions/` in the output folder; keep them out of git). Seeds: run r (1-based) of scene i
gets the session seed `SeedSequence([seed, i, r - 1]).generate_state(1)[0] % 2**31`, so
`dishbot run robot-<i> --auto --seed <that seed> ...` replays the same episode (results.json
holds each run's command).

"Simple" is the heuristic without grasp history (the paper's "simple greedy approach");
`--simple heuristic-history` is accepted too. Tasks are independent: `--workers N` local
processes (spawned, each with its own Drake) or a Dask cluster (`--executor dask`; a
worker writes the session file under the same path on its own machine). The store
(`runs.csv`, `timings.csv`) makes a rerun with the same `--out` skip finished runs and retry
runs that stopped with an error. `--perception FILE` (perception parameters, e.g. the paper's
100-pixel dirt rule) adds the key column `perception_sha` (sessions/perception_runs.py): runs
perceived otherwise are never taken for these, and a folder of the defaults' runs is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

from planning.experiments import robot as analysis_mod
from planning.harness import ExecutorSpec, Progress, RunStore, execute
from planning.harness.executors import check_reachable, executor_from_args
from planning.safeio import write_atomic
from planning.seeds import session_seed
from planning.world import load_world, world_sha
from sessions import perception_runs

METHODS = ("simple", "pomdp")
KEY_COLUMNS = ["scene", "source", "scenario_sha", "theta", "params_sha", "method", "planner",
               "planner_params", "seed", "steps", "run"]
RESULT_COLUMNS = ["run_seed", "total_reward", "n_steps", "actions", "faults", "in_dishwasher",
                  "dirty_on_table", "dirty_elsewhere", "clean_in_dishwasher", "session", "error", "code"]
TIMING_FIELDS = ["wall_s", "plan_s_per_step", "timing", "host"]
PAPER_THETA = "paper"  # --params paper: the paper's values (the built-in defaults)


@dataclass(frozen=True)
class Theta:
    """A set of model parameters: a label for the tables and the --params record (None: the paper's)."""

    label: str
    params_file: dict | None = None

    @property
    def sha(self) -> str:
        return self.params_file["sha256"][:16] if self.params_file else ""


@dataclass
class RobotSpec:
    scenes: list[int]
    out: Path
    runs: int = 20
    seed: int = 0
    steps: int = 10
    simple: str = "heuristic"
    horizon: int = 3
    thetas: list[Theta] = field(default_factory=lambda: [Theta(PAPER_THETA)])
    executor: ExecutorSpec = ExecutorSpec()
    env: str = "drake"
    source: str = "robot-{scene}"   # scenario (drake) or world model (simulated)
    record: bool = True
    perception_file: dict | None = None   # --perception: {"path", "sha256", "params"}; None: the defaults

    @property
    def key_columns(self) -> list[str]:
        """KEY_COLUMNS, and `perception_sha` with a perception file (sessions/perception_runs.py)."""
        return perception_runs.key_columns(KEY_COLUMNS, self.perception_file)


def run_seed(seed: int, scene: int, run_index: int) -> int:
    """The session seed of run `run_index` (0-based) of a scene."""
    return session_seed(seed, scene, run_index)


def code_sha() -> str:
    from planning.harness.provenance import episode_code_sha

    return episode_code_sha()


def _source_sha(env: str, source: str) -> str:
    """The `scenario_sha` key: the scenario YAML's hash (drake), the world model's
    (`planning.world.world_sha`, simulated)."""
    if env == "drake":
        from sessions.drake_env import load_scenario_source

        data = load_scenario_source(source)[2]["yaml"]
        return hashlib.sha256(data.encode()).hexdigest()[:16]
    return world_sha(load_world(source))


def _planner_params(spec: RobotSpec, method: str) -> tuple[str, dict]:
    from sessions.setup import planner_params

    name = spec.simple if method == "simple" else "pomdp"
    return name, planner_params(name, spec.horizon if method == "pomdp" else None)


def make_chunks(spec: RobotSpec, done: set[tuple[str, ...]] = frozenset()) -> list[dict]:
    """One chunk per episode not done yet, run-major (an interrupted experiment has about as
    many runs of every scene, theta set and method)."""
    shas = {scene: _source_sha(spec.env, spec.source.format(scene=scene)) for scene in spec.scenes}
    planners = {m: _planner_params(spec, m) for m in METHODS}
    chunks = []
    for run in range(1, spec.runs + 1):
        for scene in spec.scenes:
            for theta in spec.thetas:
                for method in METHODS:
                    planner, params = planners[method]
                    key = {"scene": str(scene), "source": spec.source.format(scene=scene),
                           "scenario_sha": shas[scene], "theta": theta.label, "params_sha": theta.sha,
                           "method": method, "planner": planner,
                           "planner_params": json.dumps(params, sort_keys=True),
                           "seed": str(spec.seed), "steps": str(spec.steps), "run": str(run)}
                    if spec.perception_file:
                        key[perception_runs.PERCEPTION_SHA] = perception_runs.perception_sha(spec.perception_file)
                    if tuple(key[c] for c in spec.key_columns) in done:
                        continue
                    # the row (runs.csv, results.json) names the session relative to the
                    # experiment's folder, so the folder can be moved or committed as it is
                    # (with --perception, its sha too: another file's runs never overwrite these)
                    tag = f"_perception-{key[perception_runs.PERCEPTION_SHA]}" if spec.perception_file else ""
                    rel = f"sessions/robot-{scene}_{theta.label}_{method}_run{run}{tag}.mcap" if spec.record else None
                    chunks.append({"key": key, "env": spec.env, "params_file": theta.params_file,
                                   "perception_file": spec.perception_file,
                                   "session": str((spec.out / rel).resolve()) if rel else None,
                                   "session_rel": rel})
    return chunks


def run_task(chunk: dict) -> list[dict]:
    """One recorded episode -> one row (the pure task function; runs in a worker).

    An episode that stops with an error (a bug or a broken input, not a fault the episode
    recovers from) is a row with `error` set and no reward: the analysis leaves it out and
    says so, and a rerun retries it - an experiment of hours is not thrown away for one run,
    and no failed run is counted as a result."""
    import socket

    key = chunk["key"]
    t0 = time.perf_counter()
    seed = run_seed(int(key["seed"]), int(key["scene"]), int(key["run"]) - 1)
    row = {**key, "run_seed": str(seed), "total_reward": "", "n_steps": "0", "actions": "", "faults": "",
           "in_dishwasher": "", "dirty_on_table": "", "dirty_elsewhere": "", "clean_in_dishwasher": "",
           "session": chunk.get("session_rel") or "", "error": "", "code": code_sha(),
           "plan_s_per_step": "", "timing": "{}", "host": socket.gethostname()}
    try:
        row.update(_episode(chunk, seed))
    except Exception as exc:  # noqa: BLE001 - reported in the results, never hidden
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_s"] = f"{time.perf_counter() - t0:.3f}"
    return [row]


def _episode(chunk: dict, seed: int) -> dict:
    from sessions.setup import open_episode

    key = chunk["key"]
    session = chunk["session"]
    if session:
        Path(session).parent.mkdir(parents=True, exist_ok=True)
    # force: a session (or .partial) left at this task's path by an interrupted or failed run of
    # this same task is the experiment's own unfinished output, and the task is being redone
    episode = open_episode(env=chunk["env"], source=key["source"], planner=key["planner"],
                           params=json.loads(key["planner_params"]), seed=seed, steps=int(key["steps"]),
                           record=session, force=True, params_file=chunk["params_file"],
                           perception_file=chunk.get("perception_file"),
                           command=f"dishbot experiment robot (scene {key['scene']}, run {key['run']}, "
                                   f"{key['theta']})")
    with episode:
        episode.run_auto()
    final = episode.final_summary()
    plan = [r.timing.get("plan_s", 0.0) + r.timing.get("update_s", 0.0) for r in episode.records]
    return {
        "total_reward": repr(float(episode.total_reward)), "n_steps": str(len(episode.records)),
        "actions": " ".join(str(r.action) for r in episode.records),
        "faults": " | ".join(r.fault for r in episode.records if r.fault),
        **{k: " ".join(final.get(k, [])) for k in ("in_dishwasher", "dirty_on_table", "dirty_elsewhere",
                                                    "clean_in_dishwasher")},
        "plan_s_per_step": " ".join(f"{x:.6f}" for x in plan),
        "timing": json.dumps({**{k: round(v, 4) for k, v in episode.timing_totals().items()},
                              **{f"init_{k}": round(v, 4) for k, v in
                                 (getattr(episode.env, "init_timing", {}) or {}).items()}}, sort_keys=True),
    }


def rerun_command(row: dict, params_path: str | None, perception_path: str | None = None) -> str:
    """The `dishbot run` command that replays one run's episode (same seed, same world)."""
    params = json.loads(row["planner_params"])
    argv = ["dishbot", "run", row["source"], "--auto", "--planner", row["planner"], "--seed", row["run_seed"],
            "--steps", row["steps"]]
    for k in ("horizon", "width"):
        if k in params:
            argv += [f"--{k}", str(params[k])]
    if params_path:
        argv += ["--params", params_path]
    if perception_path:
        argv += ["--perception", perception_path]
    return " ".join(shlex.quote(a) for a in argv)


def run_spec(spec: RobotSpec, *, log=lambda s: None, lines: bool = True) -> dict:
    """Run (or resume) the experiment; write runs.csv, timings.csv, results.json, table.md,
    boxplot.png and progress.log in spec.out; return the results object."""
    from planning.errors import UsageError

    t0 = time.perf_counter()
    if spec.perception_file and spec.env != "drake":
        raise UsageError("--perception needs the Drake world: the simulated dynamics perceive no camera frames")
    check_reachable(spec.executor)
    perception_runs.check_store(spec.out, spec.perception_file)  # never mixes runs of other perception
    store = RunStore(spec.out, spec.key_columns, RESULT_COLUMNS, TIMING_FIELDS, retry=lambda r: bool(r["error"]))
    all_keys = {tuple(c["key"][k] for k in spec.key_columns) for c in make_chunks(spec)}
    chunks = make_chunks(spec, store.done_keys())
    bar = Progress(len(all_keys), "robot experiment", every=1 if lines else None)
    bar.skip(len(all_keys) - len(chunks))
    ran = 0
    with open(spec.out / "progress.log", "a", encoding="utf-8") as plog:
        try:
            for rows in execute(run_task, chunks, spec.executor):
                store.append(rows)
                ran += len(rows)
                r = rows[0]
                outcome = f"ERROR {r['error']}" if r["error"] else f"reward {float(r['total_reward']):+.1f}"
                note = (f"scene {r['scene']} run {r['run']} {r['theta']} {r['method']}: {outcome} "
                        f"({r['n_steps']} steps, {float(r['wall_s']):.0f} s)")
                plog.write(f"[{bar.done + 1}/{bar.total}] {note}\n")
                plog.flush()
                bar.advance(1, note)
        finally:
            bar.close()
            store.close()
    store.finalize()
    return write_results(spec, store, all_keys, ran=ran, wall_s=time.perf_counter() - t0)


def write_results(spec: RobotSpec, store: RunStore, keys: set, *, ran: int, wall_s: float) -> dict:
    rows = [store.rows[k] for k in sorted(keys) if k in store.rows]
    timings = [store.timings[k] for k in sorted(keys) if k in store.timings]
    thetas = [t.label for t in spec.thetas]
    a = analysis_mod.analyse(rows, spec.scenes, thetas, spec.seed, timings)
    settings = {"scenes": spec.scenes, "runs": spec.runs, "seed": spec.seed, "steps": spec.steps,
                "simple": spec.simple, "horizon": spec.horizon, "env": spec.env,
                "executor": spec.executor.kind, "workers": spec.executor.workers,
                "thetas": [{"label": t.label, "params_file": t.params_file} for t in spec.thetas]}
    if spec.perception_file:
        settings["perception_file"] = spec.perception_file
    paths = {t.label: (t.params_file or {}).get("path") for t in spec.thetas}
    perception_path = (spec.perception_file or {}).get("path")
    runs = [{**r, "rerun": rerun_command(r, paths.get(r["theta"]), perception_path)} for r in rows]
    md = analysis_mod.markdown(a, settings)
    write_atomic(spec.out / "table.md", md, what="the table")
    mw = a["thetas"][thetas[0]]["overall"]["mann_whitney"]
    analysis_mod.box_plot(rows, spec.scenes, thetas, spec.out / "boxplot.png",
                          f"Robot experiment in simulation: {spec.runs} runs per scene and method "
                          f"(p = {mw['p_value']:.3g} with {thetas[0]})")
    summary = {
        "experiment": "robot", "settings": settings, **a, "runs": runs, "wall_s": wall_s,
        "tasks": len(keys), "ran": ran, "reused": len(keys) - ran,
        "code": sorted({r["code"] for r in rows}),
        # relative to this file's folder (no absolute path of the machine that ran it)
        "files": {n: f for n, f in (("results", "results.json"), ("table", "table.md"),
                                    ("boxplot", "boxplot.png"), ("runs", "runs.csv"),
                                    ("timings", "timings.csv"), ("progress", "progress.log"))}
                 | {"sessions": "sessions"},
    }
    from sessions.records import to_jsonable

    summary = to_jsonable(summary, "results")  # NaN (no runs) becomes null: strict JSON
    write_atomic(spec.out / "results.json", json.dumps(summary, indent=2, sort_keys=True) + "\n", what="the results")
    return summary


def parse_thetas(values: list[str] | None) -> list[Theta]:
    """--params (repeatable): `paper` (the built-in defaults) or a params file; labels are the
    file names without .json (for a `params.json`, its folder's name), made unique."""
    from planning.errors import UsageError
    from planning.world import read_params

    if not values:
        return [Theta(PAPER_THETA)]
    out, labels = [], set()
    for v in values:
        if v == PAPER_THETA and not os.path.exists(v):
            theta = Theta(PAPER_THETA)
        else:
            record = read_params(v)[1]
            label = Path(v).stem if Path(v).suffix == ".json" else Path(v).name
            if label == "params" and Path(v).resolve().parent.name:  # calibrate's params.json: its folder
                label = Path(v).resolve().parent.name
            if label == PAPER_THETA or label in labels:
                label = f"{Path(v).parent.name or '.'}/{label}"
            theta = Theta(label, record)
        if theta.label in labels:
            raise UsageError(f"--params: {v!r} given twice")
        labels.add(theta.label)
        out.append(theta)
    return out


def spec_from_args(args) -> RobotSpec:
    from planning.harness.spec import require_min

    scenes = parse_scenes(args.scenes)
    require_min(args, runs=1, steps=1, horizon=1, seed=0)
    executor = executor_from_args(args.executor, args.workers, args.scheduler, default_workers=default_workers())
    thetas = parse_thetas(args.params)
    perception_file = None
    if getattr(args, "perception", None) is not None:  # a bad file: one line, before any run
        from scene.perception.params_file import read_perception_params

        perception_file = read_perception_params(args.perception)[1]
    from scene.scenario import load_scenario

    for scene in scenes:
        load_scenario(f"robot-{scene}")  # a missing scene fails now, not after an hour
    return RobotSpec(scenes=scenes, out=Path(args.out), runs=args.runs, seed=args.seed, steps=args.steps,
                     simple=args.simple, horizon=args.horizon, thetas=thetas, executor=executor,
                     perception_file=perception_file)


def run_experiment(args) -> dict:
    """`dishbot experiment robot`."""
    spec = spec_from_args(args)
    # where it ran, for the caller (results.json itself names its files relative to its folder)
    return {**run_spec(spec, lines=not args.json), "out": str(spec.out)}


def format_result(summary: dict) -> str:
    out = Path(summary.get("out", "."))
    md = (out / summary["files"]["table"]).read_text()
    return (md + "\n" + "\n".join(f"{k}: {out / v}" for k, v in summary["files"].items())
            + f"\n{summary['ran']} runs done, {summary['reused']} reused; wall time {summary['wall_s']:.0f} s")


def parse_scenes(text: str) -> list[int]:
    from planning.errors import UsageError

    try:
        scenes = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"--scenes: expected comma-separated scene numbers like 1,2,3,4, got {text!r}") from None
    if not scenes or any(s < 1 for s in scenes) or len(set(scenes)) != len(scenes):
        raise UsageError(f"--scenes: expected distinct scene numbers 1 or more, got {text!r}")
    return scenes


def default_workers() -> int:
    return max(1, min(2, (os.cpu_count() or 1)))
