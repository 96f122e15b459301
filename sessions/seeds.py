"""How a run's seed is split: `child_seeds(seed) -> (environment seed, planner seed)`.

The run's seed S is split with `numpy.random.SeedSequence(S).spawn(2)`. The environment seed
depends only on S, so two planners run with the same S meet the same world (common random
numbers in the experiments). Its own module so that `sessions.episode` and `sessions.setup`
(which builds episodes) both use it without importing each other.
"""

from __future__ import annotations

import numpy as np

from planning.errors import UsageError


def child_seeds(seed: int) -> tuple[int, int]:
    """(environment seed, planner seed) for the run seed `seed`."""
    if seed < 0:
        raise UsageError(f"--seed must be 0 or more (got {seed})")
    env_ss, planner_ss = np.random.SeedSequence(int(seed)).spawn(2)
    return int(env_ss.generate_state(1)[0]), int(planner_ss.generate_state(1)[0])
