"""`dishbot scenes`: the built-in scenarios, one line each; `dishbot scenes generate`: seeded
generated scenes for evaluation (scene/generate.py), written as scenario YAML files."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

HELP = "list the built-in Drake scenarios (one line each), or generate seeded scenes (`scenes generate`)"
GENERATE_HELP = ("write seeded, physically valid tabletop scenes (2-16 objects, cups, mugs, straws, lying cups, "
                 "toys, varied dirt, low and high cameras) as scenario YAML files")


def _objects(text: str) -> tuple[int, int]:
    """`LO-HI` or `N`: an object count range within 1..32."""
    import argparse

    parts = str(text).split("-")
    try:
        lo, hi = (int(parts[0]), int(parts[-1])) if len(parts) in (1, 2) else (0, -1)
    except ValueError:
        lo, hi = 0, -1
    if not (1 <= lo <= hi <= 20):
        raise argparse.ArgumentTypeError(f"must be LO-HI (or N) with 1 <= LO <= HI <= 20, got {text!r}")
    return lo, hi


def add_arguments(parser) -> None:
    from console.options import SEED, int_in

    parser.add_argument("--json", action="store_true", help="print one JSON object")
    sub = parser.add_subparsers(dest="scenes_command", metavar="generate")
    g = sub.add_parser("generate", help=GENERATE_HELP, description=GENERATE_HELP + ". Scene k depends on "
                       "the seed and k only, and the same seed gives the same bytes.")
    g.add_argument("--count", type=int_in(1, 10_000), default=10, metavar="N",
                   help="how many scenes, 1..10000 (default: 10)")
    g.add_argument("--seed", type=SEED, default=0, metavar="S", help="generator seed, 0..4294967295 (default: 0)")
    g.add_argument("--objects", type=_objects, default=(2, 16), metavar="COUNTS",
                   help="objects per scene: LO-HI or N, within 1..20 (default: 2-16)")
    g.add_argument("--out", default="generated-scenes", metavar="DIR",
                   help="folder for the scenario files gen-SEED-K.yaml, created if missing "
                        "(default: ./generated-scenes)")
    g.add_argument("--force", action="store_true", help="replace scenario files of the same names in --out")
    g.add_argument("--check", type=int_in(0, 10_000), default=0, metavar="N",
                   help="settle the first N scenes in Drake and report penetration and motion (default: 0)")
    g.add_argument("--json", action="store_true", help="print one JSON object")


def _summary(sc) -> dict:
    cups = [o for o in sc.objects if o.kind == "cup"]
    return {"name": sc.name, "description": sc.description,
            "cups": len(cups), "dirty": sum(o.dirty for o in cups),
            "toys": sum(o.kind == "toy" for o in sc.objects),
            "straws": sum(o.straws for o in cups), "lying": sum(o.lying for o in cups)}


def run(args) -> int:
    if getattr(args, "scenes_command", None) == "generate":
        return _generate(args)
    from scene.scenario import builtin_scenarios  # pydrake's yaml loader is imported in there

    rows = [_summary(sc) for sc in builtin_scenarios().values()]
    if args.json:
        print(json.dumps({"scenarios": rows}, indent=2))
        return 0
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        extra = "".join(f", {r[k]} {k}" for k in ("toys", "straws", "lying") if r[k])
        print(f"{r['name']:<{width}}  {r['cups']} cup{'s' if r['cups'] != 1 else ''} ({r['dirty']} dirty){extra}  - {r['description']}")
    return 0


def _out_folder(text: str, names: list[str], force: bool) -> Path:
    """The --out folder, checked (and created) before any scene is written."""
    from planning.errors import UsageError
    from planning.safeio import check_output

    out = Path(text)
    if not text:
        raise UsageError("--out: empty folder name")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {text}: exists and is not a folder")
    if not out.exists():
        if not out.parent.is_dir() and str(out.parent):
            raise UsageError(f"--out {text}: the folder {out.parent} does not exist")
        try:
            out.mkdir()
        except OSError as exc:
            raise UsageError(f"--out {text}: cannot create the folder ({os.strerror(exc.errno or 0)})") from None
    for n in names:
        check_output(out / f"{n}.yaml", option="--out", force=force)
    return out


def _generate(args) -> int:
    from planning.errors import UsageError
    from planning.safeio import dumps_json, write_atomic
    from scene.generate import generate_one

    names = [f"gen-{args.seed}-{k:03d}" for k in range(args.count)]
    out = _out_folder(args.out, names, args.force)
    scenes = []
    for k in range(args.count):               # every scene first: nothing is written for a count that cannot be placed
        try:
            scenes.append(generate_one(args.seed, k, args.objects))
        except ValueError as exc:
            raise UsageError(f"--objects {args.objects[0]}-{args.objects[1]}: {exc}") from None
    rows, checks = [], []
    for k, g in enumerate(scenes):
        path = out / f"{g.name}.yaml"
        write_atomic(path, g.text, what="the scenario")
        rows.append({"name": g.name, "file": str(path), "objects": len(g.scenario.objects), "layout": g.layout,
                     "low_camera": g.low_camera, "camera": g.scenario.camera.position,
                     "description": g.scenario.description})
        if not args.json:
            print(f"{path}  {g.scenario.description}")
        if k < args.check:
            from scene.settle import settle_check

            c = settle_check(g.scenario, g.scenario.seed)
            checks.append(c)
            if not args.json:
                print(f"  settled in Drake (seed {c['seed']}): penetration {c['penetration_m'] * 1000:.2f} mm, "
                      f"moved at most {c['max_move_m'] * 1000:.2f} mm ({c['moved_most']}), turned at most "
                      f"{c['max_turn_deg']:.2f} deg: {'valid' if c['valid'] else 'NOT VALID'}")
    if args.json:
        print(dumps_json({"seed": args.seed, "count": args.count, "objects": list(args.objects), "out": str(out),
                          "scenes": rows, "checks": checks}, indent=2))
    bad = [c for c in checks if not c["valid"]]
    if bad:
        print(f"dishbot scenes generate: {len(bad)} of {len(checks)} checked scenes are not valid in Drake: "
              + ", ".join(c["scenario"] for c in bad), file=sys.stderr)
        return 1
    return 0
