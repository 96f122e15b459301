"""The simulated experiment's results: tables per configuration / reward scenario / history
study, the paper's section-4.1 claims checked, what the runs did, and the figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from planning.experiments.simulated_spec import (
    HEURISTICS, SCENARIO_HORIZON, ExperimentSpec, Group, Task,
)
from planning.harness import RunStore
from planning.harness.report import errorbar_figure, results_table
from planning.safeio import write_atomic
from planning.stats import bootstrap_ci, paired_compare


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


def compare(a: dict, b: dict, seed: int) -> dict:
    """The paired comparison of two methods (planning.stats) on keys (config, scenario, run),
    resampling whole runs: run r of every configuration and scenario faces the same seeds
    (`planning.seeds.run_seeds`), so pooled over configurations the runs are the independent
    draws (within one configuration this is the plain paired bootstrap)."""
    return paired_compare(a, b, seed, cluster=lambda key: key[2])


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


def markdown(results: list[dict], spec: ExperimentSpec, calibration: dict[str, dict[int, int]] | None,
             claim_items: list[dict] = (), behaviour_items: list[dict] = ()) -> str:
    lines = ["# Simulated-dynamics experiments (paper section 4.1)", "",
             f"Mean total reward over {spec.steps}-step runs with its bootstrap 95% interval "
             f"(seed {spec.seed}, 10,000 resamples). Runs per cell: {spec.runs}"
             + (f"; history study {spec.history_runs}" if spec.history_study else "") + ".", ""]
    main = [e for e in results if e["study"] == "main"]
    if main:
        lines += ["## Per configuration and method", ""]
        lines += results_table(main, "config", "configuration") + [""]
        if calibration:
            how = ("set by --pomcp-simulations" if spec.pomcp_simulations is not None
                   else "calibrated to the POMDP's median planning time per step, see calibration.json")
            lines += [f"Simulations per step of {m} ({how}): "
                      + ", ".join(f"T={h}: {n}" for h, n in sorted(per.items())) + ""
                      for m, per in calibration.items()] + [""]
    rew = [e for e in results if e["study"] == "rewards"]
    if rew:
        lines += ["## Reward scenarios (all configurations pooled)", ""]
        lines += results_table(rew, "scenario", "scenario") + [""]
    hist = [e for e in results if e["study"] == "history"]
    if hist:
        lines += [f"## History study ({hist[0]['config']})", ""]
        lines += results_table(hist, "config", "configuration") + [""]
    lines += _behaviour_markdown(list(behaviour_items))
    lines += _claims_markdown(list(claim_items))
    return "\n".join(lines)


def plot(results: list[dict], out: Path) -> list[Path]:
    """The paper's figures as PNGs: mean and 95% interval per configuration and method; per
    reward scenario; the history study."""
    written = []
    main = [e for e in results if e["study"] == "main"]
    if main:
        written.append(errorbar_figure(main, "config", "Simulated dynamics: heuristics, POMDP (policy graph), POMCP",
                                       out / "configs.png", max(6.0, 1.2 * len({e["config"] for e in main}) + 2)))
    rew = [e for e in results if e["study"] == "rewards"]
    if rew:
        written.append(errorbar_figure(rew, "scenario", "Reward scenarios (all configurations pooled)",
                                       out / "reward-scenarios.png", 9.0))
    hist = [e for e in results if e["study"] == "history"]
    if hist:
        written.append(errorbar_figure(hist, "config", f"History study ({hist[0]['runs']} runs)",
                                       out / "history-study.png", 4.5))
    return written


def write(studies: dict[str, list[Group]], store: RunStore, spec: ExperimentSpec, calibration: dict[str, dict[int, int]] | None,
          *, ran: int, wall_s: float, log: Callable[[str], None] = lambda s: None) -> dict:
    """results.md, the figures and results.json from the store; returns the JSON object."""
    task_keys = {t.key() for gs in studies.values() for g in gs for t in g.tasks}
    results = summarise(studies, store, spec.seed)
    claim_items = claims(studies, store, spec)
    behaviour_items = behaviour(studies, store)
    md = markdown(results, spec, calibration, claim_items, behaviour_items)
    write_atomic(spec.out / "results.md", md + "\n", what="the results")
    plots = plot(results, spec.out)
    obj = {
        "results": [{k: e[k] for k in ("config", "method", "horizon", "runs", "mean", "ci_low", "ci_high",
                                       "study", "scenario")} for e in results],
        "wall_s": wall_s,
        "tasks": len(task_keys), "ran": ran, "reused": len(task_keys) - ran,
        "seed": spec.seed, "out": str(spec.out),
        "files": [str(spec.out / n) for n in ("runs.csv", "timings.csv", "results.md", "results.json")]
                 + [str(p) for p in plots],
        "pomcp_simulations": {m: {str(h): n for h, n in per.items()} for m, per in (calibration or {}).items()},
        "claims": claim_items,
        "behaviour": behaviour_items,
        "warnings": [],
    }
    if spec.params_file is not None:
        obj["params_file"] = spec.params_file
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
    write_atomic(spec.out / "results.json", json.dumps(obj, indent=2) + "\n", what="the results")
    return obj
