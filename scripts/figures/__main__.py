"""`python -m scripts.figures [--check | --update [NAME...] [--force] | --write | --list | --verify NAME]`

--check (the default): every problem - a figure never measured, its command or the code it
    depends on changed since, a number in README/docs that is not the recorded result;
    exit 1 if there is one (tests/test_figures.py runs it).
--update [NAME...]: measure the named figures (default: every stale one) one at a time,
    saving docs/figures.json after each (resumable: run it again after an interruption),
    then write every marker in README/docs. --force re-measures named figures that are current.
--write: only rewrite the markers from the recorded results.
--list: the figures, their kind, cost and state.
--verify NAME: re-run an exact figure and compare bit for bit (nothing written).
"""

from __future__ import annotations

import argparse
import sys

from scripts.figures.engine import ROOT, Book
from scripts.figures.registry import FIGURES


def book() -> Book:
    return Book(ROOT, {f.name: f for f in FIGURES})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scripts.figures", description=__doc__.split("\n\n")[0])
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="list every problem; exit 1 if any (default)")
    g.add_argument("--update", nargs="*", metavar="NAME", help="measure these figures (default: the stale ones)")
    g.add_argument("--write", action="store_true", help="rewrite the markers from the recorded results")
    g.add_argument("--list", action="store_true", help="the figures and their state")
    g.add_argument("--verify", metavar="NAME", help="re-run an exact figure and compare bit for bit")
    parser.add_argument("--force", action="store_true", help="with --update NAME: measure it even if current")
    args = parser.parse_args(argv)
    b = book()
    if args.list:
        stale = set(b.stale())
        recorded = b.load()["figures"]
        for f in FIGURES:
            m = recorded.get(f.name, {}).get("measured", {})
            state = "STALE" if f.name in stale else "current"
            print(f"{f.name:<34} {f.kind:<8} ~{f.minutes:g} min  {state:<7}  {m.get('date', '-')}  {f.note}")
        return 0
    if args.verify:
        problem = b.verify(args.verify)
        print(problem or f"{args.verify}: reproduced bit for bit")
        return 1 if problem else 0
    if args.update is not None:
        try:
            failures = b.update(args.update or None, force=args.force)
        except KeyError as exc:
            print(f"figures: {exc.args[0]}", file=sys.stderr)
            return 2
        problems = b.check()
        for p in problems:
            print(f"figures: {p}", file=sys.stderr)
        return 1 if failures or problems else 0
    if args.write:
        for path in b.write():
            print(f"figures: wrote {path.relative_to(ROOT)}")
        return 0
    problems = b.check()
    for p in problems:
        print(f"figures: {p}")
    if not problems:
        print(f"figures: all {len(FIGURES)} figures current")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
