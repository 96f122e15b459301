"""`dishbot bench optimality`: how far the `pomdp` planner's policy graph is from the optimum.

Tiny worlds (2-4 objects) are drawn by a seeded generator (`tiny_world`) and solved exactly
(`planning.exact.solve`, expectimax over the exact belief tree, the same model as the
planner). For every world, horizon T = 1..4 and planner seed, the planner (its defaults
unless told otherwise: W = 3, 200 particles, 10 offline rounds) plans the first decision from
scratch; its policy graph is then evaluated exactly (`PolicyGraph.exact_value`) and

- gap = optimum - exact value of the graph (>= 0 up to rounding: nothing beats the optimum),
- first action optimal = the exact value of the graph's root action (with the best
  continuation) is within 1e-6 of the optimum (ties between optimal first actions count as
  optimal).

The look-ahead of a world with fewer steps left than T is the steps left, for the oracle and
the planner alike (so some T = 4 cases are shorter problems, as in real episodes).

What the generator varies (`tiny_world(rng)`, all from one seed):
- 2, 3 or 4 objects; cups on a small table in up to three rows (the camera looks along +x);
  perimeters (TOT) 150-230 px;
- occlusion: an object in a nearer row occludes one behind it that is close sideways with
  probability 0.65, TOU 10-60 % of the hidden object's perimeter (up to 3 occluders each);
- hidden truth per object (dirty with probability 0.5) used only to draw the memories: each
  object was observed in its current occlusion setting with probability 0.85, and in a
  second setting with probability 0.3 (one of its occluders absent, as while that occluder
  was lifted, or all present, from before one of them went into the dishwasher), with the
  model's probabilities of seeing dirt at those occlusion ratios;
- grasp histories: with probability 0.4 an object has 0-1 successful and 1-3 failed grasps;
- with probability 0.15 one object is already in the dishwasher;
- steps left in the episode: 1-3 with probability 0.25, else 4-10;
- rewards: one of the paper's six reward scenarios (clean-WASH reward -5 or -10, LIFT and
  failed-grasp reward -0.25, -0.5 or -1).

Worlds are independent tasks run in `--workers` processes; the result does not depend on
the number of workers.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from planning import model as M
from planning.world import ModelParams, WorldModel

HORIZONS = (1, 2, 3, 4)
DEFAULT_WORLDS = 30
DEFAULT_SEEDS = 4
TOL = 1e-6
TARGETS = {2: 0.03, 3: 0.05, 4: 0.10}  # issue 16: mean gap at T = 2 / 3 / 4
TARGET_FIRST_ACTION = 0.95
SCENARIOS = [(wc, lift) for wc in (-5.0, -10.0) for lift in (-0.25, -0.5, -1.0)]


def tiny_world(rng: np.random.Generator, n_objects: int | None = None, name: str = "tiny") -> WorldModel:
    """A random tiny world (see the module docstring); deterministic for the generator's state."""
    n = int(rng.integers(2, 5)) if n_objects is None else int(n_objects)
    params = ModelParams()
    rows = rng.integers(0, 3, size=n)
    rows.sort()
    ys = np.empty(n)
    for row in np.unique(rows):  # distinct places across the table within a row
        here = np.nonzero(rows == row)[0]
        ys[here] = rng.choice(np.arange(-2, 3), size=here.size, replace=False) * 0.08
    ys += rng.uniform(-0.01, 0.01, size=n)
    per = rng.integers(150, 231, size=n)
    dirty = rng.random(n) < 0.5
    ids = [f"cup{i + 1}" for i in range(n)]
    occ: list[dict[str, int]] = [{} for _ in range(n)]
    for j in range(n):
        for i in range(n):
            if rows[i] < rows[j] and abs(ys[i] - ys[j]) < 0.13 and len(occ[j]) < 3 and rng.random() < 0.65:
                occ[j][ids[i]] = int(rng.integers(int(0.1 * per[j]), int(0.6 * per[j]) + 1))
    # keep the total TOU of an object below its perimeter
    for j in range(n):
        tot = sum(occ[j].values())
        if tot > per[j] - 10:
            scale = (per[j] - 10) / tot
            occ[j] = {a: max(1, int(t * scale)) for a, t in occ[j].items()}
    dishwasher = int(rng.integers(n)) if rng.random() < 0.15 else -1
    objects = []
    for j in range(n):
        mem = []

        def look(setting):
            tou = sum(occ[j][a] for a in setting)
            r = M.occlusion_ratio(int(per[j]), tou)
            seen = rng.random() < M.p_seen_dirty(bool(dirty[j]), r, params)
            return {"occluders": sorted(setting), "observed": "dirty" if seen else "clean"}

        present = [a for a in occ[j] if dishwasher < 0 or a != ids[dishwasher]]
        if rng.random() < 0.85:
            mem.append(look(present))
        if occ[j] and rng.random() < 0.3:
            if len(present) < len(occ[j]):  # seen before the occluder went into the dishwasher
                setting = list(occ[j])
            else:  # seen while one occluder was lifted
                setting = list(present)
                setting.remove(setting[int(rng.integers(len(setting)))])
            if not any(sorted(setting) == m["occluders"] for m in mem):
                mem.append(look(setting))
        succ, fail = (int(rng.integers(0, 2)), int(rng.integers(1, 4))) if rng.random() < 0.4 else (0, 0)
        objects.append({
            "id": ids[j], "kind": "cup", "location": "dishwasher" if j == dishwasher else "table",
            "centroid": [0.42 + 0.12 * int(rows[j]), float(ys[j]), 0.05], "perimeter": int(per[j]),
            "occluders": occ[j], "memory": mem, "grasps": {"success": succ, "failure": fail},
        })
    steps_left = int(rng.integers(1, 4)) if rng.random() < 0.25 else int(rng.integers(4, 11))
    wc, lift = SCENARIOS[int(rng.integers(len(SCENARIOS)))]
    return WorldModel.from_json({
        "name": name, "objects": objects, "episode_steps": 10, "step": 10 - steps_left,
        "rewards": {"wash_clean": wc, "lift": lift, "failed_grasp": lift},
    }, source=name)


