"""Estimating the model's parameters from trials (paper section 4.2, "Estimating initial
parameters"): the fit, the params file, the report and the figures. The Drake trials run in
sessions/calibrate.py; this module reads their rows and imports no Drake.

Three families of Bernoulli trials, each against the target cup's occlusion ratio r as
perception measures it (the ratio the planner uses):

- `grasp`: LIFT of the target; success = the hand held it (theta_grasp: the grasp prior);
- `dirty`: a dirty target; success = perception observed it dirty (theta_dirty);
- `clean`: a clean target; success = perception observed it clean (theta_clean, the
  project's reading: P(seen clean | clean), model.md).

Each family is fitted by maximum likelihood under p(r) = clip(exp(theta_1 r + theta_2), 0, 1)
(`planning.stats.fit_link`) with percentile bootstrap 95% intervals (trials resampled), and
compared with the paper's curve: a likelihood-ratio test of the paper's theta on the same
trials (chi-square with 2 degrees of freedom).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from planning.harness.report import markdown_table, pyplot, save_figure
from planning.safeio import write_atomic
from planning.stats import bootstrap_fit, link_probability, wilson_interval
from planning.world import PARAMS_FORMAT, ModelParams

FAMILIES = {
    # name: (params field, what a success is, the paper's theta)
    "grasp": ("theta_grasp", "the hand held the target after LIFT", ModelParams().theta_grasp),
    "dirty": ("theta_dirty", "a dirty target observed dirty", ModelParams().theta_dirty),
    "clean": ("theta_clean", "a clean target observed clean", ModelParams().theta_clean),
}
KEY_COLUMNS = ["family", "trial", "seed", "noise", "generator"]
RESULT_COLUMNS = ["trial_seed", "target_dirty", "n_occluders", "scene", "perceived", "target_id", "ratio",
                  "tot", "tou", "label", "excluded", "observed", "grasp_observed", "reason", "code"]
TIMING_FIELDS = ["wall_s", "host"]
BIN_EDGES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)  # r = 0 is a bin of its own; then (0, 0.2], ..., (0.8, 1]


def used(rows: list[dict], family: str) -> tuple[np.ndarray, np.ndarray]:
    """(r, y) of a family's trials that have a label (perceived target, an attempt made)."""
    rs = [r for r in rows if r["family"] == family and r["label"] != ""]
    return (np.array([float(r["ratio"]) for r in rs]), np.array([float(r["label"]) for r in rs]))


def bins(r: np.ndarray, y: np.ndarray) -> list[dict]:
    """Empirical rates with Wilson 95% intervals: r == 0, then the (a, b] bins of BIN_EDGES."""
    out = []
    masks = [("0", r == 0)] + [(f"({a:.1f}, {b:.1f}]", (r > a) & (r <= b)) for a, b in zip(BIN_EDGES, BIN_EDGES[1:])]
    for label, m in masks:
        n, k = int(m.sum()), int(y[m].sum())
        lo, hi = wilson_interval(k, n)
        out.append({"bin": label, "n": n, "successes": k, "rate": k / n if n else float("nan"),
                    "wilson": [lo, hi], "r_mean": float(r[m].mean()) if n else float("nan")})
    return out


def _loglik(theta, r, y) -> float:
    p = np.clip(link_probability(theta, r), 1e-9, 1 - 1e-9)
    return float(np.sum(y * np.log(p) + (1 - y) * np.log1p(-p)))


def fit_family(rows: list[dict], family: str, seed: int, n_boot: int) -> dict:
    """Counts, the fit with its intervals, the bins, and the comparison with the paper's theta."""
    from scipy.stats import chi2

    fam = [r for r in rows if r["family"] == family]
    excluded: dict[str, int] = {}
    for r in fam:
        if r["label"] == "":
            reason = r["excluded"] or "unlabelled"
            excluded[reason.split(":")[0]] = excluded.get(reason.split(":")[0], 0) + 1
    r, y = used(rows, family)
    field, meaning, paper = FAMILIES[family]
    out = {"family": family, "field": field, "success": meaning, "trials": len(fam), "used": int(r.size),
           "successes": int(y.sum()), "excluded": dict(sorted(excluded.items())), "paper": list(paper),
           "bins": bins(r, y), "r_max": float(r.max()) if r.size else float("nan"),
           "r_median": float(np.median(r)) if r.size else float("nan")}
    if r.size == 0:
        return {**out, "theta": None, "ci": None}
    fit = bootstrap_fit(r, y, seed=seed, n_boot=n_boot)
    ll_fit, ll_paper = _loglik(fit["theta"], r, y), _loglik(paper, r, y)
    lr = max(0.0, 2.0 * (ll_fit - ll_paper))
    grid = np.linspace(0.0, 1.0, 51)
    curves = np.array([link_probability(t, grid) for t in fit["boot"]]) if len(fit["boot"]) else np.empty((0, 51))
    out.update({
        "theta": fit["theta"], "ci": fit["ci"], "level": fit["level"], "bootstrap": n_boot,
        "converged": fit["converged"], "loglik": ll_fit, "loglik_paper": ll_paper,
        "lr_paper": lr, "p_paper": float(chi2.sf(lr, 2)),
        "p_fit": {str(x): float(link_probability(fit["theta"], x)) for x in (0.0, 0.5, 1.0)},
        "p_paper_curve": {str(x): float(link_probability(paper, x)) for x in (0.0, 0.5, 1.0)},
        "curve": {"r": grid.tolist(), "fit": link_probability(fit["theta"], grid).tolist(),
                  "band": [np.quantile(curves, 0.025, axis=0).tolist(), np.quantile(curves, 0.975, axis=0).tolist()]
                  if len(curves) else None},
        "slope_contains_zero": bool(fit["ci"][0][0] <= 0.0 <= fit["ci"][0][1]),
        "paper_slope_inside": bool(fit["ci"][0][0] <= paper[0] <= fit["ci"][0][1]),
    })
    return out


