"""The corpus of beliefs the robot met: decisions recorded from Drake episodes.

`dishbot bench beliefs --record` runs headless Drake episodes of built-in scenes
(both theta sets, the `pomdp` and `heuristic` planners, several seeds) on the experiment
harness (resumable: a run store in `--out`), and writes every belief a planner decided on -
the world model before each step, exactly as the robot perceived it - with where it came from
into one JSON file, `planning/corpora/drake-beliefs.json` by default. `planning/belief_bench.py`
(no Drake) evaluates planners on that file against the exact solver.

`--record --generated N [--seed S]` records from the first N generated scenes instead
(scene/generate.py, generator seed S; `dishbot scenes generate --count N --seed S --out
generated-scenes` writes the files the recorded commands run), with the same planners and theta
sets and one episode each unless `--runs` says more; written to
`planning/corpora/generated-beliefs.json` by default. These are the beliefs of cluttered tables
the built-ins do not have: 2-16 objects, toys, lying cups, mugs, straws, low cameras.

Seeds: episode r (0-based) of scene s (its index in SCENES) with theta set t and planner p gets
the run seed `SeedSequence([seed, s, t, p, r]).generate_state(1)[0] % 2**31`, so every session
is `dishbot run SCENE --auto --planner P --seed SEED [--params FILE]` (the corpus records the
command).
"""

from __future__ import annotations

import json
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

from planning.harness import ExecutorSpec, Progress, RunStore, execute
from planning.seeds import session_seed

# The built-in scenes of the corpus: the paper's four robot scenes, the straws cup, the 10-object
# clutter and five others with 4-8 objects (occlusion in rows, a boxed-in cup, corners, the
# section 4.1 captures).
SCENES = ("robot-1", "robot-2", "robot-3", "robot-4", "straws", "clutter-10", "boxed-in", "corner-cups",
          "sim-1", "sim-4", "sim-7")
PLANNERS = ("pomdp", "heuristic")
CALIBRATED = "docs/calibration/params.json"
THETAS = ("paper", "calibrated")
KEY_COLUMNS = ["scene", "theta", "planner", "seed", "run"]
RESULT_COLUMNS = ["run_seed", "total_reward", "decisions", "error", "code"]
TIMING_FIELDS = ["wall_s"]
CORPUS_FORMAT = "dishbot-belief-corpus"


@dataclass
class CorpusSpec:
    out: Path                       # the run store's folder
    corpus: Path                    # the corpus file written at the end
    scenes: tuple[str, ...] = SCENES
    planners: tuple[str, ...] = PLANNERS
    thetas: tuple[str, ...] = THETAS
    runs: int = 2
    seed: int = 0
    steps: int = 10
    horizon: int = 3
    params_path: str = CALIBRATED
    executor: ExecutorSpec = field(default_factory=ExecutorSpec)
    generated: dict | None = None   # {"count", "seed"}: the scenes are generated (`scenes` their files)
    texts: dict = field(default_factory=dict)   # generated scene file -> its YAML text


def generated_spec(out: Path, corpus: Path, count: int, generator_seed: int, **kw) -> CorpusSpec:
    """The spec of a corpus recorded from the first `count` generated scenes of `generator_seed`
    (`kw`: the other CorpusSpec fields; its `seed`, the episodes' seed stream, is the same number
    on the command line)."""
    from scene.generate import generate_one
    from scene.perception.bench import generated_file

    scenes = [generate_one(generator_seed, k) for k in range(count)]
    files = tuple(generated_file(g.name) for g in scenes)
    return CorpusSpec(out=out, corpus=corpus, scenes=files, generated={"count": count, "seed": generator_seed},
                      texts={f: g.text for f, g in zip(files, scenes)}, **kw)


def run_seed(seed: int, scene: int, theta: int, planner: int, run: int) -> int:
    return session_seed(seed, scene, theta, planner, run)


def make_chunks(spec: CorpusSpec, done=frozenset()) -> list[dict]:
    from planning.world import read_params

    params_file = read_params(spec.params_path)[1] if "calibrated" in spec.thetas else None
    chunks = []
    for run in range(spec.runs):
        for si, scene in enumerate(spec.scenes):
            for ti, theta in enumerate(spec.thetas):
                for pi, planner in enumerate(spec.planners):
                    key = {"scene": scene, "theta": theta, "planner": planner, "seed": str(spec.seed),
                           "run": str(run)}
                    if tuple(key[c] for c in KEY_COLUMNS) in done:
                        continue
                    chunks.append({"key": key, "run_seed": run_seed(spec.seed, SCENES.index(scene)
                                                                    if scene in SCENES else si,
                                                                    THETAS.index(theta), PLANNERS.index(planner), run),
                                   "steps": spec.steps, "horizon": spec.horizon,
                                   "params_file": params_file if theta == "calibrated" else None,
                                   "params_path": spec.params_path if theta == "calibrated" else None,
                                   "yaml": spec.texts.get(scene)})
    return chunks


def command(chunk: dict) -> str:
    key = chunk["key"]
    argv = ["dishbot", "run", key["scene"], "--auto", "--planner", key["planner"], "--seed",
            str(chunk["run_seed"]), "--steps", str(chunk["steps"]), "--horizon", str(chunk["horizon"])]
    if chunk["params_path"]:
        argv += ["--params", _repo_relative(chunk["params_path"])]
    return " ".join(shlex.quote(a) for a in argv)


def _repo_relative(path: str) -> str:
    from planning.harness.provenance import ROOT

    try:
        return Path(path).resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return path


