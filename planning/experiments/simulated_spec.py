"""The simulated experiment's spec (planning/experiments/simulated.py runs it): the methods,
the CSV columns, the configurations and their parsing, the reward scenarios, the task (whose
key holds `planning.world.world_sha`) and its group. It imports nothing of the experiment's orchestrator,
so the calibration of POMCP's budget (pomcp_budget.py) and the report (simulated_report.py)
read the spec without a circle.
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable

from planning.errors import InputError, UsageError
from planning.harness import ExecutorSpec
from planning.planner import REGISTRY
from planning.world import WORLDS_DIR, ModelParams, WorldModel, load_world


@dataclass(frozen=True)
class Method:
    """How the experiment runs one method: the planner, which of the spec's planner
    parameters it takes, and how its runs are sent to the workers.

    - `horizons`: run once per `--horizons` value (the `horizon` column);
    - `graph`: takes the policy graph's `width` and `particles` (the `pomdp` planner);
    - `budget`: a fixed simulation count calibrated to the POMDP's planning time per step
      (`simulations` column, pomcp_budget.py); such methods run after the others;
    - `chunk`: runs per chunk (heuristic runs take milliseconds);
    - `extra`: fixed keyword arguments for `make_planner` (the method's name is in the key).
    """

    planner: str
    horizons: bool = False
    graph: bool = False
    budget: bool = False
    chunk: int = 1
    extra: tuple[tuple[str, object], ...] = ()


HEURISTIC_CHUNK = 50  # heuristic runs take milliseconds: send them to workers in chunks

# The methods, in the tables' order. A new method is one line here.
METHODS: dict[str, Method] = {
    "heuristic": Method("heuristic", chunk=HEURISTIC_CHUNK),
    "heuristic-history": Method("heuristic-history", chunk=HEURISTIC_CHUNK),
    "pomdp": Method("pomdp", horizons=True, graph=True),
    "pomcp": Method("pomcp", horizons=True, budget=True),
    # POMCP with the heuristic as its rollout policy (issue 16: a peer with a domain rollout)
    "pomcp-heuristic": Method("pomcp", horizons=True, budget=True, extra=(("rollout", "heuristic"),)),
}
HEURISTICS = ("heuristic", "heuristic-history")
N_CONFIGS = 10  # sim-1 .. sim-10, captured from the Drake camera by perception
SCENARIO_WASH_CLEAN = (-5.0, -10.0)
SCENARIO_LIFT = (-0.25, -0.5, -1.0)
SCENARIO_HORIZON = 3  # the paper's reward-scenario figure: heuristic vs POMDP T=3
SCENARIO_METHODS = ("heuristic", "pomdp")
HISTORY_METHODS = HEURISTICS

KEY_COLUMNS = ["config", "world_sha", "scenario", "method", "horizon", "width", "particles",
               "simulations", "seed", "steps", "run"]
RESULT_COLUMNS = ["env_seed", "planner_seed", "total_reward", "n_steps", "actions",
                  "in_dishwasher", "dirty_on_table", "clean_in_dishwasher", "code"]
RUN_COLUMNS = KEY_COLUMNS + RESULT_COLUMNS
TIMING_FIELDS = ["wall_s", "plan_s_total", "plan_s_median", "plan_s_max", "plan_s_steps"]
TIMING_COLUMNS = KEY_COLUMNS + TIMING_FIELDS


# ---- configuration -----------------------------------------------------------------------


@dataclass(frozen=True)
class Config:
    """One configuration: a label (the CSV's `config`) and its world model."""

    label: str
    world: WorldModel


@dataclass
class ExperimentSpec:
    """Everything an experiment needs; `spec_from_args` builds it from the command line."""

    configs: list[Config]
    out: Path
    runs: int = 100
    horizons: tuple[int, ...] = (2, 3, 4, 5)
    width: int = 3
    particles: int | None = None  # None: the pomdp planner's default
    methods: tuple[str, ...] = tuple(METHODS)
    reward_scenarios: bool = False
    history_study: bool = False
    history_config: Config | None = None
    history_runs: int = 2000
    seed: int = 0
    steps: int = 10
    executor: ExecutorSpec = ExecutorSpec()
    pomcp_simulations: int | None = None  # None: calibrate to the POMDP's planning time
    params_file: dict | None = None  # --params: {"path", "sha256", "params"}; the worlds carry the params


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
    for m in methods:
        module = REGISTRY[METHODS[m].planner][0]
        if importlib.util.find_spec(module) is None:
            raise UsageError(f"--methods: the {m!r} planner ({module}) is not available in this installation")


# ---- scenarios and tasks -------------------------------------------------------------------


def scenario_label(world: WorldModel) -> str:
    r = world.rewards
    label = f"wash_clean={r.wash_clean:g} lift={r.lift:g}"
    if r.failed_grasp != r.lift:
        label += f" failed_grasp={r.failed_grasp:g}"
    return label


def with_scenario(world: WorldModel, wash_clean: float, lift: float) -> WorldModel:
    return replace(world, rewards=replace(world.rewards, wash_clean=wash_clean, lift=lift, failed_grasp=lift))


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


def with_params(config: Config, params: ModelParams | None) -> Config:
    """The configuration with the model parameters of a --params file (its world_sha changes
    with them, so runs with other parameters are other tasks)."""
    return config if params is None else Config(config.label, replace(config.world, params=params))
