"""The paper's simulated-dynamics experiments (section 4.1), on the experiment harness
(planning/harness: local processes or a Dask cluster, the resumable run store). The spec
(methods, columns, configurations, tasks) is simulated_spec.py; this module runs it.

An experiment is a set of independent tasks, one per simulated run:
(configuration, reward scenario, method, planner parameters, run index). A task's result
is a pure function of its key: the truth and the hidden grasp counts of run r come from
`run_seeds(seed, r)`, so run r of every method and every configuration faces the same
random truth (common random numbers across methods), and the result does not depend on
the executor, the number of workers or the order in which tasks finish.

Studies (all optional except the first):

- main: every configuration x method; the heuristics once, `pomdp` and `pomcp` once per
  horizon; `runs` runs each (the paper: 100).
- reward scenarios (`reward_scenarios=True`): the clean-WASH reward in {-5, -10} x the
  LIFT/failed-grasp reward in {-0.25, -0.5, -1.0}, for the plain heuristic and the POMDP
  with horizon 3 (the paper's figure), on every configuration; summarised per scenario
  over all configurations. A scenario replaces `WorldModel.rewards` for the simulated
  environment and the planner alike.
- history study (`history_study=True`): `history_runs` (2000) runs of the two
  heuristics on the configuration whose dirty cups are in front (`history_config`,
  sim-3).

Tasks shared by studies (the default-reward runs, the first runs of the history study)
are the same key and run once.

Outputs in the output directory:

- `runs.csv`: one row per run, appended (and flushed) as tasks finish, rewritten sorted
  canonically at the end. It holds only deterministic columns, so the same seed gives a
  byte-identical file whatever the executor; planning times go to `timings.csv` (same
  key columns). Rerunning with the same output directory skips every task whose key is
  already in `runs.csv` (resume); the key includes the seed, the steps, the planner
  parameters and a hash of the world model with its rewards (`world_sha`), so a changed
  world file or parameter runs again instead of reusing stale rows.
- `results.md`, `results.json`: mean total reward with its bootstrap 95% interval
  (`planning.stats.bootstrap_ci`, seeded with the experiment's seed).
- `configs.png`, `reward-scenarios.png`, `history-study.png`: the paper's figures.
- `calibration.json`: the POMCP budget (below).

POMCP at an equal planning-time budget, deterministically: a time budget would make the
number of simulations, and so the results, depend on the machine's load. Instead, for
each horizon T, the POMDP planner's median planning time per step at T is measured (from
the experiment's own `pomdp` runs at T, or, without them, from one calibration episode
on the first configuration), POMCP is run once with that time budget on the first
configuration, and the median number of simulations it managed per step becomes its
fixed `simulations` budget. The count is stored in `calibration.json` and in the
`simulations` column of `runs.csv`; reruns and resumes reuse it, so POMCP's results
are deterministic for the seed. The measurement itself is machine-dependent (a fresh
output directory on another machine may calibrate a different count); pass
`pomcp_simulations` to fix it by hand.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from planning.experiments import pomcp_budget, simulated_report as report
from planning.experiments.simulated_spec import (
    HISTORY_METHODS, KEY_COLUMNS, METHODS, RESULT_COLUMNS, SCENARIO_HORIZON, SCENARIO_LIFT, SCENARIO_METHODS,
    SCENARIO_WASH_CLEAN, TIMING_FIELDS, Config, ExperimentSpec, Group, Task, _label_of, check_methods_available,
    load_config, parse_configs, parse_int_list, parse_methods, scenario_label, with_params, with_scenario,
)
from planning.harness import Progress, RunStore, run_into
from planning.harness.executors import check_reachable, executor_from_args
from planning.harness.provenance import planning_code_sha
from planning.harness.spec import require_min
from planning.planner import make_planner
from planning.seeds import run_seeds
from planning.simulation import run_episode
from planning.world import WorldModel, world_sha


def _planner_fields(spec: ExperimentSpec, method: str, horizon: int | None, simulations: dict[int, int]):
    m = METHODS[method]
    return dict(horizon=horizon if m.horizons else None,
                width=spec.width if m.graph else None,
                particles=spec.particles if m.graph else None,
                simulations=_budget(simulations, method, horizon) if m.budget else None)


def _budget(simulations: dict, method: str, horizon: int) -> int:
    """The simulation count of a budgeted method: `simulations` is {method: {horizon: n}}
    (calibrated per method) or {horizon: n} (one count for all)."""
    per = simulations.get(method)
    return (per if isinstance(per, dict) else simulations)[horizon]


def build_groups(spec: ExperimentSpec, *, pomcp_simulations: dict[int, int] | None = None,
                 include_pomcp: bool = True) -> dict[str, list[Group]]:
    """The tasks of every requested study, by study name ('main', 'rewards', 'history').

    `pomcp_simulations` maps method -> horizon -> simulation budget, or horizon -> budget for
    all (needed when methods with a
    calibrated budget, POMCP, are included; `include_pomcp=False` leaves them out)."""
    sims = pomcp_simulations or {}
    studies: dict[str, list[Group]] = {}

    def variants(methods, horizons):
        for m in methods:
            if METHODS[m].budget and not include_pomcp:
                continue
            for h in (horizons if METHODS[m].horizons else [None]):
                yield m, h

    def group(config: Config, world: WorldModel, methods, horizons, runs) -> Group:
        g = Group(config.label, world)
        sha, scen = world_sha(world), scenario_label(world)
        for m, h in variants(methods, horizons):
            fields = _planner_fields(spec, m, h, sims)
            for r in range(runs):
                g.tasks.append(Task(config.label, sha, scen, m, seed=spec.seed, steps=spec.steps, run=r, **fields))
        return g

    studies["main"] = [group(c, c.world, spec.methods, spec.horizons, spec.runs) for c in spec.configs]
    if spec.reward_scenarios:
        methods = [m for m in SCENARIO_METHODS if m in spec.methods]
        studies["rewards"] = [
            group(c, with_scenario(c.world, wc, lift), methods, (SCENARIO_HORIZON,), spec.runs)
            for wc in SCENARIO_WASH_CLEAN for lift in SCENARIO_LIFT for c in spec.configs
        ]
    if spec.history_study:
        hc = spec.history_config
        studies["history"] = [group(hc, hc.world, HISTORY_METHODS, (), spec.history_runs)]
    return studies


# ---- the pure task function (runs in workers) -----------------------------------------------


def run_chunk(chunk: dict) -> list[dict]:
    """Run the tasks of one chunk: {'config', 'world': world JSON, 'tasks': [Task fields]}.

    Pure: the rows depend only on the chunk (timings aside). Returns one dict per task
    holding the RUN_COLUMNS and TIMING_COLUMNS values."""
    world = WorldModel.from_json(chunk["world"], source=chunk["config"])
    code = planning_code_sha()
    rows = []
    for fields in chunk["tasks"]:
        t = Task(**fields)
        m = METHODS[t.method]
        # workers=1: the experiment's parallelism is its processes (the results do not depend on it)
        planner = make_planner(m.planner, horizon=t.horizon, width=t.width, particles=t.particles,
                               simulations=t.simulations, workers=1, **dict(m.extra))
        env_seed, planner_seed = run_seeds(t.seed, t.run)
        t0 = time.perf_counter()
        res = run_episode(world, planner, env_seed, planner_seed, steps=t.steps)
        wall = time.perf_counter() - t0
        plan = np.asarray(res.plan_s, dtype=float)
        row = dict(zip(KEY_COLUMNS, t.key()))
        row.update(
            env_seed=str(env_seed), planner_seed=str(planner_seed),
            total_reward=repr(float(res.total_reward)), n_steps=str(len(res.steps)),
            actions=" ".join(s["action"] for s in res.steps),
            in_dishwasher=" ".join(res.final["in_dishwasher"]),
            dirty_on_table=" ".join(res.final["dirty_on_table"]),
            clean_in_dishwasher=" ".join(res.final["clean_in_dishwasher"]), code=code,
            wall_s=f"{wall:.6f}", plan_s_total=f"{plan.sum():.6f}",
            plan_s_median=f"{float(np.median(plan)) if plan.size else 0.0:.6f}",
            plan_s_max=f"{plan.max() if plan.size else 0.0:.6f}",
            plan_s_steps=" ".join(f"{x:.6f}" for x in plan),
        )
        rows.append(row)
    return rows


def make_chunks(groups: Iterable[Group], skip: set[tuple[str, ...]]) -> list[dict]:
    """Chunks of not-yet-done tasks; each method's `chunk` runs per chunk (heuristics 50,
    planners 1); the most expensive first so that the pool finishes evenly."""
    chunks, seen = [], set(skip)
    for g in groups:
        wj = g.world.to_json()
        by_variant: dict[tuple, list[Task]] = {}
        for t in g.tasks:
            if t.key() in seen:
                continue
            seen.add(t.key())
            by_variant.setdefault((t.method, t.horizon), []).append(t)
        for (method, horizon), tasks in by_variant.items():
            size = METHODS[method].chunk
            cost = 0 if size > 1 else (horizon or 1)
            for i in range(0, len(tasks), size):
                chunks.append({"config": g.config, "world": wj, "cost": cost,
                               "tasks": [asdict(t) for t in tasks[i:i + size]]})
    chunks.sort(key=lambda c: -c["cost"])  # stable: equal costs keep the task order
    return chunks


def new_store(out: Path) -> RunStore:
    return RunStore(out, KEY_COLUMNS, RESULT_COLUMNS, TIMING_FIELDS)


# ---- the experiment ------------------------------------------------------------------------


def run_experiment(args) -> dict:
    """`dishbot experiment simulated`: validate the command line, run, return the JSON object."""
    import sys

    spec = spec_from_args(args)

    def log(msg: str) -> None:
        if not getattr(args, "json", False):
            print(msg, file=sys.stderr)

    return run_spec(spec, progress=True, lines=not getattr(args, "json", False), log=log)


def format_result(result: dict) -> str:
    md = Path(result["out"]) / "results.md"
    text = md.read_text() if md.exists() else ""
    return (text + f"\n{result['ran']} runs done, {result['reused']} reused from {result['out']}/runs.csv; "
            f"wall time {result['wall_s']:.1f} s\nfiles: " + ", ".join(result["files"]))


def run_spec(spec: ExperimentSpec, *, progress: bool = True, lines: bool = False,
             log: Callable[[str], None] = lambda s: None) -> dict:
    """Run (or resume) an experiment; returns the JSON object of `--json`. `progress`: a bar
    on a terminal; `lines`: also a progress line every 5 % when stderr is not one."""
    t0 = time.perf_counter()
    check_reachable(spec.executor)  # fail before any work
    store = new_store(spec.out)
    budgeted = [m for m in spec.methods if METHODS[m].budget]
    # phase 1: everything but POMCP (whose budget is calibrated to the POMDP's timings)
    phase1 = build_groups(spec, include_pomcp=False)
    chunks = make_chunks([g for gs in phase1.values() for g in gs], store.done_keys())
    n_pomcp = spec.runs * len(spec.configs) * len(spec.horizons) * len(budgeted)
    total = sum(len(c["tasks"]) for c in chunks) + n_pomcp
    bar = Progress(total, "experiment", every=max(1, total // 20) if lines else None) if progress else None
    ran = 0
    try:
        ran += run_into(store, run_chunk, chunks, spec.executor, bar)
        calibration = None
        if budgeted:
            calibration = {m: pomcp_budget.calibrate_pomcp(spec, store, log, m) for m in budgeted}
            studies = build_groups(spec, pomcp_simulations=calibration)
            pomcp_groups = [replace(g, tasks=[t for t in g.tasks if METHODS[t.method].budget])
                            for g in studies["main"]]
            chunks = make_chunks(pomcp_groups, store.done_keys())
            if bar:
                bar.skip(n_pomcp - sum(len(c["tasks"]) for c in chunks))
            ran += run_into(store, run_chunk, chunks, spec.executor, bar)
        else:
            studies = phase1
    finally:
        if bar:
            bar.close()
        store.close()
    store.finalize()
    obj = report.write(studies, store, spec, calibration, ran=ran, wall_s=time.perf_counter() - t0, log=log)
    return obj


def spec_from_args(args) -> ExperimentSpec:
    """Validate the command line (UsageError / InputError, exit status 2) into a spec."""
    require_min(args, runs=1, steps=1, width=1, particles=1, history_runs=1, pomcp_simulations=1, seed=0)
    methods = parse_methods(args.methods)
    horizons = parse_int_list("--horizons", args.horizons, 1)
    executor = executor_from_args(args.executor, args.workers, args.scheduler,
                                  default_workers=os.cpu_count() or 1)
    check_methods_available(methods)
    params, params_file = None, None
    if getattr(args, "params", None):
        from planning.world import read_params

        params, params_file = read_params(args.params)
    configs = [with_params(c, params) for c in parse_configs(args.configs)]
    history_config = None
    if args.history_study:
        hc = str(args.history_config)
        history_config = next((c for c in configs if c.label == _label_of(hc) or c.label == f"sim-{hc}"), None)
        history_config = history_config or with_params(load_config(hc), params)
    return ExperimentSpec(
        configs=configs, out=Path(args.out), runs=args.runs, horizons=horizons, width=args.width,
        particles=args.particles, methods=methods, reward_scenarios=args.reward_scenarios,
        history_study=args.history_study, history_config=history_config, history_runs=args.history_runs,
        seed=args.seed, steps=args.steps, executor=executor, pomcp_simulations=args.pomcp_simulations,
        params_file=params_file,
    )


# ---- reproducing stored rows ------------------------------------------------------------


def _scenario_world(config: Config, scenario: str) -> WorldModel:
    """The configuration's world in a reward scenario given by its label (`scenario_label`)."""
    world = config.world
    if scenario == scenario_label(world):
        return world
    values = dict(part.split("=") for part in scenario.split())
    return with_scenario(world, float(values["wash_clean"]), float(values["lift"]))


