"""`dishbot bench beliefs`: the planners on the beliefs the robot really met, against the exact optimum.

The corpus (`planning/corpora/drake-beliefs.json`, recorded from Drake sessions of built-in
scenes by `dishbot bench beliefs --record`, sessions/belief_corpus.py) holds every world model a
planner decided on - the robot's belief before each step, from perception, tracking and the
real history. For each belief this bench

- solves the T-step look-ahead exactly with the project's independent oracle, the enumerating
  solver of planning/exact.py (every dirtiness vector, `CupsPOMDP.likelihood`), for beliefs of
  up to 8 objects, and with exact.py's factored solver (the same expectimax on the product
  belief, checked against the enumeration on every belief where both ran: `oracle_check_max`)
  for the larger ones, within a CPU budget per belief (`--budget`); what neither solves is
  counted, never guessed. Solutions are kept in `planning/corpora/drake-beliefs.exact.json`
  (keyed by the belief and the model's code), so a rerun solves only what is new;
- plans the first decision from scratch with each planner (`--planners`, default `pomdp`,
  `pomdp-paper`, `heuristic`) for every seed (`--seeds`, default 3; the planner's own seed),
  as `dishbot run` would (`make_planner(name, horizon=T, seed=s)`, one kernel thread; `--width W`
  sets the `pomdp` planner's graph width);
- reports per planner: the share of first actions that are optimal (within 1e-9 of the
  optimum), the regret V* - Q*(chosen) (mean, max, on the certain beliefs: every P(dirty) and
  P(grasp) 0 or 1), LIFTs whose every outcome leaves the belief unchanged, first actions worse
  in-model than the heuristic's, the value the planner reports against the exact value of the
  graph it returned (`exact.evaluate_policy`; `evaluate_policy_factored` beyond its 12 objects), the value it shows for each root action against
  that action's exact value Q*(a) (the console's override list), and the decision time.

`--quick` takes an evenly spread slice of 24 beliefs (the test suite runs a smaller one).
The numbers depend on the machine only through the decision times. docs/planner.md has the
table and the command.
"""

from __future__ import annotations

import hashlib
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

CORPUS = Path(__file__).resolve().parent / "corpora" / "drake-beliefs.json"
ORACLE = Path(__file__).resolve().parent / "corpora" / "drake-beliefs.exact.json"
# the beliefs of Drake episodes of generated scenes (`dishbot bench beliefs --record --generated N`)
GENERATED_CORPUS = Path(__file__).resolve().parent / "corpora" / "generated-beliefs.json"
CORPUS_FORMAT = "dishbot-belief-corpus"
ORACLE_FORMAT = "dishbot-belief-oracle"
DEFAULT_PLANNERS = ("pomdp", "pomdp-paper", "heuristic")
DEFAULT_SEEDS = 3
DEFAULT_HORIZON = 3
DEFAULT_BUDGET_S = 300.0
ENUMERATE_MAX = 8  # the enumerating oracle up to this many objects (2^8 dirtiness vectors)
QUICK_BELIEFS = 24
TOL = 1e-9
TARGETS = {"optimal_share": 0.99, "mean_regret": 0.005, "value_error_mean": 0.05, "shown_error_max": 0.1}


# ---- the corpus and the oracle's cache ----------------------------------------------------


def load_corpus(path: str | os.PathLike = CORPUS) -> dict:
    """The corpus file, checked: InputError naming the file and the field for anything wrong."""
    from planning.errors import InputError
    from planning.safeio import parse_json, read_text
    from planning.world import WorldModel

    src = str(path)
    data = parse_json(read_text(path, src), src)
    if not isinstance(data, dict) or data.get("format") != CORPUS_FORMAT:
        raise InputError(src, "format", f"not a belief corpus (expected format {CORPUS_FORMAT!r})")
    beliefs = data.get("beliefs")
    if not isinstance(beliefs, list):
        raise InputError(src, "beliefs", "expected a list")
    for i, b in enumerate(beliefs):
        if not isinstance(b, dict) or not isinstance(b.get("id"), str) or not isinstance(b.get("world"), dict):
            raise InputError(src, f"beliefs[{i}]", "expected an object with an 'id' and a 'world'")
        WorldModel.from_json(b["world"], source=f"{src}: beliefs[{i}].world")
    return data


def oracle_code() -> str:
    """The code the exact solutions depend on: the model and the oracle."""
    from planning.harness.provenance import source_sha

    return source_sha(["planning/exact.py", "planning/belief_tree.py", "planning/pomdp.py", "planning/model.py",
                       "planning/world.py"])


