"""`dishbot bench optimality`'s measurement for several search variants (issue 16's ablation):

    .venv/bin/python scripts/optimality_variants.py old,new,new-iid --worlds 10 --seeds 2 \
        --out docs/search-ablation/optimality.json

The variants are planner keyword arguments (see VARIANTS); the bench plans the FIRST decision
only, so variants that differ only in the online steps have the numbers of their first plan.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planning.optimality import measure

OLD = dict(sampling="iid", eval_particles=0, alternatives=0, chains=1, final_particles=0)
NEW = dict(sampling="stratified", eval_particles=1000, alternatives=3, chains=2, final_particles=0)
VARIANTS = {"old": OLD, "new": NEW, "new-iid": {**NEW, "sampling": "iid"}, "new-1chain": {**NEW, "chains": 1},
            "new-noalt": {**NEW, "alternatives": 0}, "new-noeval": {**NEW, "eval_particles": 0},
            "defaults": {}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("variants")
    p.add_argument("--worlds", type=int, default=10)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    out = json.loads(args.out.read_text()) if args.out.exists() else {}
    for name in args.variants.split(","):
        if name not in VARIANTS:
            print(f"unknown variant {name!r} (choose from {', '.join(VARIANTS)})", file=sys.stderr)
            return 2
        r = measure(worlds=args.worlds, seeds=args.seeds, workers=args.workers, params=VARIANTS[name])
        out[name] = {k: v for k, v in r.items() if k != "plans"}
        print(f"| {name} | " + " | ".join(f"{p['mean_gap']:.3f} / {p['max_gap']:.2f}" for p in r["per_horizon"])
              + f" | {100 * r['first_action_optimal']:.1f} % |", flush=True)
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