def rerun_rows(rows: list[dict], check_world_sha: bool = False) -> list[dict]:
    """Run the tasks of stored `runs.csv` rows again (in this process) and return the rows
    whose deterministic result columns (all but `code`) differ, each as
    {"key", "column", "stored", "now"}. With `check_world_sha`, a row whose configuration's
    world no longer hashes to its `world_sha` (the world-model file or its JSON form changed,
    so the row would not be reused on resume) is reported too, with column `world_sha`."""
    out = []
    for row in rows:
        key = tuple(row[c] for c in KEY_COLUMNS)
        world = _scenario_world(load_config(row["config"].removeprefix("sim-")
                                            if row["config"].startswith("sim-") else row["config"]),
                                row["scenario"])
        if check_world_sha and world_sha(world) != row["world_sha"]:
            out.append({"key": key, "column": "world_sha", "stored": row["world_sha"], "now": world_sha(world)})
        fields = {c: row[c] for c in KEY_COLUMNS}
        task = {k: (None if fields[k] == "" else int(fields[k])) if k in ("horizon", "width", "particles",
                                                                              "simulations", "seed", "steps", "run")
                else fields[k] for k in KEY_COLUMNS}
        now = run_chunk({"config": row["config"], "world": world.to_json(), "tasks": [task]})[0]
        for c in RESULT_COLUMNS:
            if c != "code" and now[c] != row[c]:
                out.append({"key": key, "column": c, "stored": row[c], "now": now[c]})
    return out
