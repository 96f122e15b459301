"""Every LIFT of a robot experiment, judged on the belief it was chosen on.

    python -m scripts.robot_lifts DIR        # DIR: an `experiment robot --out` folder with sessions/

For each recorded episode (DIR/runs.csv, its session in DIR/sessions/) and each LIFT in it:
whether the LIFT could reveal nothing (`planning.belief_bench.lift_uninformative` on the step's
`world_before`: every outcome leaves every P(dirty) and P(grasp) as it was), and whether the
same object was lifted again later in the episode. Prints counts per theta set and method and
the episodes with an uninformative LIFT (issue 22: none should repeat one).
"""

from __future__ import annotations

import csv
import sys
from collections import Counter
from pathlib import Path


def main(argv: list[str]) -> int:
    from planning.actions import Action
    from planning.belief_bench import lift_uninformative
    from planning.world import WorldModel
    from sessions.reader import read_session

    if len(argv) != 1:
        print(__doc__)
        return 2
    folder = Path(argv[0])
    counts = Counter()
    flagged = []
    for row in csv.DictReader(open(folder / "runs.csv")):
        if row["error"] or not row["session"]:
            continue
        session = read_session(folder / row["session"])
        key = (row["theta"], row["method"])
        counts[key + ("episodes",)] += 1
        lifted = Counter()
        for step in session.steps:
            action = step.action if isinstance(step.action, Action) else Action.parse(str(step.action))
            if action.kind != "LIFT":
                continue
            counts[key + ("lifts",)] += 1
            lifted[action.target] += 1
            if lift_uninformative(WorldModel.from_json(step.world_before), action):
                counts[key + ("uninformative",)] += 1
                flagged.append(f"scene {row['scene']} run {row['run']} {row['theta']} {row['method']}: "
                               f"step {step.index} {action} ({row['actions']})")
        repeats = sum(n - 1 for n in lifted.values() if n > 1)
        counts[key + ("repeated",)] += repeats
        counts[key + ("episodes_repeating",)] += repeats > 0
    for theta, method in sorted({k[:2] for k in counts}):
        c = {k[2]: v for k, v in counts.items() if k[:2] == (theta, method)}
        print(f"{theta:<12} {method:<7} episodes {c.get('episodes', 0):>3}  LIFTs {c.get('lifts', 0):>3}  "
              f"uninformative {c.get('uninformative', 0):>3}  repeated LIFTs of one object {c.get('repeated', 0):>3} "
              f"(in {c.get('episodes_repeating', 0)} episodes)")
    for line in flagged:
        print("uninformative:", line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
