"""`dishbot scenes`: the built-in scenarios, one line each."""

from __future__ import annotations

import json

HELP = "list the built-in Drake scenarios (one line each)"


def add_arguments(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _summary(sc) -> dict:
    cups = [o for o in sc.objects if o.kind == "cup"]
    return {"name": sc.name, "description": sc.description,
            "cups": len(cups), "dirty": sum(o.dirty for o in cups),
            "toys": sum(o.kind == "toy" for o in sc.objects),
            "straws": sum(o.straws for o in cups), "lying": sum(o.lying for o in cups)}


def run(args) -> int:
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
