"""`dishbot bench planner`: how long the planners take to decide.

What is measured (wall time, `time.perf_counter`, on whatever else the machine is doing):

- `online_step_s_median`: one online step of the `pomdp` planner's particle method (the
  paper's algorithm with the project's extras; `exact_online_step_s_median` is the default
  exact method's) on `eight-cups` (T = 3, W = 3, 4 rounds, default particles): `update(action, observation, world)` after a real
  step plus the `choose()` that follows (the planners do their work lazily in `choose`).
  Steps come from episodes in the simulated dynamics (`SimulatedEnvironment`), executing
  the planner's own decisions; only steps with a full look-ahead (steps left >= T) count,
  and episodes are started (seeded `run_seeds(seed, i)`) until enough steps are measured.
- `offline_init_s`: median of `reset(world)` + the first `choose()` (10 rounds on the
  initial belief), one per episode used.
- `heuristic_step_s_median` (and `heuristic_history_step_s_median`): the same online step for
  the two heuristics.
- `pomcp_step_s_median`: POMCP's online step at its default simulation count, and the
  simulations per second it achieved (for equal-time comparisons); `pomcp_batch_sweep`:
  its simulations per second on the first decision against the batch size (1 = one
  simulation at a time).
- `sweep`: the `pomdp` online step and offline initialisation for 8 / 16 / 32 objects
  (`rows_world`: rows of cups, each hidden in part by the cup in front of it) and horizons
  2-5; a cell's online steps are the first two of several episodes, so that nearly all
  objects are still on the table whatever their number (later in an episode fewer objects
  are left, and fewer actions are tried, on small tables more than on large ones); with the
  per-object cost, and the work: rows passed through the model per online step
  (`pomdp.WORK`; deterministic for a seed, unlike wall time) and the wall time per row.

`--quick` measures fewer steps and a smaller sweep (8 and 16 objects, horizon 2): a
smoke run whose numbers are rough. `--objects 8,16,32,64` and `--horizons 3` choose the
sweep. No number here is asserted by a test.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time

import numpy as np

from planning import model as M
from planning.planner import make_planner
from planning.pomdp import WORK
from planning.seeds import run_seeds
from planning.loop import play
from planning.simulation import SimulatedEnvironment
from planning.world import WorldModel, load_world

TARGET_ONLINE_STEP_S = 0.025  # issue 16: one online step at T = 3, W = 3, 200 particles, 8 objects
TARGET_HEURISTIC_STEP_S = 0.002


def rows_world(n_objects: int, seed: int = 0, columns: int | None = None) -> WorldModel:
    """A table of `n_objects` cups in rows facing the camera, for benchmarks.

    Rows run across the table 12 cm apart (the camera looks along +x); `columns` cups a row
    (4 up to 8 objects, else 8), 10 cm apart. Every cup behind the first row is hidden in
    part by the cup in front of it (TOU 30-100 of its 180 perimeter pixels) and, with
    probability 0.3, a little (10-30 px) by the front cup diagonally next to it. Half the
    cups (at random) are dirty; each was observed once in its current occlusion setting,
    seen dirty / clean with the model's probabilities for its occlusion ratio, so some
    dirt is hidden. Deterministic for a seed.
    """
    if n_objects < 1:
        raise ValueError("rows_world needs at least one object")
    rng = np.random.default_rng(seed)
    cols = columns or (4 if n_objects <= 8 else 8)
    dirty = np.zeros(n_objects, dtype=bool)
    dirty[rng.permutation(n_objects)[: n_objects // 2]] = True
    defaults = WorldModel(name="x", objects=()).params
    objects = []
    for i in range(n_objects):
        row, col = divmod(i, cols)
        per = 200 if row == 0 else 180
        occ = {}
        if row > 0:
            occ[f"cup{i - cols + 1}"] = int(rng.integers(30, 101))
            if rng.random() < 0.3:
                side = col + (1 if rng.random() < 0.5 else -1)
                if 0 <= side < cols:
                    occ[f"cup{(row - 1) * cols + side + 1}"] = int(rng.integers(10, 31))
        r = M.occlusion_ratio(per, sum(occ.values()))
        seen_dirty = rng.random() < M.p_seen_dirty(bool(dirty[i]), r, defaults)
        objects.append({
            "id": f"cup{i + 1}", "kind": "cup", "location": "table",
            "centroid": [0.42 + 0.12 * row, 0.1 * (col - (cols - 1) / 2) + (0.01 if row % 2 else 0.0), 0.05],
            "perimeter": per, "occluders": occ,
            "memory": [{"occluders": sorted(occ), "observed": "dirty" if seen_dirty else "clean"}],
            "grasps": {"success": 0, "failure": 0},
        })
    return WorldModel.from_json({"name": f"rows-{n_objects}", "objects": objects}, source=f"rows-{n_objects}")


def _play(world: WorldModel, name: str, params: dict, env_seed: int, plan_seed: int):
    """One episode in the simulated dynamics, the planner deciding (`planning.loop.play`):
    the first decision (`now` None; `plan_s`: reset + first choose), then one per update +
    choose after each executed action (`rows`: rows through the model meanwhile,
    `pomdp.WORK`), until the episode ends or the consumer stops asking."""
    env = SimulatedEnvironment(world, env_seed)
    return play(env, make_planner(name, **params), world, plan_seed, counter=lambda: WORK.rows)


def time_planner(name: str, world: WorldModel, params: dict, steps: int, seed: int,
                 full_horizon: int | None = None, max_episodes: int = 100,
                 steps_per_episode: int | None = None) -> dict:
    """Wall times of `reset` + first `choose` (offline) and of `update` + `choose` (online)
    along episodes in the simulated dynamics, until `steps` online steps are measured (at
    most `steps_per_episode` from one episode; with `full_horizon`, only steps with at least
    that many steps left count)."""
    offline, online, sims, rows = [], [], [], []
    episode = 0
    while len(online) < steps and episode < max_episodes:
        env_seed, plan_seed = run_seeds(seed, episode)
        episode += 1
        in_episode = 0
        for step in _play(world, name, params, env_seed, plan_seed):
            if step.now is None:
                offline.append(step.plan_s)
            elif full_horizon is None or step.now.steps_left >= full_horizon:
                online.append(step.plan_s)
                rows.append(step.rows)
                in_episode += 1
                if "simulations" in step.decision.info:
                    sims.append(step.decision.info["simulations"])
            if len(online) >= steps or (steps_per_episode is not None and in_episode >= steps_per_episode):
                break
    out = {"online_step_s": online, "offline_s": offline, "episodes": episode,
           "online_step_s_median": _median(online), "offline_init_s": _median(offline),
           "rows_per_step_median": _median(rows),
           "us_per_row": (1e6 * sum(online) / sum(rows)) if rows and sum(rows) else None}
    if sims:
        out["simulations_per_s"] = float(sum(sims) / sum(online))
    return out


PLANNER_SOURCES = ("pgi.py", "search.py", "kernel.py", "policy_graph.py", "pomdp.py", "model.py", "simulation.py",
                   "pgi_exact.py", "kernel_exact.py", "belief_tree.py", "pomdp_planner.py", "particle_planner.py")


def code_version(names=PLANNER_SOURCES + ("pomcp.py", "heuristics.py")) -> dict:
    """sha256 (first 12 hex digits) of each planning source the numbers depend on
    (`planning.harness.provenance.file_shas`)."""
    from planning.harness.provenance import file_shas

    return file_shas([f"planning/{name}" for name in names])


def _median(xs) -> float | None:
    return float(statistics.median(xs)) if xs else None


def _heuristic_step(name: str, world: WorldModel, steps: int, seed: int) -> float | None:
    return time_planner(name, world, {}, steps, seed)["online_step_s_median"]


def time_workers(world: WorldModel, params: dict, workers: tuple[int, ...], steps: int, seed: int,
                 full_horizon: int) -> dict:
    """The `pomdp` planner's online step with each number of kernel threads in `workers`, side
    by side: every episode is run once per setting, one after the other, so that a change in
    the machine's load hits all settings alike. Returns {n: time_planner-like dict} and
    whether every setting made the same decisions with the same values (it must: the
    kernel's results do not depend on its threads)."""
    out = {n: {"online_step_s": [], "offline_s": [], "rows": []} for n in workers}
    trace: dict[int, list] = {n: [] for n in workers}
    episode = 0
    while len(out[workers[0]]["online_step_s"]) < steps and episode < 100:
        env_seed, plan_seed = run_seeds(seed, episode)
        episode += 1
        for n in workers:
            o = out[n]
            for step in _play(world, "pomdp", dict(params, workers=n), env_seed, plan_seed):
                trace[n].append((str(step.decision.action), step.decision.value))
                if step.now is None:
                    o["offline_s"].append(step.plan_s)
                elif step.now.steps_left >= full_horizon:
                    o["online_step_s"].append(step.plan_s)
                    o["rows"].append(step.rows)
                if len(o["online_step_s"]) >= steps:
                    break
    res = {n: {"online_step_s": o["online_step_s"], "online_step_s_median": _median(o["online_step_s"]),
               "online_step_s_p90": (float(np.percentile(o["online_step_s"], 90)) if o["online_step_s"] else None),
               "offline_init_s": _median(o["offline_s"]), "rows_per_step_median": _median(o["rows"])}
           for n, o in out.items()}
    same = all(trace[n] == trace[workers[0]] for n in workers)
    return {"by_workers": res, "same_results": same, "episodes": episode}


def kernel_load_s() -> float | None:
    """Wall time a fresh process takes to import the compiled kernel and make its first calls
    (loading numba's cache; compiling it if the cache is missing)."""
    import subprocess
    import sys

    code = "import time; t = time.perf_counter(); from planning import pomdp_planner; pomdp_planner.warm(); print(time.perf_counter() - t)"
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
        return float(r.stdout.strip().splitlines()[-1])
    except (subprocess.SubprocessError, ValueError, IndexError, OSError):
        return None


def run_bench(args) -> dict:
    from planning.experiments.simulated_spec import parse_int_list
    from planning.pgi import DEFAULT_PARTICLES, DEFAULT_WIDTH, ONLINE_ROUNDS, OFFLINE_ROUNDS
    from planning.pomcp import DEFAULT_SIMULATIONS, POMCPPlanner

    seed = int(getattr(args, "seed", 0) or 0)
    quick = bool(getattr(args, "quick", False))
    do_sweep = bool(getattr(args, "sweep", False)) or getattr(args, "objects", None) is not None
    steps = 3 if quick else 20
    sweep_steps = 1 if quick else 8
    objects_sweep, horizons = (8, 16) if quick else (8, 16, 32), (2,) if quick else (2, 3, 4, 5)
    if getattr(args, "objects", None) is not None:
        objects_sweep = parse_int_list("--objects", args.objects, 1)
    if getattr(args, "horizons", None) is not None:
        horizons = parse_int_list("--horizons", args.horizons, 1)
        do_sweep = True
    horizon, width, particles = 3, DEFAULT_WIDTH, DEFAULT_PARTICLES
    world = load_world("eight-cups")
    t_start = time.perf_counter()
    load_s = kernel_load_s()
    load_before = list(os.getloadavg())

    cores = (1, 2) if (os.cpu_count() or 1) >= 2 else (1,)
    # the particle method (the paper's algorithm, which the worker threads speed up) by cores; the
    # default exact method (one thread) beside it
    main = time_workers(world, dict(horizon=horizon, width=width, particles=particles, method="particles"), cores,
                        steps, seed, full_horizon=horizon)
    exact = time_planner("pomdp", world, dict(horizon=horizon), steps, seed, full_horizon=horizon)
    by = main["by_workers"]
    heur = _heuristic_step("heuristic", world, 5 if quick else 50, seed)
    heur_h = _heuristic_step("heuristic-history", world, 5 if quick else 50, seed)
    pomcp = time_planner("pomcp", world, dict(horizon=horizon, simulations=DEFAULT_SIMULATIONS),
                         steps, seed, full_horizon=horizon)
    pomcp_h = time_planner("pomcp", world, dict(horizon=horizon, simulations=DEFAULT_SIMULATIONS,
                                                rollout="heuristic"), steps, seed, full_horizon=horizon)

    batches, sweep = [], []
    if do_sweep:
        for b in (1, 8, 64, 256):  # POMCP's simulation throughput against its batch size (first decision)
            n_sims = (64 if quick else 512) * (1 if b == 1 else 4)
            planner = POMCPPlanner(horizon=horizon, simulations=n_sims, batch=b)
            planner.reset(world, seed)
            d = planner.choose()
            batches.append({"batch": b, "simulations": n_sims, "simulations_per_s": n_sims / d.plan_s})
        for n in objects_sweep:
            w = rows_world(n, seed)
            for t in horizons:
                r = time_planner("pomdp", w, dict(horizon=t, width=width, particles=particles, method="particles"),
                                 sweep_steps, seed, full_horizon=t, max_episodes=20, steps_per_episode=2)
                sweep.append({"objects": n, "horizon": t, "online_step_s_median": r["online_step_s_median"],
                              "offline_init_s": r["offline_init_s"], "steps": len(r["online_step_s"]),
                              "rows_per_step_median": r["rows_per_step_median"], "us_per_row": r["us_per_row"],
                              "online_step_s_per_object": (None if r["online_step_s_median"] is None
                                                           else r["online_step_s_median"] / n)})
    best = by[cores[-1]]
    return {
        "world": world.name,
        "objects": len(world.objects),
        "horizon": horizon,
        "width": width,
        "particles": particles,
        "rounds": ONLINE_ROUNDS,
        "offline_rounds": OFFLINE_ROUNDS,
        "workers": list(cores),
        "online_step_s_median": best["online_step_s_median"],
        "online_step_s": best["online_step_s"],
        "online_steps": len(best["online_step_s"]),
        "offline_init_s": best["offline_init_s"],
        "by_workers": {str(n): v for n, v in by.items()},
        "same_results_whatever_workers": main["same_results"],
        "kernel_load_s": load_s,
        "exact_online_step_s_median": exact["online_step_s_median"],
        "exact_offline_init_s": exact["offline_init_s"],
        "heuristic_step_s_median": heur,
        "heuristic_history_step_s_median": heur_h,
        "pomcp_step_s_median": pomcp["online_step_s_median"],
        "pomcp_simulations": DEFAULT_SIMULATIONS,
        "pomcp_simulations_per_s": pomcp.get("simulations_per_s"),
        "pomcp_heuristic_step_s_median": pomcp_h["online_step_s_median"],
        "pomcp_heuristic_simulations_per_s": pomcp_h.get("simulations_per_s"),
        "pomcp_batch_sweep": batches,
        "target_online_step_s": TARGET_ONLINE_STEP_S,
        "target_heuristic_step_s": TARGET_HEURISTIC_STEP_S,
        "sweep": sweep,
        "sweep_growth": [g for t in horizons if (g := _growth(sweep, t))],
        "sweep_work_growth": [g for t in horizons if (g := _growth(sweep, t, "rows_per_step_median"))],
        "quick": quick,
        "seed": seed,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "platform": platform.platform()},
        "code": code_version(),
        "load_average_before": load_before,
        "load_average": list(os.getloadavg()),
        "bench_s": time.perf_counter() - t_start,
    }


