"""Command-line options shared by several commands (declared once, parsed the same way), and
bounded argparse types: every numeric option of every command says its range.

`int_in(lo, hi)` and `float_in(lo, hi)` refuse what is out of range, not a number, NaN or
infinite with one line (`dishbot CMD: error: argument --seed: must be a whole number in
0..4294967295, got '-1'`, exit 2) before any work starts. `SEED`, `STEPS`, `RUNS`, ... are
the project's common options; a new numeric option uses one of these or its own `int_in`
/ `float_in` (tests/test_adversarial.py checks that every numeric option does).

The limits are what the program can do on the reference machine (2 cores, 24 GB): beyond
them a run would not finish or would not fit in memory (measurements in
docs/architecture.md, "Limits").
"""

from __future__ import annotations

import argparse
import math

MAX_SEED = 2 ** 32 - 1       # seeds are recorded in JSON; above 2^53 JSON readers lose digits
MAX_STEPS = 1000             # an episode; the paper's are 10
MAX_RUNS = 100_000


class BoundedType:
    """An argparse `type=` callable with its range, so tests and help can read it."""

    kind: str = "number"

    def __init__(self, lo, hi, *, unit: str = ""):
        self.lo, self.hi, self.unit = lo, hi, unit
        self.__name__ = f"{self.kind} in {lo}..{hi}"  # argparse names the type with it

    def range_text(self) -> str:
        return f"{self.lo}..{self.hi}" + (f" {self.unit}" if self.unit else "")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.lo}, {self.hi})"


class int_in(BoundedType):  # noqa: N801 - reads like a type in add_argument
    """A whole number in [lo, hi]."""

    kind = "whole number"

    def __call__(self, text: str) -> int:
        t = str(text).strip()
        body = t[1:] if t[:1] in "+-" else t
        if not body.isdigit() or len(body) > 30:
            raise argparse.ArgumentTypeError(f"must be a whole number in {self.range_text()}, got {text!r}")
        value = int(t)
        if not self.lo <= value <= self.hi:
            raise argparse.ArgumentTypeError(f"must be a whole number in {self.range_text()}, got {text!r}")
        return value


class float_in(BoundedType):  # noqa: N801
    """A finite number in [lo, hi] (`open_lo`: lo itself excluded)."""

    kind = "number"

    def __init__(self, lo: float, hi: float, *, unit: str = "", open_lo: bool = False):
        super().__init__(lo, hi, unit=unit)
        self.open_lo = open_lo

    def range_text(self) -> str:
        text = f"> {self.lo} and <= {self.hi}" if self.open_lo else f"{self.lo}..{self.hi}"
        return text + (f" {self.unit}" if self.unit else "")

    def __call__(self, text: str) -> float:
        try:
            value = float(text)
        except (TypeError, ValueError):
            value = math.nan
        ok = math.isfinite(value) and (value > self.lo if self.open_lo else value >= self.lo) \
            and value <= self.hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be a finite number in {self.range_text()}, got {text!r}")
        return value


MAX_HORIZON = 10
MAX_WIDTH = 64
MAX_PARTICLES = 100_000

SEED = int_in(0, MAX_SEED)
STEPS = int_in(1, MAX_STEPS)
RUNS = int_in(1, MAX_RUNS)
HORIZON = int_in(1, MAX_HORIZON)
WIDTH = int_in(1, MAX_WIDTH)
PARTICLES = int_in(1, MAX_PARTICLES)
WORKERS = int_in(1, 256)
SEED_HELP = "the run's seed, 0..4294967295 (default: the scenario's `seed`; 0 for a world model)"


# ---- shared options ------------------------------------------------------------------------

PARAMS_HELP = ("model parameters from a JSON file with the world model's `params` field names "
               "(theta_grasp, theta_dirty, theta_clean, n_prior, ...), e.g. the params.json that "
               "`dishbot calibrate` writes; recorded with its sha256 (default: the paper's values)")