def params_json(fits: dict[str, dict], provenance: dict) -> dict:
    """The params file: the fitted thetas under the world model's `params` field names (a
    family without usable trials is left out, so it keeps the paper's value), plus the trial
    counts, the intervals and the provenance (planning.world.PARAMS_METADATA)."""
    out: dict = {"format": PARAMS_FORMAT, "version": 1,
                 "description": "model parameters estimated by `dishbot calibrate` in the Drake world"}
    for fam, f in fits.items():
        if f.get("theta") is not None:
            out[f["field"]] = [round(v, 4) for v in f["theta"]]
    out["trials"] = {fam: {"trials": f["trials"], "used": f["used"], "successes": f["successes"],
                           "excluded": f["excluded"]} for fam, f in fits.items()}
    out["intervals"] = {f["field"]: [[round(a, 4), round(b, 4)] for a, b in f["ci"]]
                        for f in fits.values() if f.get("ci") is not None}
    if fits:
        any_fit = next(iter(fits.values()))
        out["intervals"]["level"] = any_fit.get("level", 0.95)
        out["intervals"]["method"] = f"percentile bootstrap, {any_fit.get('bootstrap', 0)} resamples of the trials"
    out["provenance"] = provenance
    return out


def _fmt_theta(t) -> str:
    return "-" if t is None else f"[{t[0]:.3f}, {t[1]:.3f}]"


def _fmt_ci(ci) -> str:
    return "-" if ci is None else f"θ1 [{ci[0][0]:.3f}, {ci[0][1]:.3f}], θ2 [{ci[1][0]:.3f}, {ci[1][1]:.3f}]"


def findings(f: dict) -> list[str]:
    """Plain sentences on what the fit says against the paper's curve (for the report)."""
    if f.get("theta") is None:
        return [f"No usable {f['family']} trials: {f['field']} keeps the paper's value."]
    out = []
    p0, p1 = f["p_fit"]["0.0"], f["p_fit"]["1.0"]
    q0, q1 = f["p_paper_curve"]["0.0"], f["p_paper_curve"]["1.0"]
    out.append(f"Fitted p(0) = {p0:.3f}, p(1) = {p1:.3f}; the paper's curve: {q0:.3f}, {q1:.3f}.")
    if f["slope_contains_zero"]:
        out.append(f"The slope's 95% interval contains 0: over these trials occlusion does not measurably change "
                   f"the rate ({f['success']}).")
    if not f["paper_slope_inside"]:
        out.append(f"The paper's slope {f['paper'][0]} is outside the interval of the slope.")
    verdict = "fits these trials significantly worse" if f["p_paper"] < 0.05 else "is compatible with these trials"
    out.append(f"The paper's curve {verdict} (likelihood ratio {f['lr_paper']:.1f}, chi-square 2 d.o.f., "
               f"p = {f['p_paper']:.3g}).")
    if f["r_max"] < 0.5:
        out.append(f"The trials reach occlusion ratios up to {f['r_max']:.2f} only: the curve beyond is extrapolated.")
    return out