def _growth(sweep: list[dict], horizon: int, key: str = "online_step_s_median") -> dict | None:
    """Least-squares exponent b of sweep[key] (step time, or rows stepped) ~ objects^b at one
    horizon (1 = linear)."""
    pts = [(e["objects"], e[key]) for e in sweep if e["horizon"] == horizon and e.get(key)]
    if len(pts) < 2:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    b = float(np.polyfit(x, y, 1)[0])
    return {"horizon": horizon, "exponent": b, "objects": [p[0] for p in pts]}


def _fmt_s(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    return f"{x * 1e3:.3f} ms" if x < 0.01 else f"{x:.3f} s"


def format_bench(r: dict) -> str:
    ok = r["online_step_s_median"] is not None and r["online_step_s_median"] <= r["target_online_step_s"]
    hok = r["heuristic_step_s_median"] is not None and r["heuristic_step_s_median"] <= r["target_heuristic_step_s"]
    by = r["by_workers"]
    lines = [
        f"planner benchmark ({'quick, ' if r['quick'] else ''}seed {r['seed']}, {r['machine']['cpus']} cpus, "
        f"load average {r['load_average_before'][0]:.1f} before / {r['load_average'][0]:.1f} after)",
        f"pomdp, its particle method (the paper's; the default beyond T = 4), on {r['world']} ({r['objects']} objects), T={r['horizon']} "
        f"W={r['width']} particles={r['particles']} rounds={r['rounds']}, by cores of the planner (--workers):",
        "  cores | online step median | p90 | offline initialisation",
    ]
    for n, v in by.items():
        lines.append(f"  {n:>5} | {_fmt_s(v['online_step_s_median']):>18} | {_fmt_s(v['online_step_s_p90']):>8} | "
                     f"{_fmt_s(v['offline_init_s'])}")
    lines += [
        f"  online step with {r['workers'][-1]} cores (median of {r['online_steps']}): "
        f"{_fmt_s(r['online_step_s_median'])}  [target <= {r['target_online_step_s'] * 1e3:.0f} ms: "
        f"{'met' if ok else 'NOT met'}]",
        f"  same decisions and values whatever the cores: {'yes' if r['same_results_whatever_workers'] else 'NO'}",
        f"  compiled kernel: a fresh process loads it in {_fmt_s(r['kernel_load_s'])}",
        f"pomdp, the default exact method (T={r['horizon']}): online step {_fmt_s(r.get('exact_online_step_s_median'))}, "
        f"first plan {_fmt_s(r.get('exact_offline_init_s'))}",
        f"heuristic step: {_fmt_s(r['heuristic_step_s_median'])}"
        f"  [target <= {r['target_heuristic_step_s'] * 1e3:.0f} ms: {'met' if hok else 'NOT met'}]",
        f"heuristic-history step: {_fmt_s(r['heuristic_history_step_s_median'])}",
        f"pomcp step ({r['pomcp_simulations']} simulations): {_fmt_s(r['pomcp_step_s_median'])}"
        + (f" ({r['pomcp_simulations_per_s']:.0f} simulations/s)" if r.get("pomcp_simulations_per_s") else ""),
        f"pomcp, heuristic rollouts ({r['pomcp_simulations']} simulations): "
        f"{_fmt_s(r['pomcp_heuristic_step_s_median'])}"
        + (f" ({r['pomcp_heuristic_simulations_per_s']:.0f} simulations/s)"
           if r.get("pomcp_heuristic_simulations_per_s") else ""),
    ]
    if not r["sweep"]:
        lines.append(f"(bench took {r['bench_s']:.1f} s; --sweep adds the sweep over objects and horizons)")
        return "\n".join(lines)
    lines += [
        "pomcp simulations/s by batch size: " + ", ".join(
            f"{e['batch']}: {e['simulations_per_s']:.0f}" for e in r.get("pomcp_batch_sweep", [])),
        "",
        "sweep: pomdp online step (median) / offline initialisation, rows of cups",
    ]
    horizons = sorted({e["horizon"] for e in r["sweep"]})

    def table(cell) -> None:
        lines.append("objects | " + " | ".join(f"T={t}" for t in horizons))
        for n in sorted({e["objects"] for e in r["sweep"]}):
            found = [next((e for e in r["sweep"] if e["objects"] == n and e["horizon"] == t), None) for t in horizons]
            lines.append(f"{n:7d} | " + " | ".join("-" if e is None else cell(e) for e in found))

    table(lambda e: f"{_fmt_s(e['online_step_s_median'])} / {_fmt_s(e['offline_init_s'])}")
    lines.append("work: rows through the model per online step (median), wall time per row")
    table(lambda e: f"{e['rows_per_step_median'] / 1e3:.0f}k rows, {e['us_per_row']:.2f} us"
          if e.get("rows_per_step_median") else "-")
    work = {g["horizon"]: g["exponent"] for g in r.get("sweep_work_growth", [])}
    for g in r.get("sweep_growth", []):
        lines.append(f"growth at T={g['horizon']}: step time ~ objects^{g['exponent']:.2f}, "
                     f"rows ~ objects^{work.get(g['horizon'], float('nan')):.2f} (1 = linear)")
    lines.append(f"(bench took {r['bench_s']:.1f} s)")
    return "\n".join(lines)
