"""The `dishbot` command line.

Each subcommand lives in its own module under `console/commands/` and provides
`HELP` (one line), `add_arguments(parser)` and `run(args) -> int`. Modules are
imported lazily so that `dishbot plan` never pays for importing Drake.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from planning.errors import DishbotError

# (command, module under console.commands); a command is offered once its module exists.
COMMANDS: list[tuple[str, str]] = [
    ("console", "console"),
    ("plan", "plan"),
    ("simulate", "simulate"),
    ("scenes", "scenes"),
    ("act", "act"),
    ("perceive", "perceive"),
    ("capture", "capture"),
    ("run", "run"),
    ("replay", "replay"),
    ("experiment", "experiment"),
    ("calibrate", "calibrate"),
    ("bench", "bench"),
]


def _available() -> list[tuple[str, str]]:
    return [
        (name, mod)
        for name, mod in COMMANDS
        if importlib.util.find_spec(f"console.commands.{mod}") is not None
    ]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dishbot",
        description="Plan multi-object robot manipulation under uncertainty "
        "(the dirty-cups POMDP of Pajarinen and Kyrki).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, mod in _available():
        module = importlib.import_module(f"console.commands.{mod}")
        # argparse %-formats help strings (not descriptions)
        p = sub.add_parser(name, help=module.HELP.replace("%", "%%"), description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as given (`console --web` re-runs it)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except DishbotError as exc:
        print(f"dishbot {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"dishbot {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
