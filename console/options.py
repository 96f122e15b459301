"""Command-line options shared by several commands (declared once, parsed the same way)."""

from __future__ import annotations

PARAMS_HELP = ("model parameters from a JSON file with the world model's `params` field names "
               "(theta_grasp, theta_dirty, theta_clean, n_prior, ...), e.g. the params.json that "
               "`dishbot calibrate` writes; recorded with its sha256 (default: the paper's values)")


def add_params(parser) -> None:
    """--params FILE (docs/world-model.md, "Params files")."""
    parser.add_argument("--params", metavar="FILE", default=None, help=PARAMS_HELP)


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
    parser.add_argument("--scheduler", default=None,
                        help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (only a scheduler you trust: "
                             "Dask runs the code it is sent)")
    parser.add_argument("--workers", type=int, default=None,
                        help=f"local worker processes; 1 runs in this process (default: {workers_default})")
