"""How seeds are split and derived: one home for every formula (numpy's `SeedSequence`).

- `split_seed(*entropy) -> (a, b)`: the two children of `SeedSequence(entropy).spawn(2)`,
  each as its first 32-bit word. The run seeds below are this split; so are the
  calibration trial's (scene seed, world seed) (sessions/calibrate.py).
- `child_seeds(S)`: a session's (environment seed, planner seed), `split_seed(S)`
  (`dishbot run`, `replay --verify`, the console, the Drake experiments).
- `run_seeds(S, r)`: run r of a simulated experiment seeded S, `split_seed(S, r)`
  (`dishbot simulate`, `experiment simulated`, the benches, the particle curve).
- `derive_seed(*entropy)`: one 32-bit seed of `SeedSequence(entropy)` (a replan's planner
  seed); `session_seed(*entropy)`: the same below 2**31 (a robot experiment's or a belief
  corpus's session seed of one run).

The environment seed depends only on the run's seed (and run index), never on the planner,
so two planners run with the same seed meet the same world (common random numbers).
"""

from __future__ import annotations

import numpy as np

from planning.errors import UsageError


def split_seed(*entropy: int) -> tuple[int, int]:
    """The two child seeds of `SeedSequence(entropy)` (first 32-bit word of each child)."""
    a, b = np.random.SeedSequence([int(e) for e in entropy]).spawn(2)
    return int(a.generate_state(1)[0]), int(b.generate_state(1)[0])


def derive_seed(*entropy: int) -> int:
    """One 32-bit seed fixed by `entropy`."""
    return int(np.random.SeedSequence([int(e) for e in entropy]).generate_state(1)[0])


def session_seed(*entropy: int) -> int:
    """One seed below 2**31 fixed by `entropy` (a session seed that any tool accepts)."""
    return derive_seed(*entropy) % 2**31


def child_seeds(seed: int) -> tuple[int, int]:
    """(environment seed, planner seed) for the run seed `seed`."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UsageError(f"the seed must be a whole number >= 0 (got {seed!r})")
    return split_seed(seed)


def run_seeds(seed: int, run: int) -> tuple[int, int]:
    """(environment seed, planner seed) of run number `run` of an experiment seeded `seed`."""
    return split_seed(seed, run)
