"""The paper's simulated-dynamics experiments (section 4.1), on one machine or a Dask cluster.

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

import csv
import functools
import hashlib
import io
import json
import os
import re
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from planning.errors import InputError, UsageError
from planning.planner import REGISTRY, make_planner
from planning.simulation import Progress, run_episode, run_seeds
from planning.stats import bootstrap_ci
from planning.world import WORLDS_DIR, WorldModel, load_world

METHODS = ("heuristic", "heuristic-history", "pomdp", "pomcp")
HEURISTICS = ("heuristic", "heuristic-history")
N_CONFIGS = 10  # sim-1 .. sim-10, captured from the Drake camera by perception
SCENARIO_WASH_CLEAN = (-5.0, -10.0)
SCENARIO_LIFT = (-0.25, -0.5, -1.0)
SCENARIO_HORIZON = 3  # the paper's reward-scenario figure: heuristic vs POMDP T=3
SCENARIO_METHODS = ("heuristic", "pomdp")
HISTORY_METHODS = HEURISTICS
HEURISTIC_CHUNK = 50  # heuristic runs take milliseconds: send them to workers in chunks

KEY_COLUMNS = ["config", "world_sha", "scenario", "method", "horizon", "width", "particles",
               "simulations", "seed", "steps", "run"]
RESULT_COLUMNS = ["env_seed", "planner_seed", "total_reward", "n_steps", "actions",
                  "in_dishwasher", "dirty_on_table", "clean_in_dishwasher", "code"]
RUN_COLUMNS = KEY_COLUMNS + RESULT_COLUMNS
TIMING_COLUMNS = KEY_COLUMNS + ["wall_s", "plan_s_total", "plan_s_median", "plan_s_max", "plan_s_steps"]


# ---- configuration -----------------------------------------------------------------------


@dataclass(frozen=True)
class Config:
    """One configuration: a label (the CSV's `config`) and its world model."""

    label: str
    world: WorldModel


@dataclass
class ExperimentSpec:
    """Everything an experiment needs; `from_args` builds it from the command line."""

    configs: list[Config]
    out: Path
    runs: int = 100
    horizons: tuple[int, ...] = (2, 3, 4, 5)
    width: int = 3
    particles: int | None = None  # None: the pomdp planner's default
    methods: tuple[str, ...] = METHODS
    reward_scenarios: bool = False
    history_study: bool = False
    history_config: Config | None = None
    history_runs: int = 2000
    seed: int = 0
    steps: int = 10
    executor: str = "local"
    scheduler: str | None = None
    workers: int = 1
    pomcp_simulations: int | None = None  # None: calibrate to the POMDP's planning time
    connect_timeout_s: float = 10.0


def sim_config_path(n: int) -> Path:
    return WORLDS_DIR / f"sim-{n}.json"


def _label_of(item: str) -> str:
    p = Path(item)
    return p.stem if p.suffix == ".json" else item


def load_config(item: str) -> Config:
    """`3` -> planning/worlds/sim-3.json; anything else is a world-model file or built-in name."""
    item = item.strip()
    if re.fullmatch(r"\d+", item):
        n = int(item)
        path = sim_config_path(n)
        if not path.exists():
            raise InputError(str(path), None,
                             f"no such file: configuration {n} (sim-{n}) has not been captured; the simulated "
                             f"experiments need the world models sim-1..sim-{N_CONFIGS} that perception captures "
                             f"from the Drake camera into {WORLDS_DIR}/ (`dishbot capture --all`)")
        return Config(f"sim-{n}", load_world(path))
    return Config(_label_of(item), load_world(item))


def parse_configs(text: str) -> list[Config]:
    """`all` (sim-1..sim-10) or a comma-separated list of numbers, files or built-in names."""
    text = (text or "").strip()
    if text == "all":
        missing = [str(sim_config_path(n)) for n in range(1, N_CONFIGS + 1) if not sim_config_path(n).exists()]
        if missing:
            raise InputError(missing[0], None,
                             f"no such file; --configs all needs the {N_CONFIGS} captured configurations "
                             f"sim-1..sim-{N_CONFIGS} in {WORLDS_DIR}/ and {len(missing)} are missing "
                             f"({', '.join(Path(m).stem for m in missing)}); capture them with `dishbot capture --all` "
                             f"or pass --configs with world-model files or built-in names")
        items = [str(n) for n in range(1, N_CONFIGS + 1)]
    else:
        items = [s.strip() for s in text.split(",")]
        if not items or any(not s for s in items):
            raise UsageError(f"--configs: expected 'all' or a comma-separated list, got {text!r}")
    configs = [load_config(s) for s in items]
    labels = [c.label for c in configs]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise UsageError(f"--configs: configuration {dup[0]!r} given twice")
    return configs


def parse_int_list(option: str, text: str, minimum: int) -> tuple[int, ...]:
    try:
        values = tuple(int(s) for s in str(text).split(","))
    except ValueError:
        raise UsageError(f"{option}: expected comma-separated whole numbers, got {text!r}") from None
    bad = [v for v in values if v < minimum]
    if bad:
        raise UsageError(f"{option}: {bad[0]} is below the minimum {minimum}")
    return tuple(dict.fromkeys(values))


def parse_methods(text: str) -> tuple[str, ...]:
    methods = tuple(dict.fromkeys(s.strip() for s in str(text).split(",")))
    for m in methods:
        if m not in METHODS:
            raise UsageError(f"--methods: unknown method {m!r} (choose from {', '.join(METHODS)})")
    return methods


def check_methods_available(methods: Iterable[str]) -> None:
    """A method whose planner module is missing is a clear error before any work starts."""
    import importlib.util

    for m in methods:
        module = REGISTRY[m][0]
        if importlib.util.find_spec(module) is None:
            raise UsageError(f"--methods: the {m!r} planner ({module}) is not available in this installation")


def check_scheduler_address(address: str | None) -> str:
    if not address:
        raise UsageError("--executor dask needs --scheduler ADDRESS (e.g. tcp://10.0.0.5:8786)")
    from distributed.comm.addressing import parse_address

    try:
        parse_address(address)
    except ValueError as exc:
        raise UsageError(f"--scheduler: invalid address {address!r}: {exc}") from None
    return address


# ---- scenarios and tasks -------------------------------------------------------------------


def scenario_label(world: WorldModel) -> str:
    r = world.rewards
    label = f"wash_clean={r.wash_clean:g} lift={r.lift:g}"
    if r.failed_grasp != r.lift:
        label += f" failed_grasp={r.failed_grasp:g}"
    return label


def with_scenario(world: WorldModel, wash_clean: float, lift: float) -> WorldModel:
    return replace(world, rewards=replace(world.rewards, wash_clean=wash_clean, lift=lift, failed_grasp=lift))


def world_sha(world: WorldModel) -> str:
    text = json.dumps(world.to_json(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Task:
    """One simulated run; every field is part of the CSV key."""

    config: str
    world_sha: str
    scenario: str
    method: str
    horizon: int | None
    width: int | None
    particles: int | None
    simulations: int | None
    seed: int
    steps: int
    run: int

    def key(self) -> tuple[str, ...]:
        return tuple(_cell(getattr(self, c)) for c in KEY_COLUMNS)

    @property
    def variant(self) -> str:
        """The method as the tables show it: `pomdp T=3`, `heuristic`, ..."""
        return self.method if self.horizon is None else f"{self.method} T={self.horizon}"


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


@dataclass
class Group:
    """Tasks that share a world model (one configuration in one reward scenario)."""

    config: str
    world: WorldModel
    tasks: list[Task] = field(default_factory=list)


def _planner_fields(spec: ExperimentSpec, method: str, horizon: int | None, simulations: dict[int, int]):
    if method in HEURISTICS:
        return dict(horizon=None, width=None, particles=None, simulations=None)
    if method == "pomdp":
        return dict(horizon=horizon, width=spec.width, particles=spec.particles, simulations=None)
    return dict(horizon=horizon, width=None, particles=None, simulations=simulations[horizon])


def build_groups(spec: ExperimentSpec, *, pomcp_simulations: dict[int, int] | None = None,
                 include_pomcp: bool = True) -> dict[str, list[Group]]:
    """The tasks of every requested study, by study name ('main', 'rewards', 'history').

    `pomcp_simulations` maps horizon -> simulation budget (needed when POMCP is included)."""
    sims = pomcp_simulations or {}
    studies: dict[str, list[Group]] = {}

    def variants(methods, horizons):
        for m in methods:
            if m == "pomcp" and not include_pomcp:
                continue
            for h in ([None] if m in HEURISTICS else horizons):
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
    code = planning_sha()
    rows = []
    for fields in chunk["tasks"]:
        t = Task(**fields)
        planner = make_planner(t.method, horizon=t.horizon, width=t.width, particles=t.particles,
                               simulations=t.simulations)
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
    """Chunks of not-yet-done tasks; heuristics in chunks of HEURISTIC_CHUNK, planners one
    run per chunk; the most expensive first so that the pool finishes evenly."""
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
            size = HEURISTIC_CHUNK if method in HEURISTICS else 1
            cost = 0 if method in HEURISTICS else (horizon or 1)
            for i in range(0, len(tasks), size):
                chunks.append({"config": g.config, "world": wj, "cost": cost,
                               "tasks": [asdict(t) for t in tasks[i:i + size]]})
    chunks.sort(key=lambda c: -c["cost"])  # stable: equal costs keep the task order
    return chunks


# ---- executors -------------------------------------------------------------------------------


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which cancels what has not started and keeps the CSV."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def execute_local(chunks: list[dict], workers: int) -> Iterator[list[dict]]:
    """In process for one worker, else a process pool; yields each chunk's rows when done."""
    if workers <= 1:
        for c in chunks:
            yield run_chunk(c)
        return
    import multiprocessing

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_ignore_sigint)
    try:
        pending = {pool.submit(run_chunk, c) for c in chunks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def connect_dask(address: str, timeout_s: float = 10.0):
    check_scheduler_address(address)
    from distributed import Client

    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None
    except ValueError as exc:
        raise UsageError(f"--scheduler: invalid address {address!r}: {exc}") from None


def execute_dask(chunks: list[dict], address: str, timeout_s: float = 10.0) -> Iterator[list[dict]]:
    """Submit the same pure task function to a Dask distributed scheduler. The workers need
    this project importable (the same `planning` package)."""
    from distributed import as_completed

    client = connect_dask(address, timeout_s)
    try:
        futures = client.map(run_chunk, chunks, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()


# ---- the CSV store -------------------------------------------------------------------------


class RunStore:
    """`runs.csv` and `timings.csv` in the output directory: read for resume, appended as
    rows arrive (flushed), rewritten sorted at the end."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.runs_path = self.out / "runs.csv"
        self.timings_path = self.out / "timings.csv"
        self.rows: dict[tuple, dict] = {}
        self.timings: dict[tuple, dict] = {}
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {self.out}: cannot create the directory ({exc.strerror})") from None
        self.rows = self._read(self.runs_path, RUN_COLUMNS)
        self.timings = self._read(self.timings_path, TIMING_COLUMNS)
        self._files = {}

    @staticmethod
    def _read(path: Path, columns: list[str]) -> dict[tuple, dict]:
        if not path.exists():
            return {}
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(str(path), None, f"cannot read: {exc}") from None
        if text and not text.endswith("\n"):  # a run killed mid-write: drop the partial row
            text = text[: text.rfind("\n") + 1]
            path.write_text(text)
        if not text:
            return {}
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames != columns:
            raise InputError(str(path), "header", f"not this program's experiment CSV (expected columns "
                                                  f"{','.join(columns)}); use another --out")
        rows = {}
        for i, row in enumerate(reader, start=2):
            if None in row or any(v is None for v in row.values()):
                raise InputError(str(path), f"line {i}", f"expected {len(columns)} columns")
            rows[tuple(row[c] for c in KEY_COLUMNS)] = row
        return rows

    def _writer(self, path: Path, columns: list[str]):
        if path not in self._files:
            new = not path.exists() or path.stat().st_size == 0
            f = open(path, "a", newline="")
            w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
            if new:
                w.writeheader()
            self._files[path] = (f, w)
        return self._files[path]

    def append(self, rows: list[dict]) -> None:
        for path, columns, store in ((self.runs_path, RUN_COLUMNS, self.rows),
                                     (self.timings_path, TIMING_COLUMNS, self.timings)):
            f, w = self._writer(path, columns)
            for row in rows:
                key = tuple(row[c] for c in KEY_COLUMNS)
                store[key] = {c: row[c] for c in columns}
                w.writerow(row)
            f.flush()

    def close(self) -> None:
        for f, _ in self._files.values():
            f.close()
        self._files = {}

    def finalize(self) -> None:
        """Rewrite both files sorted canonically (atomically)."""
        self.close()
        for path, columns, store in ((self.runs_path, RUN_COLUMNS, self.rows),
                                     (self.timings_path, TIMING_COLUMNS, self.timings)):
            buf = io.StringIO()
            w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
            w.writeheader()
            for key in sorted(store, key=canonical_key):
                w.writerow(store[key])
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(buf.getvalue())
            tmp.replace(path)


def _natural(s: str):
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", s) if p)


def canonical_key(key: tuple[str, ...]):
    """Sort order of the CSVs: numbers as numbers (sim-2 before sim-10, run 9 before 10)."""
    return tuple(_natural(k) for k in key)


# ---- POMCP calibration -------------------------------------------------------------------


def _median_pomdp_step_s(store: RunStore, spec: ExperimentSpec, horizon: int, shas: set[str]) -> float | None:
    steps = []
    for key, row in store.timings.items():
        k = dict(zip(KEY_COLUMNS, key))
        if (k["method"] == "pomdp" and k["horizon"] == str(horizon) and k["width"] == _cell(spec.width)
                and k["particles"] == _cell(spec.particles) and k["world_sha"] in shas):
            steps.extend(float(x) for x in row["plan_s_steps"].split())
    return float(np.median(steps)) if steps else None


def calibrate_pomcp(spec: ExperimentSpec, store: RunStore, log: Callable[[str], None] = lambda s: None) -> dict[int, int]:
    """horizon -> POMCP simulation count with the POMDP's median planning time per step;
    stored in calibration.json and reused when the POMDP parameters match."""
    if spec.pomcp_simulations is not None:
        return {h: spec.pomcp_simulations for h in spec.horizons}
    path = spec.out / "calibration.json"
    cal = {}
    if path.exists():
        try:
            cal = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(str(path), None, f"cannot read: {exc}; delete it to calibrate again") from None
    first = spec.configs[0]
    shas = {world_sha(c.world) for c in spec.configs}
    out = {}
    for h in spec.horizons:
        name = f"T={h}"
        entry = cal.get(name)
        want = {"width": spec.width, "particles": spec.particles}
        if entry and all(entry.get(k) == v for k, v in want.items()) and entry.get("simulations"):
            out[h] = int(entry["simulations"])
            continue
        budget = _median_pomdp_step_s(store, spec, h, shas)
        source = "median over the experiment's pomdp runs"
        if budget is None:  # no POMDP runs at this horizon: one calibration episode
            planner = make_planner("pomdp", horizon=h, width=spec.width, particles=spec.particles)
            env_seed, planner_seed = run_seeds(spec.seed, 0)
            res = run_episode(first.world, planner, env_seed, planner_seed, steps=spec.steps)
            budget = float(np.median(res.plan_s))
            source = f"median over one calibration episode on {first.label}"
        log(f"calibrating POMCP T={h} to the POMDP's {budget * 1000:.1f} ms per step")
        planner = make_planner("pomcp", horizon=h, time_budget_s=budget)
        counts, times = [], []
        for r in range(3):
            env_seed, planner_seed = run_seeds(spec.seed, r)
            world = first.world.with_objects(first.world.objects, episode_steps=spec.steps, step=0)
            planner.reset(world, planner_seed)
            d = planner.choose()
            counts.append(int(d.info.get("simulations", 0)))
            times.append(d.plan_s)
        sims = max(1, int(np.median(counts)))
        out[h] = sims
        cal[name] = {"horizon": h, **want, "pomdp_step_s": budget, "pomdp_step_source": source,
                     "simulations": sims, "pomcp_step_s_with_budget": float(np.median(times)),
                     "calibration_config": first.label}
        path.write_text(json.dumps(cal, indent=2, sort_keys=True) + "\n")
    return out


# ---- summaries, tables and plots ----------------------------------------------------------


def summarise(studies: dict[str, list[Group]], store: RunStore, seed: int) -> list[dict]:
    """The result entries: per configuration x method (main), per scenario x method over all
    configurations (rewards, config 'all'), and the history study."""
    results = []

    def entry(study, config, scenario, tasks: list[Task]):
        # the order `compare` uses, so that the same runs give the same interval in every table
        tasks = sorted(tasks, key=lambda t: (t.config, t.scenario, t.run))
        values = [float(store.rows[t.key()]["total_reward"]) for t in tasks if t.key() in store.rows]
        mean, lo, hi = bootstrap_ci(values, seed=seed)
        t = tasks[0]
        results.append({"study": study, "config": config, "scenario": scenario, "method": t.method,
                        "horizon": t.horizon, "variant": t.variant, "runs": len(values),
                        "mean": mean, "ci_low": lo, "ci_high": hi})

    def by_variant(tasks):
        out: dict[tuple, list[Task]] = {}
        for t in tasks:
            out.setdefault((t.method, t.horizon), []).append(t)
        return out

    for g in studies.get("main", []):
        for tasks in by_variant(g.tasks).values():
            entry("main", g.config, tasks[0].scenario, tasks)
    if len(studies.get("main", [])) > 1:  # pooled over the configurations
        for tasks in by_variant([t for g in studies["main"] for t in g.tasks]).values():
            scen = {t.scenario for t in tasks}
            entry("main", "all", scen.pop() if len(scen) == 1 else "per configuration", tasks)
    if "rewards" in studies:
        per_scenario: dict[str, list[Task]] = {}
        for g in studies["rewards"]:
            for t in g.tasks:
                per_scenario.setdefault(t.scenario, []).append(t)
        for scen, tasks in per_scenario.items():
            for vt in by_variant(tasks).values():
                entry("rewards", "all", scen, vt)
    for g in studies.get("history", []):
        for tasks in by_variant(g.tasks).values():
            entry("history", g.config, tasks[0].scenario, tasks)
    return results


# ---- the paper's claims -------------------------------------------------------------------


def _rewards_of(groups: list[Group], store: RunStore, method: str, horizon: int | None,
                scenario: str | None = None) -> dict[tuple, float]:
    out = {}
    for g in groups:
        for t in g.tasks:
            if t.method == method and t.horizon == horizon and (scenario is None or t.scenario == scenario):
                row = store.rows.get(t.key())
                if row is not None:
                    out[(t.config, t.scenario, t.run)] = float(row["total_reward"])
    return out


def compare(a: dict[tuple, float], b: dict[tuple, float], seed: int) -> dict:
    """A against B on the runs both have: each mean with its bootstrap interval, whether the
    intervals overlap (the paper's criterion), and the paired bootstrap interval of the mean
    difference A - B (the runs share their random truth: common random numbers)."""
    keys = sorted(set(a) & set(b))
    xa, xb = [a[k] for k in keys], [b[k] for k in keys]
    ma, mb = bootstrap_ci(xa, seed=seed), bootstrap_ci(xb, seed=seed)
    d = bootstrap_ci([x - y for x, y in zip(xa, xb)], seed=seed)
    return {"runs": len(keys), "a": ma, "b": mb, "diff": d,
            "overlap": not (ma[1] > mb[2] or mb[1] > ma[2])}


def claims(studies: dict[str, list[Group]], store: RunStore, spec: ExperimentSpec) -> list[dict]:
    """The paper's section-4.1 claims (model.md) checked against this experiment's runs.

    Verdicts: an "above" claim holds when the paired 95% interval of the mean difference is
    above 0; "not significantly above" holds when that interval contains 0; "non-overlapping"
    is the paper's own criterion on the two methods' intervals."""
    seed, out = spec.seed, []
    main = studies.get("main", [])

    def item(claim, rows, verdict):
        out.append({"claim": claim, "verdict": verdict, "comparisons": rows})

    def row(label, c):
        return {"comparison": label, **c, "a": list(c["a"]), "b": list(c["b"]), "diff": list(c["diff"])}

    have = {(t.method, t.horizon) for g in main for t in g.tasks}
    heur = [m for m in HEURISTICS if (m, None) in have]
    pomdp_h = sorted(h for m, h in have if m == "pomdp")
    if heur and pomdp_h:
        rows = []
        for h in pomdp_h:
            a = _rewards_of(main, store, "pomdp", h)
            for m in heur:
                rows.append(row(f"pomdp T={h} - {m}", compare(a, _rewards_of(main, store, m, None), seed)))
        ok = [r["diff"][1] > 0 for r in rows]
        item("POMDP above the heuristics overall (all configurations pooled)", rows,
             "holds" if all(ok) else ("partly: only " + ", ".join(r["comparison"] for r, o in zip(rows, ok) if o)
                                      if any(ok) else "does not hold"))
    if 2 in pomdp_h and 3 in pomdp_h:
        c = compare(_rewards_of(main, store, "pomdp", 3), _rewards_of(main, store, "pomdp", 2), seed)
        r = row("pomdp T=3 - pomdp T=2", c)
        verdict = ("holds (intervals do not overlap)" if c["diff"][1] > 0 and not c["overlap"] else
                   "partly: T=3 is above T=2 in the paired comparison but the intervals overlap"
                   if c["diff"][1] > 0 else "does not hold")
        item("Horizon 3 clearly above horizon 2", [r], verdict)
    if len(heur) == 2:
        c = compare(_rewards_of(main, store, "heuristic-history", None), _rewards_of(main, store, "heuristic", None),
                    seed)
        r = row("heuristic-history - heuristic", c)
        item(f"The history heuristic not significantly above the plain one at {spec.runs} runs per configuration",
             [r], "holds" if c["overlap"] else "does not hold (the intervals do not overlap)")
    for g in studies.get("history", []):
        c = compare(_rewards_of([g], store, "heuristic-history", None), _rewards_of([g], store, "heuristic", None),
                    seed)
        r = row(f"heuristic-history - heuristic on {g.config}", c)
        item(f"The history heuristic above the plain one over {spec.history_runs} runs on {g.config}, with "
             f"non-overlapping intervals", [r],
             "holds" if not c["overlap"] and c["diff"][0] > 0 else
             ("partly: above in the paired comparison, but the intervals overlap" if c["diff"][1] > 0
              else "does not hold"))
    rew = studies.get("rewards", [])
    if rew and {t.method for g in rew for t in g.tasks} >= {"heuristic", "pomdp"}:
        rows = []
        for scen in dict.fromkeys(t.scenario for g in rew for t in g.tasks):
            c = compare(_rewards_of(rew, store, "pomdp", SCENARIO_HORIZON, scen),
                        _rewards_of(rew, store, "heuristic", None, scen), seed)
            rows.append(row(f"{scen}: pomdp T={SCENARIO_HORIZON} - heuristic", c))
        ok = [r["diff"][1] > 0 for r in rows]
        item(f"POMDP (T={SCENARIO_HORIZON}) above the heuristic in every reward scenario", rows,
             "holds" if all(ok) else f"does not hold ({sum(ok)} of {len(ok)} scenarios)")
    return out


def _claims_markdown(items: list[dict]) -> list[str]:
    if not items:
        return []
    f = lambda m: f"{m[0]:.2f} [{m[1]:.2f}, {m[2]:.2f}]"
    lines = ["## The paper's claims", "",
             "A - B: each mean with its bootstrap 95% interval; the paired interval of the mean difference "
             "(runs share their random truth); whether the two intervals overlap (the paper's criterion).", ""]
    for it in items:
        lines += [f"**{it['claim']}**: {it['verdict']}.", "",
                  "| comparison | runs | A | B | A - B (paired) | intervals overlap |", "|---|---|---|---|---|---|"]
        for r in it["comparisons"]:
            lines.append(f"| {r['comparison']} | {r['runs']} | {f(r['a'])} | {f(r['b'])} | {f(r['diff'])} | "
                         f"{'yes' if r['overlap'] else 'no'} |")
        lines.append("")
    return lines



# ---- what the runs did ---------------------------------------------------------------------


def behaviour(studies: dict[str, list[Group]], store: RunStore) -> list[dict]:
    """Per method of the main study (configurations pooled), what its runs did, from the
    `actions`, `n_steps`, `dirty_on_table` and `clean_in_dishwasher` columns: LIFTs and
    WASHes per run, steps per run, dirty cups left on the table per run, the share of runs
    that washed a clean cup and the share that executed FINISH."""
    per: dict[str, list[dict]] = {}
    for g in studies.get("main", []):
        for t in g.tasks:
            row = store.rows.get(t.key())
            if row is not None:
                per.setdefault(t.variant, []).append(row)
    out = []
    for variant, rows in per.items():
        acts = [r["actions"].split() for r in rows]
        n = len(rows)
        out.append({
            "variant": variant, "runs": n,
            "lift_per_run": sum(a.startswith("LIFT:") for x in acts for a in x) / n,
            "wash_per_run": sum(a.startswith("WASH:") for x in acts for a in x) / n,
            "steps_per_run": sum(int(r["n_steps"]) for r in rows) / n,
            "dirty_left_per_run": sum(len(r["dirty_on_table"].split()) for r in rows) / n,
            "clean_washed_share": sum(bool(r["clean_in_dishwasher"].split()) for r in rows) / n,
            "finished_share": sum("FINISH" in x for x in acts) / n,
        })
    return out


def _behaviour_markdown(items: list[dict]) -> list[str]:
    if not items:
        return []
    lines = ["## What the runs did (main study, configurations pooled)", "",
             "| method | runs | LIFTs / run | WASHes / run | steps / run | dirty cups left / run "
             "| runs washing a clean cup | runs ending with FINISH |", "|---" * 8 + "|"]
    for e in items:
        lines.append(f"| {e['variant']} | {e['runs']} | {e['lift_per_run']:.2f} | {e['wash_per_run']:.2f} | "
                     f"{e['steps_per_run']:.2f} | {e['dirty_left_per_run']:.2f} | "
                     f"{100 * e['clean_washed_share']:.1f}% | {100 * e['finished_share']:.1f}% |")
    return lines + [""]


def _fmt(e: dict) -> str:
    if not e["runs"]:
        return "-"
    return f"{e['mean']:.2f} [{e['ci_low']:.2f}, {e['ci_high']:.2f}]"


def _table(entries: list[dict], row_field: str, row_title: str) -> list[str]:
    variants = list(dict.fromkeys(e["variant"] for e in entries))
    rows = list(dict.fromkeys(e[row_field] for e in entries))
    cell = {(e[row_field], e["variant"]): e for e in entries}
    lines = [f"| {row_title} | " + " | ".join(variants) + " |", "|---" * (len(variants) + 1) + "|"]
    for r in rows:
        lines.append(f"| {r} | " + " | ".join(_fmt(cell[(r, v)]) if (r, v) in cell else "-" for v in variants) + " |")
    return lines


def markdown(results: list[dict], spec: ExperimentSpec, calibration: dict[int, int] | None,
             claim_items: list[dict] = (), behaviour_items: list[dict] = ()) -> str:
    lines = ["# Simulated-dynamics experiments (paper section 4.1)", "",
             f"Mean total reward over {spec.steps}-step runs with its bootstrap 95% interval "
             f"(seed {spec.seed}, 10,000 resamples). Runs per cell: {spec.runs}"
             + (f"; history study {spec.history_runs}" if spec.history_study else "") + ".", ""]
    main = [e for e in results if e["study"] == "main"]
    if main:
        lines += ["## Per configuration and method", ""]
        lines += _table(main, "config", "configuration") + [""]
        if calibration:
            how = ("set by --pomcp-simulations" if spec.pomcp_simulations is not None
                   else "calibrated to the POMDP's median planning time per step, see calibration.json")
            lines += [f"POMCP simulations per step ({how}): "
                      + ", ".join(f"T={h}: {n}" for h, n in sorted(calibration.items())), ""]
    rew = [e for e in results if e["study"] == "rewards"]
    if rew:
        lines += ["## Reward scenarios (all configurations pooled)", ""]
        lines += _table(rew, "scenario", "scenario") + [""]
    hist = [e for e in results if e["study"] == "history"]
    if hist:
        lines += [f"## History study ({hist[0]['config']})", ""]
        lines += _table(hist, "config", "configuration") + [""]
    lines += _behaviour_markdown(list(behaviour_items))
    lines += _claims_markdown(list(claim_items))
    return "\n".join(lines)


def plot(results: list[dict], out: Path) -> list[Path]:
    """The paper's figures as PNGs (matplotlib, Agg backend): mean and 95% interval per
    configuration and method; per reward scenario; the history study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def figure(entries, row_field, title, path, width):
        rows = list(dict.fromkeys(e[row_field] for e in entries))
        variants = list(dict.fromkeys(e["variant"] for e in entries))
        cell = {(e[row_field], e["variant"]): e for e in entries}
        fig, ax = plt.subplots(figsize=(width(len(rows)), 4.5))
        n = len(variants)
        for j, v in enumerate(variants):
            xs, ys, lo, hi = [], [], [], []
            for i, r in enumerate(rows):
                e = cell.get((r, v))
                if e and e["runs"]:
                    xs.append(i + (j - (n - 1) / 2) * 0.8 / n)
                    ys.append(e["mean"])
                    lo.append(e["mean"] - e["ci_low"])
                    hi.append(e["ci_high"] - e["mean"])
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o", capsize=3, markersize=4, label=v)
        if "all" in rows and rows[-1] == "all" and len(rows) > 1:  # the pooled column
            ax.axvline(len(rows) - 1.5, color="grey", linestyle="--", linewidth=0.8)
        ax.set_xticks(range(len(rows)))
        tilt = len(rows) > 6 or max(len(str(r)) for r in rows) > 12
        ax.set_xticklabels(rows, rotation=25 if tilt else 0, ha="right" if tilt else "center", fontsize=8)
        ax.set_ylabel("total reward (mean, bootstrap 95% CI)")
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path

    written = []
    main = [e for e in results if e["study"] == "main"]
    if main:
        written.append(figure(main, "config", "Simulated dynamics: heuristics, POMDP (policy graph), POMCP",
                              out / "configs.png", lambda n: max(6.0, 1.2 * n + 2)))
    rew = [e for e in results if e["study"] == "rewards"]
    if rew:
        written.append(figure(rew, "scenario", "Reward scenarios (all configurations pooled)",
                              out / "reward-scenarios.png", lambda n: 9.0))
    hist = [e for e in results if e["study"] == "history"]
    if hist:
        written.append(figure(hist, "config", f"History study ({hist[0]['runs']} runs)",
                              out / "history-study.png", lambda n: 4.5))
    return written


# ---- the experiment ------------------------------------------------------------------------


def run_experiment(args) -> dict:
    """`dishbot experiment simulated`: validate the command line, run, return the JSON object."""
    import sys

    spec = spec_from_args(args)

    def log(msg: str) -> None:
        if not getattr(args, "json", False):
            print(msg, file=sys.stderr)

    return run_spec(spec, progress=True, log=log)


def format_result(result: dict) -> str:
    md = Path(result["out"]) / "results.md"
    text = md.read_text() if md.exists() else ""
    return (text + f"\n{result['ran']} runs done, {result['reused']} reused from {result['out']}/runs.csv; "
            f"wall time {result['wall_s']:.1f} s\nfiles: " + ", ".join(result["files"]))


NOT_CODE = {"experiments.py", "bench.py", "stats.py"}  # sources that do not change a run's result


@functools.lru_cache(maxsize=None)
def planning_sha() -> str:
    """A hash of the planning sources that determine a run (the `code` column of runs.csv).

    Provenance, not part of the key: resuming after a code change reuses the old rows, and
    the results then carry a warning that they mix code versions (delete runs.csv or use a
    new --out to run everything with the new code). Computed once per process, when its
    first task runs (about when the planner modules are imported)."""
    h = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        if path.name not in NOT_CODE:
            h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:12]


def run_spec(spec: ExperimentSpec, *, progress: bool = True, log: Callable[[str], None] = lambda s: None) -> dict:
    """Run (or resume) an experiment; returns the JSON object of `--json`."""
    t0 = time.perf_counter()
    if spec.executor == "dask":
        check_scheduler_address(spec.scheduler)
        connect_dask(spec.scheduler, spec.connect_timeout_s).close()  # fail before any work
    store = RunStore(spec.out)
    include_pomcp = "pomcp" in spec.methods
    # phase 1: everything but POMCP (whose budget is calibrated to the POMDP's timings)
    phase1 = build_groups(spec, include_pomcp=False)
    chunks = make_chunks([g for gs in phase1.values() for g in gs], set(store.rows))
    n_pomcp = spec.runs * len(spec.configs) * len(spec.horizons) if include_pomcp else 0
    total = sum(len(c["tasks"]) for c in chunks) + n_pomcp
    bar = Progress(total, "experiment") if progress else None
    ran = 0
    try:
        ran += _execute(spec, chunks, store, bar)
        calibration = None
        if include_pomcp:
            calibration = calibrate_pomcp(spec, store, log)
            studies = build_groups(spec, pomcp_simulations=calibration)
            pomcp_groups = [replace(g, tasks=[t for t in g.tasks if t.method == "pomcp"]) for g in studies["main"]]
            chunks = make_chunks(pomcp_groups, set(store.rows))
            if bar:
                bar.advance(n_pomcp - sum(len(c["tasks"]) for c in chunks))
            ran += _execute(spec, chunks, store, bar)
        else:
            studies = phase1
    finally:
        if bar:
            bar.close()
        store.close()
    store.finalize()
    task_keys = {t.key() for gs in studies.values() for g in gs for t in g.tasks}
    results = summarise(studies, store, spec.seed)
    claim_items = claims(studies, store, spec)
    behaviour_items = behaviour(studies, store)
    md = markdown(results, spec, calibration, claim_items, behaviour_items)
    (spec.out / "results.md").write_text(md + "\n")
    plots = plot(results, spec.out)
    wall = time.perf_counter() - t0
    obj = {
        "results": [{k: e[k] for k in ("config", "method", "horizon", "runs", "mean", "ci_low", "ci_high",
                                       "study", "scenario")} for e in results],
        "wall_s": wall,
        "tasks": len(task_keys), "ran": ran, "reused": len(task_keys) - ran,
        "seed": spec.seed, "out": str(spec.out),
        "files": [str(spec.out / n) for n in ("runs.csv", "timings.csv", "results.md", "results.json")]
                 + [str(p) for p in plots],
        "pomcp_simulations": {str(h): n for h, n in (calibration or {}).items()},
        "claims": claim_items,
        "behaviour": behaviour_items,
        "warnings": [],
    }
    codes = sorted({store.rows[k]["code"] for k in task_keys if k in store.rows})
    if len(codes) > 1:
        obj["warnings"].append(f"the runs in these tables come from {len(codes)} versions of the planning code "
                               f"(code column of runs.csv: {', '.join(codes)}); delete runs.csv or use a new "
                               f"--out to run everything with the current code")
    obj["code"] = codes
    for w in obj["warnings"]:
        log("warning: " + w)
    if obj["warnings"]:
        with open(spec.out / "results.md", "a") as f:
            f.write("".join(f"\n**Warning**: {w}.\n" for w in obj["warnings"]))
    (spec.out / "results.json").write_text(json.dumps(obj, indent=2) + "\n")
    return obj


def _execute(spec: ExperimentSpec, chunks: list[dict], store: RunStore, bar: Progress | None) -> int:
    if not chunks:
        return 0
    if spec.executor == "dask":
        it = execute_dask(chunks, spec.scheduler, spec.connect_timeout_s)
    else:
        it = execute_local(chunks, spec.workers)
    n = 0
    for rows in it:
        store.append(rows)
        n += len(rows)
        if bar:
            bar.advance(len(rows))
    return n


def spec_from_args(args) -> ExperimentSpec:
    """Validate the command line (UsageError / InputError, exit status 2) into a spec."""
    if args.runs < 1:
        raise UsageError(f"--runs must be at least 1, got {args.runs}")
    if args.steps < 1:
        raise UsageError(f"--steps must be at least 1, got {args.steps}")
    if args.width < 1:
        raise UsageError(f"--width must be at least 1, got {args.width}")
    if args.particles is not None and args.particles < 1:
        raise UsageError(f"--particles must be at least 1, got {args.particles}")
    if args.history_runs < 1:
        raise UsageError(f"--history-runs must be at least 1, got {args.history_runs}")
    if args.pomcp_simulations is not None and args.pomcp_simulations < 1:
        raise UsageError(f"--pomcp-simulations must be at least 1, got {args.pomcp_simulations}")
    methods = parse_methods(args.methods)
    horizons = parse_int_list("--horizons", args.horizons, 1)
    if args.executor not in ("local", "dask"):
        raise UsageError(f"--executor: unknown executor {args.executor!r} (choose local or dask)")
    if args.executor == "dask":
        check_scheduler_address(args.scheduler)
    elif args.scheduler:
        raise UsageError("--scheduler is for --executor dask")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    check_methods_available(methods)
    configs = parse_configs(args.configs)
    history_config = None
    if args.history_study:
        hc = str(args.history_config)
        history_config = next((c for c in configs if c.label == _label_of(hc) or c.label == f"sim-{hc}"), None)
        history_config = history_config or load_config(hc)
    return ExperimentSpec(
        configs=configs, out=Path(args.out), runs=args.runs, horizons=horizons, width=args.width,
        particles=args.particles, methods=methods, reward_scenarios=args.reward_scenarios,
        history_study=args.history_study, history_config=history_config, history_runs=args.history_runs,
        seed=args.seed, steps=args.steps, executor=args.executor, scheduler=args.scheduler, workers=workers,
        pomcp_simulations=args.pomcp_simulations,
    )