def markdown(fits: dict[str, dict], settings: dict, figures: dict[str, str]) -> str:
    lines = ["# Calibration: the model's parameters estimated in the Drake world", "",
             f"Trials per family: {settings['trials']}; seed {settings['seed']}; camera noise {settings['noise']}; "
             f"scene generator {settings['generator']}. The label of a trial is what the robot could sense; the "
             "occlusion ratio is the target's ratio in the world model perception made (as the planner sees it). "
             "Fit: maximum likelihood under p(r) = clip(exp(θ1 r + θ2), 0, 1); intervals: percentile bootstrap "
             f"({settings['bootstrap']} resamples of the trials), 95%.", ""]
    pf = settings.get("perception_file")
    if pf:  # --perception FILE (the trials' `perception_sha`)
        lines += [f"Perception parameters from `{pf['path']}` (sha256 {pf['sha256'][:16]}): "
                  + ", ".join(f"{k} = {v}" for k, v in pf["params"].items()) + ".", ""]
    rows = [[fam, f["field"], f["trials"], f["used"], f["successes"],
             ", ".join(f"{k} {v}" for k, v in f["excluded"].items()) or "-",
             _fmt_theta(f.get("theta")), _fmt_ci(f.get("ci")), _fmt_theta(f["paper"])] for fam, f in fits.items()]
    lines += markdown_table(["family", "field", "trials", "used", "successes", "excluded", "θ fitted", "95% intervals",
                             "θ paper"], rows, "llrrrlrrr")
    for fam, f in fits.items():
        lines += ["", f"## {fam}: {f['success']}", ""]
        if fam in figures:
            lines += [f"![{fam}]({figures[fam]})", ""]
        lines += markdown_table(["occlusion ratio", "trials", "successes", "rate", "Wilson 95%"],
                                [[b["bin"], b["n"], b["successes"], "-" if not b["n"] else f"{b['rate']:.3f}",
                                  "-" if not b["n"] else f"[{b['wilson'][0]:.3f}, {b['wilson'][1]:.3f}]"]
                                 for b in f["bins"]], "lrrrr")
        lines += [""] + [f"- {s}" for s in findings(f)]
    return "\n".join(lines) + "\n"


def figure(f: dict, path: Path) -> Path:
    """Binned empirical rates with Wilson intervals, the fitted curve with its bootstrap band,
    the paper's curve, and the trials themselves as ticks at 0 and 1."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    grid = np.linspace(0, 1, 101)
    ax.plot(grid, link_probability(f["paper"], grid), "--", color="tab:red",
            label=f"paper: θ = ({f['paper'][0]}, {f['paper'][1]})")
    if f.get("theta") is not None:
        c = f["curve"]
        ax.plot(c["r"], c["fit"], "-", color="tab:blue",
                label=f"fitted: θ = ({f['theta'][0]:.3f}, {f['theta'][1]:.3f})")
        if c["band"]:
            ax.fill_between(c["r"], c["band"][0], c["band"][1], color="tab:blue", alpha=0.15,
                            label="fit, bootstrap 95% band")
    b = [x for x in f["bins"] if x["n"]]
    if b:
        xs = [x["r_mean"] for x in b]
        ys = [x["rate"] for x in b]
        ax.errorbar(xs, ys, yerr=[[y - x["wilson"][0] for x, y in zip(b, ys)], [x["wilson"][1] - y for x, y in zip(b, ys)]],
                    fmt="o", color="black", capsize=3, label="trials, binned (Wilson 95%)")
        for x, y in zip(b, ys):
            ax.annotate(str(x["n"]), (x["r_mean"], y), textcoords="offset points", xytext=(5, 5), fontsize=7)
    if f["used"] and f["r_max"] < 1.0:
        ax.axvspan(f["r_max"], 1.02, color="0.5", alpha=0.08, label="beyond the trials' ratios")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("occlusion ratio r (perceived)")
    ax.set_ylabel("P(" + f["success"] + ")")
    ax.set_title(f"{f['family']}: {f['used']} trials")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def write(rows: list[dict], out: Path, families: list[str], settings: dict, provenance: dict) -> dict:
    """params.json, report.md, <family>.png and results.json in `out`; returns the results object."""
    fits = {fam: fit_family(rows, fam, settings["seed"], settings["bootstrap"]) for fam in families}
    figures = {fam: figure(f, out / f"{fam}.png").name for fam, f in fits.items()}
    params = params_json(fits, provenance)
    write_atomic(out / "params.json", json.dumps(params, indent=2) + "\n", what="the parameters")
    write_atomic(out / "report.md", markdown(fits, settings, figures), what="the report")
    for f in fits.values():
        f.pop("curve", None)
    obj = {"calibration": fits,
           "params": {k: params[k] for k in (f["field"] for f in fits.values()) if k in params},
           "settings": settings, "provenance": provenance,
           "files": {"params": str(out / "params.json"), "report": str(out / "report.md"),
                     "runs": str(out / "runs.csv"), "figures": [str(out / n) for n in figures.values()]}}
    write_atomic(out / "results.json", json.dumps(_finite(obj), indent=2, sort_keys=True) + "\n", what="the results")
    return obj


def _finite(x):
    """NaN -> None, recursively (strict JSON)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x
