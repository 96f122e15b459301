"""The particle method's gap to the optimum on the tiny worlds over seeds (docs/planner.md,
"Exactness on tiny worlds"): the statistic behind the table; tests/test_pgi.py keeps one seed
of each case as a correctness test.

    .venv/bin/python -m scripts.pgi_gaps                 # the table: 5 seeds, T = 2, 3, W = 3, 5, 7
    .venv/bin/python -m scripts.pgi_gaps --seeds 1 --widths 7

Gap = optimum (`exact.solve`) - the exact value of the planner's graph (`PolicyGraph.exact_value`);
particles 500 at W = 3, 1000 otherwise. The worlds are tests/test_pgi.py's `TINY`.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from planning import exact
from planning.particle_planner import ParticlePolicyGraphPlanner


def gap(world, horizon: int, width: int, particles: int, seed: int, optimum: float) -> float:
    p = ParticlePolicyGraphPlanner(horizon=horizon, width=width, particles=particles)
    p.reset(world, seed)
    return optimum - p.choose().graph.exact_value(world)


def main(argv=None) -> int:
    from tests.test_pgi import TINY

    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("--seeds", type=int, default=5)
    a.add_argument("--horizons", default="2,3")
    a.add_argument("--widths", default="3,5,7")
    args = a.parse_args(argv)
    print("| world | T | W | particles | optimum | mean gap | max gap | gaps |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in ("worked-example", "dirty-pair", "three-cups"):
        w = TINY[name]()
        for T in map(int, args.horizons.split(",")):
            opt = exact.solve(w, T).value
            for W in map(int, args.widths.split(",")):
                P = 500 if W == 3 else 1000
                g = np.array([gap(w, T, W, P, s, opt) for s in range(args.seeds)])
                print(f"| {name} | {T} | {W} | {P} | {opt:+.3f} | {g.mean():.3f} | {g.max():.3f} | "
                      + " ".join(f"{x + 0.0:.3f}" for x in g) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
