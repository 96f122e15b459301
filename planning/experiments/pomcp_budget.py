"""POMCP at an equal planning-time budget, deterministically.

A time budget would make the number of simulations, and so the results, depend on the
machine's load. Instead, for each horizon T, the POMDP planner's median planning time per
step at T is measured (from the experiment's own `pomdp` runs at T, or, without them, from
one calibration episode on the first configuration), POMCP is run once with that time
budget on three first steps of the first configuration, and the median number of
simulations it managed per step becomes its fixed `simulations` budget, stored in
`calibration.json` (and the `simulations` column) and reused by reruns and resumes.
"""

from __future__ import annotations

import json
from typing import Callable

import numpy as np

from planning.errors import InputError
from planning.experiments.simulated_spec import KEY_COLUMNS, METHODS, ExperimentSpec, _cell
from planning.harness import RunStore
from planning.planner import make_planner
from planning.safeio import write_atomic
from planning.seeds import run_seeds
from planning.simulation import run_episode
from planning.world import world_sha


def _median_pomdp_step_s(store: RunStore, spec: ExperimentSpec, horizon: int, shas: set[str]) -> float | None:
    steps = []
    for key, row in store.timings.items():
        k = dict(zip(KEY_COLUMNS, key))
        if (k["method"] == "pomdp" and k["horizon"] == str(horizon) and k["width"] == _cell(spec.width)
                and k["particles"] == _cell(spec.particles) and k["world_sha"] in shas):
            steps.extend(float(x) for x in row["plan_s_steps"].split())
    return float(np.median(steps)) if steps else None


def calibrate_pomcp(spec: ExperimentSpec, store: RunStore, log: Callable[[str], None] = lambda s: None,
                    method: str = "pomcp") -> dict[int, int]:
    """horizon -> simulation count of a budgeted method (POMCP, plain or with the heuristic
    rollout: each is calibrated on its own, since its simulations cost differently) with the
    POMDP's median planning time per step; stored in calibration.json ("T=3" for `pomcp`,
    "pomcp-heuristic T=3" for another method) and reused when the POMDP parameters match."""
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
        name = f"T={h}" if method == "pomcp" else f"{method} T={h}"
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
        log(f"calibrating {method} T={h} to the POMDP's {budget * 1000:.1f} ms per step")
        planner = make_planner(METHODS[method].planner, horizon=h, time_budget_s=budget, **dict(METHODS[method].extra))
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
        write_atomic(path, json.dumps(cal, indent=2, sort_keys=True) + "\n", what="the calibration")
    return out
