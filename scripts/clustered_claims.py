"""The pooled comparisons of a stored section 4.1 experiment, with intervals clustered by run.

    python -m scripts.clustered_claims [docs/experiments-simulated/runs.csv]

Run r of every configuration and reward scenario faces the same seeds
(`planning.seeds.run_seeds`), so pooled over the ten configurations the 100 runs, not the
1,000 run-configuration pairs, are the independent draws. This prints, for each pooled
comparison of the report (planning/experiments/simulated_report.py, which clusters since
2026-12-24), the paired difference with the plain bootstrap interval and with the interval
that resamples whole runs (`planning.stats.cluster_bootstrap_ci`), from the stored rows alone
(no episode is run). Numbers: docs/experiments-simulated.md.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAIN = "wash_clean=-10 lift=-0.5"   # the paper's rewards: the main study's scenario


def main(argv: list[str]) -> int:
    from planning.stats import paired_compare

    path = Path(argv[0]) if argv else ROOT / "docs/experiments-simulated/runs.csv"
    rows = list(csv.DictReader(open(path)))
    main_runs = len({r["run"] for r in rows if r["method"] == "pomdp" and r["scenario"] == MAIN
                     and r["horizon"] == "3" and r["config"] != "sim-3"})

    def rewards(method, horizon, scenario=MAIN):
        return {(r["config"], r["scenario"], int(r["run"])): float(r["total_reward"]) for r in rows
                if r["method"] == method and r["horizon"] == (str(horizon) if horizon else "")
                and r["scenario"] == scenario and int(r["run"]) < main_runs}

    def line(label, a, b):
        plain = paired_compare(a, b, 0)["diff"]
        runs = paired_compare(a, b, 0, cluster=lambda k: k[2])["diff"]
        print(f"| {label} | {len(set(a) & set(b))} | {plain[0]:+.2f} [{plain[1]:.2f}, {plain[2]:.2f}] "
              f"| [{runs[1]:.2f}, {runs[2]:.2f}] |")

    print("| comparison (pooled) | pairs | paired difference, plain interval | clustered by run |")
    print("| --- | --- | --- | --- |")
    horizons = sorted({int(r["horizon"]) for r in rows if r["method"] == "pomdp" and r["horizon"]})
    for h in horizons:
        for m in ("heuristic", "heuristic-history"):
            line(f"pomdp T={h} - {m}", rewards("pomdp", h), rewards(m, None))
    if {2, 3} <= set(horizons):
        line("pomdp T=3 - pomdp T=2", rewards("pomdp", 3), rewards("pomdp", 2))
    line("heuristic-history - heuristic", rewards("heuristic-history", None), rewards("heuristic", None))
    for scen in sorted({r["scenario"] for r in rows}):
        a, b = rewards("pomdp", 3, scen), rewards("heuristic", None, scen)
        if a and b:
            line(f"{scen}: pomdp T=3 - heuristic", a, b)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