def belief_key(world_json: dict, horizon: int) -> str:
    text = json.dumps(world_json, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(f"{horizon}|{text}".encode()).hexdigest()[:20]


def oracle_file(corpus) -> Path | None:
    """The exact solutions' cache of a shipped corpus (its `.exact.json` beside it), None for others."""
    p = Path(corpus).resolve()
    return p.with_name(p.name.removesuffix(".json") + ".exact.json") if p in (CORPUS, GENERATED_CORPUS) else None


def load_oracle(path: str | os.PathLike = ORACLE) -> dict:
    """{key: solution} of the cache, for the current oracle code (empty if none or stale)."""
    p = Path(path)
    if not p.exists():
        return {}
    from planning.safeio import parse_json, read_text

    data = parse_json(read_text(p, str(p)), str(p))
    if not isinstance(data, dict) or data.get("format") != ORACLE_FORMAT or data.get("code") != oracle_code():
        return {}
    sols = data.get("solutions")
    return dict(sols) if isinstance(sols, dict) else {}


def save_oracle(solutions: dict, path: str | os.PathLike = ORACLE) -> None:
    from planning.safeio import dumps_json, write_atomic

    write_atomic(path, dumps_json({"format": ORACLE_FORMAT, "version": 1, "code": oracle_code(),
                                   "solutions": dict(sorted(solutions.items()))}, indent=None) + "\n")


# ---- one belief ----------------------------------------------------------------------------


def lift_uninformative(world, action) -> bool:
    """A LIFT whose every outcome leaves the belief as it is: no object's P(dirty) and no
    object's P(grasp) changes, whatever the grasp and the symbols (planning/belief_tree.py)."""
    if action.kind != "LIFT":
        return False
    from planning.belief_tree import expand, root_belief
    from planning.pomdp import CupsPOMDP

    model = CupsPOMDP(world)
    b = root_belief(model, world)
    out = expand(model, b, [model.action_index(action)])
    n = model.n_objects
    rows = np.repeat(np.arange(len(out.row)), n)
    tgt = np.tile(np.arange(n), len(out.row))
    pg = model.grasp_prob(out.beliefs, rows, tgt).reshape(len(out.row), n)
    pg0 = model.grasp_prob(b, np.zeros(n, dtype=np.int64), np.arange(n))
    return bool(np.allclose(out.beliefs.p, b.p, atol=1e-12) and np.allclose(pg, pg0[None, :], atol=1e-12))


def certain(world) -> bool:
    """Every P(dirty) and every P(grasp) of an object on the table is 0 or 1."""
    from planning.model import dirty_probability, grasp_probability

    p = dirty_probability(world)
    on = [o for o in world.objects if o.on_table]
    g = np.array([grasp_probability(world, o.id, history=True) for o in on])
    pd = np.array([p[world.index(o.id)] for o in on])
    return bool(np.all((pd < 1e-12) | (pd > 1 - 1e-12)) and np.all((g < 1e-12) | (g > 1 - 1e-12)))


def solve_oracle(world, horizon: int, budget_s: float, enumerate_max: int = ENUMERATE_MAX) -> dict:
    """The exact optimum: the enumerating solver (every dirtiness vector) for beliefs of up to
    `enumerate_max` objects within the budget, the factored solver (`exact.solve_factored`) for
    larger ones; where both ran, the largest difference of their action values is kept
    (`check`), so every table says how far the two exact solvers agree."""
    from planning import exact
    from planning.pomdp import CupsPOMDP

    model = CupsPOMDP(world)
    t0 = time.process_time()
    try:
        fac = exact.solve_factored(world, horizon, budget_s=budget_s)
    except exact.OutOfBudget:
        fac = None
    t1 = time.process_time()
    sol, method, check = fac, "factored", None
    if len(world.objects) <= enumerate_max:
        try:
            sol = exact.solve(world, horizon, budget_s=budget_s)
            method = "enumerate"
            if fac is not None:
                check = max(abs(fac.q[a] - sol.q[a]) for a in sol.q)
        except (exact.OutOfBudget, ValueError):
            pass
    if sol is None:
        return {"solved": False, "reason": f"over the {budget_s:g} s budget", "s": round(time.process_time() - t0, 4)}
    return {"solved": True, "method": method, "value": sol.value,
            "q": {str(model.action(a)): v for a, v in sol.q.items()}, "check": check,
            "s": round(time.process_time() - t1, 4), "factored_s": round(t1 - t0, 4)}


_WARM = False


def evaluate_chunk(chunk: dict) -> list[dict]:
    """The task function (plain data in and out): one belief, its oracle solution (cached or
    solved now), and every planner x seed's first decision. The compiled kernels are loaded once
    per process first, so no decision time includes numba's load."""
    global _WARM
    from planning import exact
    from planning.actions import Action
    from planning.planner import make_planner
    from planning.world import WorldModel

    if not _WARM:
        from planning.pomdp_planner import warm

        warm()
        _WARM = True
    world = WorldModel.from_json(chunk["world"], source=chunk["id"])
    T = max(1, min(chunk["horizon"], world.steps_left))
    sol = chunk.get("oracle") or solve_oracle(world, T, chunk["budget_s"])
    rows = []
    heur = {}
    for name in ("heuristic", "heuristic-history"):
        h = make_planner(name)
        h.reset(world, 0)
        heur[name] = str(h.choose().action)
    for name in chunk["planners"]:
        for seed in chunk["seeds"] if name.startswith("pomdp") or name == "pomcp" else chunk["seeds"][:1]:
            planner = make_planner(name, horizon=T, seed=seed, workers=1,
                                   **({"width": chunk["width"]} if name == "pomdp" and chunk.get("width") else {}))
            t0, c0 = time.perf_counter(), time.process_time()
            planner.reset(world, seed)
            d = planner.choose()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            shown = {}
            values = getattr(planner, "action_values", None)
            if callable(values):
                for a, v in values().items():
                    v, se = v if isinstance(v, tuple) else (v, None)
                    shown[str(a)] = {"value": float(v), "se": None if se is None else float(se)}
            graph_value = None
            if d.graph is not None and sol.get("solved"):
                evaluate = (exact.evaluate_policy if len(world.objects) <= exact.MAX_OBJECTS
                            else exact.evaluate_policy_factored)
                graph_value = evaluate(world, d.graph.horizon, *d.graph.as_plan())
            row = {"id": chunk["id"], "planner": name, "seed": seed, "action": str(d.action),
                   "value": d.value, "graph_value": graph_value, "shown": shown, "wall_s": wall, "cpu_s": cpu,
                   "uninformative_lift": lift_uninformative(world, Action.parse(str(d.action))),
                   "heuristic": heur}
            rows.append(row)
    return [{"id": chunk["id"], "key": chunk["key"], "oracle": sol, "plans": rows, "certain": certain(world),
             "objects": len(world.objects), "on_table": sum(o.on_table for o in world.objects),
             "scene": chunk["scene"], "theta": chunk["theta"], "recorded_planner": chunk["recorded_planner"]}]


# ---- the bench ------------------------------------------------------------------------------


def select(beliefs: list[dict], n: int | None) -> list[dict]:
    """An evenly spread slice of n beliefs (all when n is None)."""
    if n is None or n >= len(beliefs):
        return list(beliefs)
    idx = np.unique(np.linspace(0, len(beliefs) - 1, n).round().astype(int))
    return [beliefs[i] for i in idx]


def measure(*, corpus=CORPUS, planners=DEFAULT_PLANNERS, seeds=DEFAULT_SEEDS, horizon=DEFAULT_HORIZON,
            limit: int | None = None, budget_s: float = DEFAULT_BUDGET_S, workers: int = 1, oracle_path=ORACLE,
            save: bool = True, progress: bool = False, width: int | None = None) -> dict:
    """`width`: the `pomdp` planner's policy-graph width (None: its default, EXACT_WIDTH)."""
    from planning.harness import ExecutorSpec, Progress, execute

    t0 = time.perf_counter()
    data = load_corpus(corpus)
    beliefs = select(data["beliefs"], limit)
    cache = load_oracle(oracle_path) if oracle_path else {}
    chunks = []
    for b in beliefs:
        key = belief_key(b["world"], horizon)
        chunks.append({"id": b["id"], "key": key, "world": b["world"], "horizon": horizon, "planners": list(planners),
                       "seeds": list(range(seeds)), "budget_s": budget_s, "oracle": cache.get(key), "width": width,
                       "scene": b.get("scene"), "theta": b.get("theta"), "recorded_planner": b.get("planner")})
    results = []
    bar = Progress(len(chunks), "belief bench", every=None) if progress else None
    for rows in execute(evaluate_chunk, chunks, ExecutorSpec("local", workers)):
        results.extend(rows)
        for r in rows:
            cache[r["key"]] = r["oracle"]
        if bar:
            bar.advance(len(rows), rows[0]["id"])
    if bar:
        bar.close()
    if save and oracle_path:
        save_oracle({k: v for k, v in cache.items() if v.get("solved") or "budget" not in v.get("reason", "")},
                    oracle_path)
    order = {b["id"]: i for i, b in enumerate(beliefs)}
    results.sort(key=lambda r: order[r["id"]])
    out = summarise(results, planners)
    out.update({"corpus": _rel(corpus), "beliefs": len(results), "horizon": horizon, "seeds": seeds,
                "budget_s": budget_s, "bench_s": time.perf_counter() - t0, "targets": TARGETS, "width": width,
                "load_average": list(os.getloadavg()), "machine": {"cpus": os.cpu_count()}, "results": results})
    return out


def _rel(path) -> str:
    from planning.harness.provenance import ROOT

    p = Path(path).resolve()
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def _percentile(xs, q):
    return float(np.percentile(xs, q)) if xs else None


def summarise(results: list[dict], planners) -> dict:
    solved = [r for r in results if r["oracle"].get("solved")]
    per = {}
    for name in planners:
        plans = [(r, p) for r in solved for p in r["plans"] if p["planner"] == name]
        allp = [p for r in results for p in r["plans"] if p["planner"] == name]
        if not allp:
            continue
        reg, opt, worse, cert_reg, verr, serr, smax = [], 0, 0, [], [], [], []
        by = {}
        for r, p in plans:
            q = r["oracle"]["q"]
            vstar = r["oracle"]["value"]
            rg = max(0.0, vstar - q[p["action"]])
            reg.append(rg)
            opt += rg <= TOL
            hq = q.get(p["heuristic"]["heuristic"])
            if hq is not None and q[p["action"]] < hq - TOL:
                worse += 1
            if r["certain"]:
                cert_reg.append(rg)
            if p["value"] is not None and p["graph_value"] is not None:
                verr.append(abs(p["value"] - p["graph_value"]))
            if p["shown"]:
                e = [abs(v["value"] - q[a]) for a, v in p["shown"].items() if a in q]
                if e:
                    serr.extend(e)
                    smax.append(max(e))
            for k in ("theta", "scene"):
                d = by.setdefault(k, {}).setdefault(r[k] or "?", {"plans": 0, "optimal": 0, "regret": 0.0})
                d["plans"] += 1
                d["optimal"] += rg <= TOL
                d["regret"] += rg
        for k in by:
            for d in by[k].values():
                d["optimal_share"] = d["optimal"] / d["plans"]
                d["mean_regret"] = d["regret"] / d["plans"]
        wall = [p["wall_s"] for p in allp]
        per[name] = {
            "plans": len(plans), "optimal": opt, "optimal_share": opt / len(plans) if plans else None,
            "mean_regret": float(np.mean(reg)) if reg else None, "max_regret": float(np.max(reg)) if reg else None,
            "certain_plans": len(cert_reg), "certain_max_regret": float(np.max(cert_reg)) if cert_reg else None,
            "uninformative_lifts": sum(p["uninformative_lift"] for p in allp),
            "worse_than_heuristic": worse,
            "value_error_mean": float(np.mean(verr)) if verr else None,
            "value_error_max": float(np.max(verr)) if verr else None,
            "shown_error_mean": float(np.mean(serr)) if serr else None,
            "shown_error_max": float(np.max(smax)) if smax else None,
            "shown_within_0.1": float(np.mean(np.array(smax) <= 0.1)) if smax else None,
            "decision_s_median": statistics.median(wall), "decision_s_p95": _percentile(wall, 95),
            "decision_cpu_s_median": statistics.median(p["cpu_s"] for p in allp),
            "by": by,
        }
    objs = [r["objects"] for r in results]
    checks = [r["oracle"]["check"] for r in solved if r["oracle"].get("check") is not None]
    return {"planners": per, "solved": len(solved), "unsolved": len(results) - len(solved),
            "oracle_methods": {m: sum(r["oracle"].get("method") == m for r in solved) for m in ("enumerate", "factored")},
            "oracle_check_max": max(checks) if checks else None,
            "unsolved_ids": [r["id"] for r in results if not r["oracle"].get("solved")],
            "oracle_s_median": statistics.median([r["oracle"]["s"] for r in results]) if results else None,
            "objects": {str(n): objs.count(n) for n in sorted(set(objs))},
            "certain_beliefs": sum(r["certain"] for r in results)}


def misses(results: list[dict]) -> list[dict]:
    """Every plan whose first action is not optimal: belief, planner, seed, action, the optimum's
    action and the regret."""
    out = []
    for r in results:
        if not r["oracle"].get("solved"):
            continue
        q, vstar = r["oracle"]["q"], r["oracle"]["value"]
        best = max(q, key=q.get)
        for p in r["plans"]:
            rg = max(0.0, vstar - q[p["action"]])
            if rg > TOL:
                out.append({"id": r["id"], "planner": p["planner"], "seed": p["seed"], "action": p["action"],
                            "best": best, "regret": rg, "objects": r["objects"], "certain": r["certain"]})
    return out


def brief(result: dict) -> dict:
    """The bench's object without the per-belief results, with every non-optimal plan
    (`--brief`: what docs/planner-beliefs.json keeps)."""
    return {**{k: v for k, v in result.items() if k != "results"}, "misses": misses(result["results"])}


def run_bench(args) -> dict:
    from planning.errors import UsageError

    if getattr(args, "record", False):
        raise UsageError("bench beliefs --record runs Drake: it is dispatched by the command line")
    planners = tuple(p.strip() for p in (getattr(args, "planners", None) or ",".join(DEFAULT_PLANNERS)).split(",")
                     if p.strip())
    from planning.planner import planner_names

    bad = [p for p in planners if p not in planner_names()]
    if bad or not planners:
        raise UsageError(f"--planners: unknown planner {bad[0] if bad else ''!r} (choose from {', '.join(planner_names())})")
    quick = bool(getattr(args, "quick", False))
    seeds = getattr(args, "seeds", None) or (1 if quick else DEFAULT_SEEDS)
    limit = getattr(args, "limit", None) or (QUICK_BELIEFS if quick else None)
    workers = getattr(args, "workers", None) or 1
    if getattr(args, "generated", None):
        raise UsageError("bench beliefs: --generated N is for --record (it records the corpus of N generated scenes); "
                         f"measure the recorded one with --corpus {_rel(GENERATED_CORPUS)}")
    corpus = getattr(args, "corpus", None) or CORPUS
    out = measure(corpus=corpus, planners=planners, seeds=seeds, horizon=getattr(args, "horizon", None) or DEFAULT_HORIZON,
                  limit=limit, budget_s=getattr(args, "budget", None) or DEFAULT_BUDGET_S, workers=workers,
                  oracle_path=oracle_file(corpus), progress=not getattr(args, "json", False),
                  width=getattr(args, "width", None))
    return brief(out) if getattr(args, "brief", False) else out


def format_bench(r: dict) -> str:
    om = r.get("oracle_methods", {})
    lines = [f"{r['beliefs']} beliefs of {r['corpus']} (horizon {r['horizon']}, {r['seeds']} planner seeds); "
             f"oracle: {r['solved']} solved exactly ({om.get('enumerate', 0)} enumerating, {om.get('factored', 0)} "
             f"factored; the two agree within {r.get('oracle_check_max') or 0:.1e}), {r['unsolved']} not within "
             f"the {r['budget_s']:g} s budget",
             "planner            | plans | optimal | mean regret | max regret | certain max | useless LIFTs | "
             "< heuristic | |value - graph| | max |shown - Q*| | decision median / p95"]
    for name, p in r["planners"].items():
        def f(x, fmt):
            return "-" if x is None else format(x, fmt)
        lines.append(f"{name:<18} | {p['plans']:>5} | {f(p['optimal_share'], '7.1%')} | {f(p['mean_regret'], '11.4f')} | "
                     f"{f(p['max_regret'], '10.3f')} | {f(p['certain_max_regret'], '11.3f')} | "
                     f"{p['uninformative_lifts']:>13} | {p['worse_than_heuristic']:>11} | "
                     f"{f(p['value_error_mean'], '15.3f')} | {f(p['shown_error_max'], '16.3f')} | "
                     f"{1000 * p['decision_s_median']:.0f} / {1000 * p['decision_s_p95']:.0f} ms")
    lines.append(f"targets (issue 22): optimal >= {TARGETS['optimal_share']:.0%}, mean regret <= "
                 f"{TARGETS['mean_regret']}, |value - graph| <= {TARGETS['value_error_mean']} (mean), "
                 f"|shown - Q*| <= {TARGETS['shown_error_max']}; load average {r['load_average'][0]:.1f}")
    return "\n".join(lines)
