"""Replan the plans a `dishbot bench optimality` run missed (and a sample of those it got right)
with variant planner parameters: a cheap check of a search change before the full bench (issue 16).

    .venv/bin/python scripts/optimality_misses.py --variants defaults,'{"final_particles": 0}' \
        --json docs/search-ablation/planner-optimality-iid.json --correct 48 --workers 2

A variant is `defaults` or a JSON object of `PolicyGraphPlanner` keyword arguments. For each
variant: how many of the missed plans now pick an optimal first action, how many of the sampled
correct ones still do, and the mean gap of both groups per horizon (the sample of correct plans
is evenly spread over the run's correct plans, in the order of the JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def replan(task: tuple[dict, dict]) -> dict:
    from planning.optimality import _solve_task, bench_worlds

    plan, params = task
    seed, i = plan["world"].split("-")[1:]
    world = bench_worlds(int(i) + 1, int(seed))[int(i)]
    return _solve_task({"world": world.to_json(), "name": world.name, "horizon": plan["horizon"],
                        "seeds": [plan["seed"]], "params": params})[0]


def tag(r: dict) -> str:
    return f"{r['world']}@T{r['horizon']}s{r['seed']}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variants", default="defaults")
    p.add_argument("--json", type=Path, default=Path("docs/planner-optimality.json"), help="a bench run with every plan")
    p.add_argument("--correct", type=int, default=48, help="correct plans to replan as a regression check")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    plans = json.loads(args.json.read_text())["plans"]
    missed = [r for r in plans if not r["first_action_optimal"]]
    good = [r for r in plans if r["first_action_optimal"]]
    sample = [good[int(k)] for k in np.linspace(0, len(good) - 1, min(args.correct, len(good)))]
    variants = []
    for v in args.variants.split(";") if ";" in args.variants else [args.variants]:
        for part in ([v] if v.strip().startswith("{") else v.split(",")):
            variants.append((part, {} if part == "defaults" else json.loads(part)))
    print(f"{len(missed)} missed plans, {len(sample)} of {len(good)} correct ones replanned", flush=True)
    with ProcessPoolExecutor(args.workers) as pool:
        for name, params in variants:
            rows = list(pool.map(replan, [(r, params) for r in missed + sample], chunksize=1))
            a, b = rows[: len(missed)], rows[len(missed):]
            fixed = sum(r["first_action_optimal"] for r in a)
            kept = sum(r["first_action_optimal"] for r in b)
            gaps = " ".join(f"T{T}: {np.mean([r['gap'] for r in a if r['horizon'] == T] or [0]):.3f}/"
                            f"{np.mean([r['gap'] for r in b if r['horizon'] == T] or [0]):.3f}" for T in (1, 2, 3, 4))
            print(f"{name}: missed now optimal {fixed}/{len(a)}, correct still optimal {kept}/{len(b)}, "
                  f"net {fixed - (len(b) - kept):+d}; mean gap missed/correct {gaps}; "
                  f"still missed: {' '.join(tag(r) for r in a if not r['first_action_optimal'])}; "
                  f"newly missed: {' '.join(tag(r) for r in b if not r['first_action_optimal'])}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
