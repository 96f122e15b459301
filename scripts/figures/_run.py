"""Run one figure's command and record the project modules it imported.

    python -m scripts.figures._run DEPS.json -- dishbot simulate eight-cups --json
    python -m scripts.figures._run DEPS.json -- measure suite-time

The command's stdout (one JSON object) passes through; DEPS.json gets the checkout-relative
paths of the project's modules the command imported while it ran (imports inside functions
included): planning/, scene/, sessions/, models/ and the command's own module under
console/commands/ (the CLI's plumbing is left out: it parses and prints, it does not
compute). scripts/figures/engine.py hashes them as the figure's code.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMPUTING = ("planning/", "scene/", "sessions/", "models/")


def imported(command_module: str | None) -> list[str]:
    out = set()
    for module in list(sys.modules.values()):
        path = getattr(module, "__file__", None)
        if not path:
            continue
        try:
            rel = Path(path).resolve().relative_to(ROOT).as_posix()
        except ValueError:
            continue
        if rel.startswith(COMPUTING) or rel == command_module or rel.startswith("scripts/figures/measure"):
            out.add(rel)
    return sorted(out)


def main(argv: list[str]) -> int:
    deps, sep, *command = argv
    if sep != "--" or not command:
        print("usage: python -m scripts.figures._run DEPS.json -- dishbot ARGS... | measure NAME", file=sys.stderr)
        return 2
    if command[0] == "dishbot":
        # Only this subcommand's parser (console.cli builds every command's, importing what
        # their options name): the modules imported are the ones this command needs.
        import importlib

        from console.cli import OneLineParser
        from planning.errors import DishbotError

        name, rest = command[1], command[2:]
        mod = importlib.import_module(f"console.commands.{name}")
        parser = OneLineParser(prog=f"dishbot {name}")
        mod.add_arguments(parser)
        args = parser.parse_args(rest)
        args.argv, args.command = list(rest), name
        module = f"console/commands/{name}.py"
        try:
            code = int(mod.run(args) or 0)
        except DishbotError as exc:
            print(f"dishbot {name}: error: {exc}", file=sys.stderr)
            return exc.exit_code
    elif command[0] == "measure":
        from scripts.figures import measure

        module = None
        print(json.dumps(measure.MEASUREMENTS[command[1]](*command[2:])))
        code = 0
    else:
        print(f"figures: unknown command {command[0]!r} (dishbot ... or measure NAME)", file=sys.stderr)
        return 2
    sys.stdout.flush()
    Path(deps).write_text(json.dumps(imported(module)))
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