def bench_worlds(n: int, seed: int = 0) -> list[WorldModel]:
    """The benchmark's worlds: world i is drawn from a generator seeded with (seed, i)."""
    return [tiny_world(np.random.default_rng([seed, i]), name=f"tiny-{seed}-{i}") for i in range(n)]


def _solve_task(task: dict) -> list[dict]:
    """One world at one horizon: the optimum and the planner's graph for every seed."""
    from planning import exact
    from planning.planner import make_planner
    from planning.pomdp import CupsPOMDP

    world = WorldModel.from_json(task["world"], source=task["name"])
    T = task["horizon"]
    look = max(1, min(T, world.steps_left))
    t0 = time.perf_counter()
    sol = exact.solve(world, look)
    exact_s = time.perf_counter() - t0
    model = CupsPOMDP(world)
    out = []
    for seed in task["seeds"]:
        planner = make_planner("pomdp", horizon=T, seed=seed, **{"workers": 1, **task["params"]})
        t0 = time.perf_counter()
        planner.reset(world, seed)
        d = planner.choose()
        plan_s = time.perf_counter() - t0
        value = d.graph.exact_value(world)
        a = model.action_index(d.action)
        out.append({"world": task["name"], "horizon": T, "look_ahead": look, "seed": seed,
                    "objects": len(world.objects), "optimum": sol.value, "value": value,
                    "gap": sol.value - value, "action": str(d.action),
                    "optimal_action": str(model.action(sol.action)),
                    "first_action_optimal": bool(sol.q.get(a, -np.inf) >= sol.value - TOL),
                    "estimate": d.value, "plan_s": plan_s, "exact_s": exact_s})
    return out