def run_task(chunk: dict) -> list[dict]:
    """One Drake episode -> one row holding every decision's belief (world-model JSON)."""
    from planning.harness.provenance import episode_code_sha
    from sessions.setup import open_episode, planner_params

    key = chunk["key"]
    t0 = time.perf_counter()
    row = {**key, "run_seed": str(chunk["run_seed"]), "total_reward": "", "decisions": "[]", "error": "",
           "code": episode_code_sha()}
    try:
        params = planner_params(key["planner"], chunk["horizon"])
        source = {"name": key["scene"], "yaml": chunk["yaml"]} if chunk.get("yaml") else key["scene"]
        episode = open_episode(env="drake", source=source, planner=key["planner"], params=params,
                               seed=chunk["run_seed"], steps=chunk["steps"], params_file=chunk["params_file"])
        with episode:
            episode.run_auto()
        decisions = []
        for r in episode.records:
            decisions.append({"step": r.index, "world": r.world_before, "action": str(r.action),
                              "observation": None if r.observation is None else str(r.observation),
                              "reward": r.reward, "fault": r.fault or None})
        row["decisions"] = json.dumps(decisions, sort_keys=True)
        row["total_reward"] = repr(float(episode.total_reward))
    except Exception as exc:  # noqa: BLE001 - a failed episode is a row with its error, retried on rerun
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_s"] = f"{time.perf_counter() - t0:.3f}"
    return [row]


def record_from_args(args) -> dict:
    """`dishbot bench beliefs --record [--generated N] [--corpus FILE] [--out DIR] [--runs N] [--seed S]
    [--workers N]`."""
    from planning.belief_bench import CORPUS, GENERATED_CORPUS
    from planning.harness.provenance import ROOT
    from planning.safeio import check_output

    count = getattr(args, "generated", None)
    corpus = Path(args.corpus) if args.corpus else GENERATED_CORPUS if count else CORPUS
    check_output(str(corpus), option="--corpus", force=True)
    kw = dict(horizon=args.horizon or 3, params_path=str(ROOT / CALIBRATED),
              executor=ExecutorSpec("local", int(args.workers or 1)))
    if count:
        seed = int(args.seed or 0)
        spec = generated_spec(Path(args.out or "corpus-run-generated"), corpus, int(count), seed,
                              runs=args.runs or 1, seed=seed, **kw)
    else:
        spec = CorpusSpec(out=Path(args.out or "corpus-run"), corpus=corpus, runs=args.runs or 3,
                          seed=int(args.seed or 0), **kw)
    return record(spec)


def record(spec: CorpusSpec, *, log=print) -> dict:
    """Run (or resume) the corpus' episodes and write the corpus file."""
    store = RunStore(spec.out, KEY_COLUMNS, RESULT_COLUMNS, TIMING_FIELDS, retry=lambda r: bool(r["error"]))
    all_chunks = make_chunks(spec)
    chunks = make_chunks(spec, store.done_keys())
    bar = Progress(len(all_chunks), "belief corpus", every=1)
    bar.skip(len(all_chunks) - len(chunks))
    try:
        for rows in execute(run_task, chunks, spec.executor):
            store.append(rows)
            r = rows[0]
            note = (f"{r['scene']} {r['theta']} {r['planner']} run {r['run']}: "
                    + (f"ERROR {r['error']}" if r["error"] else
                       f"{len(json.loads(r['decisions']))} decisions, reward {float(r['total_reward']):+.1f}"))
            bar.advance(1, note)
    finally:
        bar.close()
        store.close()
    store.finalize()
    return write_corpus(spec, store, all_chunks)


def write_corpus(spec: CorpusSpec, store: RunStore, chunks: list[dict]) -> dict:
    from planning.safeio import dumps_json, write_atomic
    from scene.perception.bench import generated_command

    beliefs, errors = [], []
    for chunk in chunks:
        k = tuple(chunk["key"][c] for c in KEY_COLUMNS)
        row = store.rows.get(k)
        if row is None:
            continue
        if row["error"]:
            errors.append({**chunk["key"], "error": row["error"]})
            continue
        for d in json.loads(row["decisions"]):
            beliefs.append({"id": f"{row['scene']}/{row['theta']}/{row['planner']}/r{row['run']}/s{d['step']}",
                            "scene": row["scene"], "theta": row["theta"], "planner": row["planner"],
                            "run": int(row["run"]), "run_seed": int(row["run_seed"]), "step": d["step"],
                            "command": command(chunk), "code": row["code"],
                            "recorded_action": d["action"], "recorded_observation": d["observation"],
                            "world": d["world"]})
    corpus = {"format": CORPUS_FORMAT, "version": 1,
              "settings": {"scenes": list(spec.scenes), "planners": list(spec.planners),
                           "thetas": list(spec.thetas), "runs": spec.runs, "seed": spec.seed,
                           "steps": spec.steps, "horizon": spec.horizon, "params": _repo_relative(spec.params_path),
                           "command": "dishbot bench beliefs --record"
                                      + (f" --generated {spec.generated['count']}" if spec.generated else "")
                                      + (f" --runs {spec.runs}" if spec.runs != (1 if spec.generated else 3) else "")
                                      + (f" --seed {spec.seed}" if spec.seed else ""),
                           **({"generated": {**spec.generated, "command": generated_command(
                               spec.generated["count"], spec.generated["seed"])}} if spec.generated else {})},
              "errors": errors, "beliefs": beliefs}
    write_atomic(spec.corpus, dumps_json(corpus, indent=None) + "\n")
    return {"corpus": str(spec.corpus), "beliefs": len(beliefs), "episodes": len(store.rows), "errors": errors}