def add_params(parser) -> None:
    """--params FILE (docs/world-model.md, "Params files")."""
    parser.add_argument("--params", metavar="FILE", default=None, help=PARAMS_HELP)


PERCEPTION_HELP = ("perception parameters from a JSON file with PerceptionParams field names "
                   "(scene/perception/params.py; missing ones keep the defaults), e.g. {\"dirty_pixels\": 100} "
                   "for the paper's dirt rule; recorded with its sha256 (default: the project's values)")


def add_perception(parser, *, only: str = "") -> None:
    """--perception FILE (docs/perception.md, "Perception parameters from a file"); `only`: the
    help's prefix where some of a command's targets take it ("perception, tracking")."""
    parser.add_argument("--perception", metavar="FILE", default=None,
                        help=f"{only}: {PERCEPTION_HELP}" if only else PERCEPTION_HELP)


def perception_record(args) -> dict | None:
    """The record of --perception ({"path", "sha256", "params"}) or None; a bad file raises
    InputError (one line naming the file, the field and the value; exit status 2)."""
    path = getattr(args, "perception", None)
    if path is None:
        return None
    from scene.perception.params_file import read_perception_params

    return read_perception_params(path)[1]


def add_planner_options(parser, *, planner: bool = True, planner_choices=None, particles: bool = False,
                        workers: bool = False) -> None:
    """The planner's options, one wording everywhere (plan, simulate, run, console):
    --planner NAME, --horizon T, --width W and, where asked, --particles N and --workers N.
    None means the planner's default; the defaults named here are planning.pomdp_planner's (not
    imported, so that building the parser stays light; tests/test_cli_help.py checks they agree)."""
    if planner:
        parser.add_argument("--planner", default="pomdp", choices=planner_choices, metavar="NAME",
                            help="pomdp (default), pomdp-paper (the paper's algorithm as published), heuristic, "
                                 "heuristic-history or pomcp")
    parser.add_argument("--horizon", type=HORIZON, default=None, metavar="T",
                        help=f"planning horizon T (default: 3) of pomdp/pomcp, {HORIZON.range_text()}; pomdp "
                             "plans on the exact belief up to T = 4, with particles beyond")
    parser.add_argument("--width", type=WIDTH, default=None, metavar="W",
                        help=f"policy-graph width W (default: 8 on the exact belief, 3 with particles) of "
                             f"pomdp, {WIDTH.range_text()}")
    if particles:
        parser.add_argument("--particles", type=PARTICLES, default=None, metavar="N",
                            help=f"particles (default: 200) of pomdp beyond T = 4 and of pomdp-paper, "
                                 f"{PARTICLES.range_text()}; settings that would not fit in memory are refused, "
                                 "long ones warned about with an estimate")
    if workers:
        parser.add_argument("--workers", type=WORKERS, default=None, metavar="N",
                            help="threads for the particle planners' compiled inner loop, 1..256 (default: 1, "
                                 "the faster on a busy machine; the same results whatever N)")


def params_record(args) -> dict | None:
    """The record of --params ({"path", "sha256", "params"}) or None; a bad file raises
    WorldModelError (one line naming the file, the field and the value; exit status 2)."""
    path = getattr(args, "params", None)
    if not path:
        return None
    from planning.world import read_params

    return read_params(path)[1]


def add_executor(parser, *, workers_default: str) -> None:
    """--executor local|dask, --scheduler ADDRESS, --workers N (planning/harness/executors.py)."""
    parser.add_argument("--executor", default="local", choices=("local", "dask"),
                        help="local: processes on this machine; dask: a Dask distributed scheduler "
                             "(default: local)")
    parser.add_argument("--scheduler", default=None, metavar="ADDR",
                        help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (only a scheduler you trust: "
                             "Dask runs the code it is sent)")
    parser.add_argument("--workers", type=WORKERS, default=None, metavar="N",
                        help=f"local worker processes; 1 runs in this process (default: {workers_default})")
