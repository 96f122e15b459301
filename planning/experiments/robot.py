"""The robot experiment's analysis (paper section 4.2): "Simple" against POMDP planning per
scene, from the run store's rows (the Drake episodes run in sessions/experiment_robot.py).

Per set of model parameters ("theta": the paper's or a --params file) and scene: each
method's mean reward with its percentile bootstrap 95% interval, the paired difference
POMDP - Simple (run r of both methods meets the same world: the same seed), the two-sided
Mann-Whitney U test (the paper's), the Wilcoxon signed-rank test of the paired runs (the
design here pairs them), and the paper's means beside them; the same over all scenes; the
planning time per step; with several theta sets, each method under one set against the
other on the same runs. No Drake here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planning.harness.report import markdown_table, pyplot, save_figure
from planning.stats import bootstrap_ci, mann_whitney, paired_compare, wilcoxon_paired

# The paper's per-scene means (model.md): Simple vs POMDP, 5 runs each; Mann-Whitney U p = 0.00059.
PAPER_MEANS = {1: (-9.1, 11.6), 2: (-15.0, -4.0), 3: (0.0, 2.6), 4: (-10.0, -1.7)}
PAPER_P_VALUE = 0.00059
PAPER_PLAN_S = {"simple": 0.002, "pomdp": 2.6}
METHOD_NAMES = {"simple": "Simple", "pomdp": "POMDP"}


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if not r.get("error")]


def _rewards(rows, theta, method, scene=None) -> dict[tuple, float]:
    """(scene, run) -> reward of one method under one theta set."""
    return {(int(r["scene"]), int(r["run"])): float(r["total_reward"]) for r in _ok(rows)
            if r["theta"] == theta and r["method"] == method and (scene is None or int(r["scene"]) == scene)}


def _summary(values, seed: int) -> dict:
    mean, lo, hi = bootstrap_ci(list(values), seed=seed)
    return {"runs": len(values), "mean": mean, "ci_low": lo, "ci_high": hi, "rewards": list(values)}


def _cell(simple: dict, pomdp: dict, seed: int) -> dict:
    s = [simple[k] for k in sorted(simple)]
    p = [pomdp[k] for k in sorted(pomdp)]
    d = paired_compare(pomdp, simple, seed)
    return {"simple": _summary(s, seed), "pomdp": _summary(p, seed),
            "diff": {"runs": d["runs"], "mean": d["diff"][0], "ci_low": d["diff"][1], "ci_high": d["diff"][2]},
            "mann_whitney": mann_whitney(p, s), "wilcoxon": wilcoxon_paired(pomdp, simple)}


def analyse(rows: list[dict], scenes: list[int], thetas: list[str], seed: int = 0,
            timings: list[dict] = ()) -> dict:
    """The analysis of the runs' rows (see the module docstring); `timings` rows give the
    planning time per step (`plan_s_per_step`, space-separated seconds)."""
    out = {"thetas": {}, "failed_runs": [], "plan_time_per_step": {}}
    for theta in thetas:
        table = []
        for scene in scenes:
            c = _cell(_rewards(rows, theta, "simple", scene), _rewards(rows, theta, "pomdp", scene), seed)
            paper = PAPER_MEANS.get(scene)
            table.append({"scene": scene, **c, "paper_simple": paper[0] if paper else None,
                          "paper_pomdp": paper[1] if paper else None})
        overall = _cell(_rewards(rows, theta, "simple"), _rewards(rows, theta, "pomdp"), seed)
        out["thetas"][theta] = {"table": table, "overall": {**overall, "paper_p_value": PAPER_P_VALUE}}
    if len(thetas) > 1:
        base = thetas[0]
        out["theta_comparison"] = [
            {"method": m, "a": other, "b": base, **_compare(_rewards(rows, other, m), _rewards(rows, base, m), seed)}
            for other in thetas[1:] for m in METHOD_NAMES]
    for m in METHOD_NAMES:
        steps = [float(x) for t in timings if t["method"] == m for x in t["plan_s_per_step"].split()]
        out["plan_time_per_step"][m] = {
            "mean_s": float(np.mean(steps)) if steps else float("nan"),
            "median_s": float(np.median(steps)) if steps else float("nan"),
            "max_s": float(np.max(steps)) if steps else float("nan"),
            "steps": len(steps), "paper_s": PAPER_PLAN_S[m]}
    out["failed_runs"] = [{k: r[k] for k in ("scene", "run", "theta", "method", "session", "error")}
                          for r in rows if r.get("error")]
    return out


def _compare(a: dict, b: dict, seed: int) -> dict:
    c = paired_compare(a, b, seed)
    return {"runs": c["runs"], "mean_a": c["a"][0], "mean_b": c["b"][0],
            "diff": {"mean": c["diff"][0], "ci_low": c["diff"][1], "ci_high": c["diff"][2]}}


def _ci(e: dict, digits: int = 1) -> str:
    if not e.get("runs"):
        return "-"
    return f"{e['mean']:.{digits}f} [{e['ci_low']:.{digits}f}, {e['ci_high']:.{digits}f}]"


def _p(mw: dict) -> str:
    p = mw.get("p_value")
    return "-" if p is None or p != p else f"{p:.3g}"


def _num(x, digits: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and x != x) else f"{x:.{digits}f}"


def _ms(x) -> str:
    return _num(None if x is None else x * 1000)


def theta_markdown(theta: str, a: dict) -> list[str]:
    """The per-scene table of one theta set."""
    rows = []
    for row in a["table"]:
        rows.append([f"#{row['scene']}", _ci(row["simple"]), _ci(row["pomdp"]), _ci(row["diff"]),
                     _p(row["mann_whitney"]), _p(row["wilcoxon"]), f"{row['simple']['runs']} / {row['pomdp']['runs']}",
                     _num(row["paper_simple"]), _num(row["paper_pomdp"])])
    o = a["overall"]
    rows.append(["all", _ci(o["simple"], 2), _ci(o["pomdp"], 2), _ci(o["diff"], 2), _p(o["mann_whitney"]),
                 _p(o["wilcoxon"]), f"{o['simple']['runs']} / {o['pomdp']['runs']}", "", ""])
    lines = [f"### Model parameters: {theta}", ""]
    lines += markdown_table(["scene", "Simple (here)", "POMDP (here)", "POMDP - Simple (paired)",
                             "Mann-Whitney p", "Wilcoxon p (paired)", "runs S / P", "Simple (paper)",
                             "POMDP (paper)"], rows, "lrrrrrrrr")
    mw = o["mann_whitney"]
    lines += ["", f"Over all scenes: Mann-Whitney U = {_num(mw['u'])}, two-sided p = {_p(mw)} "
                  f"(P(POMDP run > Simple run) = {_num(mw['p_superiority'], 2)}; paper: p = {PAPER_P_VALUE}). "
                  f"Paired (run r of both methods met the same world): Wilcoxon signed-rank p = {_p(o['wilcoxon'])}, "
                  f"POMDP ahead in {o['wilcoxon']['positive']} of the {o['wilcoxon']['nonzero']} pairs that differ "
                  f"({o['wilcoxon']['pairs']} pairs).", ""]
    return lines


def markdown(analysis: dict, settings: dict) -> str:
    lines = ["# Robot experiment in the Drake world (paper section 4.2)", "",
             f"Scenes {', '.join(f'robot-{s}' for s in settings['scenes'])}; {settings['runs']} runs per scene, "
             f"method and theta set; {settings['steps']} steps; Simple = `{settings['simple']}`, POMDP T = "
             f"{settings['horizon']}; seed {settings['seed']}. Means with percentile bootstrap 95% intervals "
             "(10,000 resamples); the paired difference pairs run r of both methods (the same world).", ""]
    pf = settings.get("perception_file")
    if pf:  # --perception FILE (the runs' `perception_sha`)
        lines += [f"Perception parameters from `{pf['path']}` (sha256 {pf['sha256'][:16]}): "
                  + ", ".join(f"{k} = {v}" for k, v in pf["params"].items()) + ".", ""]
    for theta, a in analysis["thetas"].items():
        lines += theta_markdown(theta, a)
    if analysis.get("theta_comparison"):
        lines += ["### One theta set against the other (same runs)", ""]
        lines += markdown_table(
            ["method", "A", "B", "runs", "mean A", "mean B", "A - B (paired)"],
            [[METHOD_NAMES[c["method"]], c["a"], c["b"], c["runs"], _num(c["mean_a"], 2), _num(c["mean_b"], 2),
              _ci({"runs": c["runs"], **c["diff"]}, 2)] for c in analysis["theta_comparison"]], "lllrrrr")
        lines.append("")
    pt = analysis["plan_time_per_step"]
    lines.append("Planning time per step (planner.choose + update): " + "; ".join(
        f"{METHOD_NAMES[m]}: mean {_ms(v['mean_s'])} ms, median {_ms(v['median_s'])} ms, "
        f"max {_ms(v['max_s'])} ms (paper {v['paper_s'] * 1000:g} ms)" for m, v in pt.items()) + ".")
    if analysis["failed_runs"]:
        lines += ["", f"{len(analysis['failed_runs'])} runs stopped with an error and are left out "
                      "(a rerun with the same --out retries them):"]
        lines += [f"- scene {f['scene']} run {f['run']} {f['theta']} {f['method']}: {f['error']} ({f['session']})"
                  for f in analysis["failed_runs"]]
    return "\n".join(lines) + "\n"


def box_plot(rows: list[dict], scenes: list[int], thetas: list[str], path: Path, title: str) -> Path:
    """The paper's box plot: reward per method over all scenes, and per scene, per theta set."""
    plt = pyplot()
    rows = _ok(rows)
    n = len(thetas)
    fig, axes = plt.subplots(n, 2, figsize=(10, 4.0 * n), gridspec_kw={"width_ratios": [1, 2.2]}, squeeze=False)
    for (ax_all, ax_scene), theta in zip(axes, thetas):
        data = [list(_rewards(rows, theta, m).values()) for m in METHOD_NAMES]
        ax_all.boxplot(data, tick_labels=["Simple", "POMDP planning"])
        ax_all.set_ylabel("reward over the episode")
        ax_all.set_title(f"all scenes ({theta})")
        positions, values, labels = [], [], []
        for k, scene in enumerate(scenes):
            for j, m in enumerate(METHOD_NAMES):
                positions.append(3 * k + j + 1)
                values.append(list(_rewards(rows, theta, m, scene).values()))
                labels.append(f"#{scene}\n{'S' if m == 'simple' else 'P'}")
        ax_scene.boxplot(values, positions=positions, tick_labels=labels)
        ax_scene.set_title(f"per scene (S = Simple, P = POMDP; {theta})")
        for k, scene in enumerate(scenes):
            if scene in PAPER_MEANS:  # the paper's means as crosses
                ax_scene.plot([3 * k + 1, 3 * k + 2], PAPER_MEANS[scene], "x", color="tab:red",
                              label="paper's mean" if k == 0 else None)
        if any(s in PAPER_MEANS for s in scenes):
            ax_scene.legend(fontsize=8, loc="lower right")
        for ax in (ax_all, ax_scene):
            ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
            ax.grid(axis="y", color="0.9")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
