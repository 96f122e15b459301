"""The `dishbot` command line.

Each subcommand lives in its own module under `console/commands/` and provides
`HELP` (one line), `add_arguments(parser)` and `run(args) -> int`. Modules are
imported lazily so that `dishbot plan` never pays for importing Drake.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import importlib.util
import os
import signal
import sys
import threading

from planning.errors import (DishbotError, OutputClosed, Terminated, describe_interrupt,
                             exit_code_of_interrupt)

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
    ("doctor", "doctor"),
]


def _available() -> list[tuple[str, str]]:
    return [
        (name, mod)
        for name, mod in COMMANDS
        if importlib.util.find_spec(f"console.commands.{mod}") is not None
    ]


class OneLineParser(argparse.ArgumentParser):
    """argparse with the project's error format: one line, `dishbot CMD: error: ...`, exit 2
    (argparse's default prints the usage first; `--help` still shows it)."""

    def error(self, message: str):  # noqa: D401 - argparse's interface
        command = " ".join(self.prog.split()[:2])  # `dishbot experiment`, as the errors of run()
        print(f"{command}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise BadArguments(2)


class BadArguments(SystemExit):
    """A bad command line (already reported on stderr): `main` returns 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="dishbot",
        description="Plan multi-object robot manipulation under uncertainty "
        "(the dirty-cups POMDP of Pajarinen and Kyrki).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name, mod in _available():
        module = importlib.import_module(f"console.commands.{mod}")
        # argparse %-formats help strings (not descriptions)
        p = sub.add_parser(name, help=module.HELP.replace("%", "%%"), description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


_shared: list[argparse.ArgumentParser] = []
_shared_lock = threading.Lock()


def _shared_parser() -> argparse.ArgumentParser:
    """build_parser()'s parser, built on `main`'s first call in this process and reused by the
    later ones (building it imports every command module and declares every option: about 8 ms
    of CPU, paid some 800 times by the tests that call `main` in-process). Reusing it is safe
    because parsing only reads a parser: argparse fills a new Namespace on every call and
    nothing in dishbot changes a parser after building it (no set_defaults or add_argument at
    run time); the one mutable thing a parse hands out, a default list such as `experiment
    robot --scenes`'s, is copied per call by `main` (tests/test_cli.py checks that two calls
    leak nothing into each other)."""
    with _shared_lock:
        if not _shared:
            _shared.append(build_parser())
        return _shared[0]


def _innermost(parser: argparse.ArgumentParser, args) -> argparse.ArgumentParser:
    """The parser of the subcommand `args` chose (`dishbot experiment robot`'s, ...), so that
    its errors point to `dishbot experiment robot --help`, not to `dishbot --help`."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        chosen = getattr(args, sub.dest, None) if sub is not None else None
        if chosen not in getattr(sub, "choices", {}):
            return parser
        parser = sub.choices[chosen]


class _GuardedStream:
    """stdout/stderr whose write failures (a closed pipe, a full disk) raise `OutputClosed`,
    a one-line error, instead of a traceback or a silent exit 0."""

    def __init__(self, stream, name: str):
        self._stream = stream
        self._name = name

    def write(self, text):
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise OutputClosed(f"{self._name}: cannot write ({exc.strerror or exc}); "
                               "the output is cut short") from None

    def flush(self):
        try:
            return self._stream.flush()
        except OSError as exc:
            raise OutputClosed(f"{self._name}: cannot write ({exc.strerror or exc}); "
                               "the output is cut short") from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def _install_signal_handlers() -> dict:
    """SIGTERM and SIGHUP end a command as Ctrl-C does (session closed, a message, exit
    143 / 129) instead of killing it on the spot. Returns the handlers replaced."""
    replaced = {}
    for name in ("SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is None:
            continue
        try:
            if signal.getsignal(signum) is signal.SIG_DFL:
                replaced[signum] = signal.signal(signum, _raise_terminated)
        except ValueError:  # not the main thread (dishbot embedded somewhere)
            break
    return replaced


def _silence(stream) -> None:
    """After stdout failed: point its descriptor at /dev/null so that the interpreter's final
    flush does not print a second error."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def _say(text: str) -> None:
    try:
        print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    parser = _shared_parser()
    try:
        args, extras = parser.parse_known_args(argv)
        if extras:  # reported by the (sub)command they were given to, which names its own --help
            _innermost(parser, args).error(f"unrecognized arguments: {' '.join(extras)}")
    except BadArguments as exc:
        return int(exc.code)
    for name, value in vars(args).items():  # a default list or dict is the parser's own object:
        if isinstance(value, (list, dict, set)):  # a command changing it would change the next call's
            setattr(args, name, copy.deepcopy(value))
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as given (`console --web` re-runs it)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    replaced = _install_signal_handlers()
    stdout, stderr = sys.stdout, sys.stderr
    guarded = not isinstance(stdout, _GuardedStream)
    if guarded:
        sys.stdout = _GuardedStream(stdout, "stdout")
    name = f"dishbot {args.command}"
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()
        return code
    except OutputClosed as exc:
        _say(f"{name}: error: {exc}")
        _silence(stdout)
        return exc.exit_code
    except DishbotError as exc:
        _say(f"{name}: error: {exc}")
        return exc.exit_code
    except KeyboardInterrupt as exc:
        _say(f"{name}: {describe_interrupt(exc)}")
        return exit_code_of_interrupt(exc)
    finally:
        if guarded:
            sys.stdout = stdout
        sys.stderr = stderr
        for signum, handler in replaced.items():
            signal.signal(signum, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
