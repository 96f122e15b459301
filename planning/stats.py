"""Statistics for the experiments: bootstrap intervals (of single values and of clusters), paired comparisons, the Mann-Whitney
U test, the Wilcoxon signed-rank test of paired runs, Wilson intervals of rates, and the maximum-likelihood fit of the model's
probability link p(r) = clip(exp(theta_1 r + theta_2), 0, 1) with bootstrap intervals.

Everything is deterministic for a seed (`numpy.random.default_rng(seed)`).
"""

from __future__ import annotations

import numpy as np


def bootstrap_ci(values, seed: int = 0, n_boot: int = 10_000, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high): the percentile bootstrap interval of the mean, deterministic for a seed."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return (float("nan"),) * 3
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(x.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def cluster_bootstrap_ci(values, clusters, seed: int = 0, n_boot: int = 10_000,
                         level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of the mean of `values` with the bootstrap resampling whole clusters
    (`clusters[i]` is the cluster of `values[i]`): the interval to use when values share their
    random numbers in groups, e.g. run r of every configuration of an experiment faces the same
    seeds (`planning.seeds.run_seeds`), so the runs, not the run-configuration pairs, are the
    independent draws. With one value per cluster it is `bootstrap_ci`'s resampling."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return (float("nan"),) * 3
    _, inverse = np.unique(np.asarray(clusters), return_inverse=True)
    sums = np.bincount(inverse, weights=x)
    counts = np.bincount(inverse).astype(float)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, sums.size, size=(n_boot, sums.size))
    means = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    a = (1.0 - level) / 2.0
    return float(x.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def paired_compare(a: dict, b: dict, seed: int, cluster=None) -> dict:
    """A against B on the keys both have: each mean with its bootstrap interval, whether the
    intervals overlap, and the paired bootstrap interval of the mean difference A - B (for
    runs that share their random truth: common random numbers). `cluster(key)`: the keys
    that share random numbers beyond the pairing (run r of every configuration) are resampled
    together (`cluster_bootstrap_ci`); None: every key is its own draw."""
    keys = sorted(set(a) & set(b))
    xa, xb = [a[k] for k in keys], [b[k] for k in keys]
    if cluster is None:
        def ci(v):
            return bootstrap_ci(v, seed=seed)
    else:
        groups = [cluster(k) for k in keys]

        def ci(v):
            return cluster_bootstrap_ci(v, groups, seed=seed)
    ma, mb = ci(xa), ci(xb)
    d = ci([x - y for x, y in zip(xa, xb)])
    return {"runs": len(keys), "a": ma, "b": mb, "diff": d,
            "overlap": not (ma[1] > mb[2] or mb[1] > ma[2])}


def mann_whitney(a, b) -> dict:
    """Two-sided Mann-Whitney U test of sample A against sample B (scipy; the normal
    approximation with the tie correction when there are ties). `u` is A's statistic and
    `p_superiority` = U / (n_A n_B), the probability that a run of A beats one of B (ties
    count half). With no variation at all (every value equal) p is 1."""
    from scipy.stats import mannwhitneyu

    a, b = [float(x) for x in a], [float(x) for x in b]
    out = {"n_a": len(a), "n_b": len(b), "u": float("nan"), "p_value": float("nan"),
           "p_superiority": float("nan"), "alternative": "two-sided"}
    if not a or not b:
        return out
    if len(set(a) | set(b)) == 1:
        u = len(a) * len(b) / 2.0
        return {**out, "u": u, "p_value": 1.0, "p_superiority": 0.5}
    test = mannwhitneyu(a, b, alternative="two-sided")
    u = float(test.statistic)
    return {**out, "u": u, "p_value": float(test.pvalue), "p_superiority": u / (len(a) * len(b))}


def wilcoxon_paired(a: dict, b: dict) -> dict:
    """Two-sided Wilcoxon signed-rank test of the paired differences A - B on the keys both
    have (runs that met the same world; scipy, zero differences dropped as Wilcoxon did, the
    normal approximation with the tie correction when there are ties or zeros). With every
    difference zero p is 1. `nonzero` counts the pairs that differ, `positive` those where A won."""
    from scipy.stats import wilcoxon

    keys = sorted(set(a) & set(b))
    d = np.array([float(a[k]) - float(b[k]) for k in keys])
    nz = d[d != 0.0]
    out = {"pairs": len(keys), "nonzero": int(nz.size), "positive": int((nz > 0).sum()),
           "statistic": float("nan"), "p_value": float("nan"), "alternative": "two-sided"}
    if not keys:
        return out
    if nz.size == 0:
        return {**out, "statistic": 0.0, "p_value": 1.0}
    test = wilcoxon(nz, alternative="two-sided", method="approx" if nz.size > 25 or
                    len(set(np.abs(nz))) < nz.size else "exact")
    return {**out, "statistic": float(test.statistic), "p_value": float(test.pvalue)}


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate (scipy's `binomtest`); (nan, nan) if n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


# ---- the model's link: p(r) = clip(exp(theta_1 r + theta_2), 0, 1) -------------------------

THETA_BOUNDS = ((-10.0, 10.0), (-10.0, 0.0))  # theta_2 <= 0: p(0) <= 1
_EPS = 1e-9
_RIDGE = 1e-6  # on theta_1: picks theta_1 = 0 where the likelihood is flat (all successes), else negligible


def link_probability(theta, r) -> np.ndarray:
    """The model's probability at occlusion ratios r (planning.model's _exp_prob)."""
    return np.clip(np.exp(theta[0] * np.asarray(r, dtype=float) + theta[1]), 0.0, 1.0)


def _neg_loglik(theta, r, y) -> tuple[float, np.ndarray]:
    """The negative log-likelihood and its gradient (zero where the probability is clipped)."""
    p = np.exp(np.minimum(theta[0] * r + theta[1], 0.0))
    clipped = (p < _EPS) | (p > 1.0 - _EPS)
    p = np.clip(p, _EPS, 1.0 - _EPS)
    nll = -float(np.sum(y * np.log(p) + (1.0 - y) * np.log1p(-p))) + _RIDGE * theta[0] ** 2
    g = np.where(clipped, 0.0, (1.0 - y) * p / (1.0 - p) - y)  # d nll / d (theta_1 r + theta_2)
    return nll, np.array([float(np.dot(g, r)) + 2.0 * _RIDGE * theta[0], float(g.sum())])


def _starts(y) -> list[tuple[float, float]]:
    """Starting points inside the unclipped region: the constant model at the overall rate,
    and falling curves through it."""
    base = float(np.log(np.clip(np.mean(y), 0.02, 0.98)))
    return [(0.0, base), (-1.0, min(base + 0.5, -1e-3)), (-3.0, min(base + 1.5, -1e-3))]


def fit_link(r, y, start=None) -> dict:
    """Maximum-likelihood (theta_1, theta_2) of Bernoulli outcomes y at ratios r under
    p = clip(exp(theta_1 r + theta_2), 0, 1), with scipy.optimize (TNC, the analytic
    gradient, bounded by THETA_BOUNDS; from a few starting points, or from `start`, the best
    kept).

    Probabilities are kept within [1e-9, 1 - 1e-9] in the likelihood, so an outcome the
    clipped curve calls impossible costs a large but finite penalty. Where the data do not
    identify the slope (every outcome a success: any theta_1 >= 0 with theta_2 = 0 fits), a
    ridge of 1e-6 theta_1^2 picks theta_1 = 0; elsewhere it moves nothing visible."""
    from scipy.optimize import minimize

    r = np.asarray(r, dtype=float)
    y = np.asarray(y, dtype=float)
    if r.size == 0:
        return {"theta": [float("nan"), float("nan")], "loglik": float("nan"), "n": 0, "successes": 0,
                "converged": False}
    best = None
    for s in ([start] if start is not None else _starts(y)):
        res = minimize(_neg_loglik, np.asarray(s, dtype=float), args=(r, y), method="TNC", jac=True,
                       bounds=THETA_BOUNDS)
        if best is None or res.fun < best.fun - 1e-12:
            best = res
    return {"theta": [float(best.x[0]), float(best.x[1])], "loglik": -float(_neg_loglik(best.x, r, y)[0] - _RIDGE * best.x[0] ** 2), "n": int(r.size),
            "successes": int(y.sum()), "converged": bool(best.success)}


def bootstrap_fit(r, y, seed: int = 0, n_boot: int = 1000, level: float = 0.95) -> dict:
    """`fit_link` with percentile bootstrap intervals (trials resampled with replacement).

    Returns the fit plus `ci` ([[low, high] for theta_1, for theta_2]), `boot` (the
    resampled thetas, n_boot x 2) and `level`."""
    r = np.asarray(r, dtype=float)
    y = np.asarray(y, dtype=float)
    fit = fit_link(r, y)
    if r.size == 0:
        return {**fit, "ci": [[float("nan")] * 2] * 2, "boot": np.empty((0, 2)), "level": level}
    rng = np.random.default_rng(seed)
    boot = np.empty((n_boot, 2))
    for i in range(n_boot):
        idx = rng.integers(0, r.size, r.size)
        boot[i] = fit_link(r[idx], y[idx], start=fit["theta"])["theta"]
    a = (1.0 - level) / 2.0
    ci = [[float(np.quantile(boot[:, j], a)), float(np.quantile(boot[:, j], 1.0 - a))] for j in range(2)]
    return {**fit, "ci": ci, "boot": boot, "level": level}