def measure(worlds: int = DEFAULT_WORLDS, seeds: int = DEFAULT_SEEDS, horizons=HORIZONS, seed: int = 0,
            workers: int | None = None, params: dict | None = None) -> dict:
    """Gaps of the planner (parameters `params`, default its defaults) on `worlds` tiny worlds x
    `seeds` planner seeds x `horizons`."""
    params = dict(params or {})
    tasks = [{"world": w.to_json(), "name": w.name, "horizon": T, "seeds": list(range(seeds)), "params": params}
             for T in horizons for w in bench_worlds(worlds, seed)]
    workers = (os.cpu_count() or 1) if workers is None else max(1, int(workers))
    t0 = time.perf_counter()
    rows: list[dict] = []
    if workers == 1:
        for t in tasks:
            rows += _solve_task(t)
    else:
        # the big horizons first, so that the pool's last tasks are short ones
        order = sorted(range(len(tasks)), key=lambda i: -tasks[i]["horizon"])
        with ProcessPoolExecutor(workers) as pool:
            results = dict(zip(order, pool.map(_solve_task, [tasks[i] for i in order])))
        for i in range(len(tasks)):
            rows += results[i]
    per = []
    for T in horizons:
        rs = [r for r in rows if r["horizon"] == T]
        gaps = np.array([r["gap"] for r in rs])
        per.append({"horizon": T, "plans": len(rs), "mean_gap": float(gaps.mean()), "max_gap": float(gaps.max()),
                    "median_gap": float(np.median(gaps)),
                    "first_action_optimal": float(np.mean([r["first_action_optimal"] for r in rs])),
                    "target_mean_gap": TARGETS.get(T),
                    "plan_s_median": float(np.median([r["plan_s"] for r in rs]))})
    return {"per_horizon": per, "worlds": worlds, "seeds": seeds, "seed": seed, "params": params,
            "first_action_optimal": float(np.mean([r["first_action_optimal"] for r in rows])),
            "target_first_action_optimal": TARGET_FIRST_ACTION, "plans": rows,
            "bench_s": time.perf_counter() - t0, "workers": workers}


def run_bench(args) -> dict:
    from planning.errors import UsageError
    from planning.experiments.simulated_spec import parse_int_list

    def count(name, value, default):
        if value is None:
            return default
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise UsageError(f"--{name} must be a whole number >= 1, got {value!r}")
        return int(value)

    quick = bool(getattr(args, "quick", False))
    worlds = count("worlds", getattr(args, "worlds", None), 6 if quick else DEFAULT_WORLDS)
    seeds = count("seeds", getattr(args, "seeds", None), 1 if quick else DEFAULT_SEEDS)
    workers = count("workers", getattr(args, "workers", None), os.cpu_count() or 1)
    horizons = HORIZONS if getattr(args, "horizons", None) is None else parse_int_list("--horizons", args.horizons, 1)
    bad = [T for T in horizons if T > 4]
    if bad:
        raise UsageError(f"--horizons: the exact solver handles horizons up to 4, got {bad[0]}")
    r = measure(worlds, seeds, horizons, int(getattr(args, "seed", 0) or 0), workers)
    r["load_average"] = list(os.getloadavg())
    r["machine"] = {"cpus": os.cpu_count()}
    return r


def format_bench(r: dict) -> str:
    lines = [f"optimality of the pomdp planner on {r['worlds']} tiny worlds x {r['seeds']} seeds "
             f"(generator seed {r['seed']}; exact solver as the oracle)",
             "horizon | plans | mean gap | max gap | first action optimal | target mean gap"]
    for p in r["per_horizon"]:
        tgt = p.get("target_mean_gap")
        met = "" if tgt is None else f"<= {tgt:.2f} ({'met' if p['mean_gap'] <= tgt else 'NOT met'})"
        lines.append(f"{p['horizon']:7d} | {p['plans']:5d} | {p['mean_gap']:8.3f} | {p['max_gap']:7.3f} | "
                     f"{100 * p['first_action_optimal']:19.1f} % | {met}")
    ok = r["first_action_optimal"] >= r["target_first_action_optimal"]
    lines.append(f"first action optimal overall: {100 * r['first_action_optimal']:.1f} % "
                 f"[target >= {100 * r['target_first_action_optimal']:.0f} %: {'met' if ok else 'NOT met'}]")
    lines.append(f"(bench took {r['bench_s']:.1f} s on {r['workers']} worker processes)")
    return "\n".join(lines)
