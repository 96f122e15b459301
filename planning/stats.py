"""Statistics for experiment reports: the bootstrap confidence interval of a mean."""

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
