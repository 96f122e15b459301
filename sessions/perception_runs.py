"""`--perception FILE` in the run stores of the Drake experiments (`dishbot experiment robot`,
`dishbot calibrate`): runs perceived with other parameters are other runs.

With a perception file the store's key gets one more column, `perception_sha` (16 hex digits
of the file's sha256, as `params_sha` is of a --params file), so a rerun in the same --out with
another file runs its own tasks and never takes the other file's rows for its own; without one
the key columns are as they always were (a store made before the option existed resumes as
before). A store made with the default parameters and a run with a file (or the other way
round) differ in their columns: refused with one line before any work (`check_store`).
"""

from __future__ import annotations

import csv
from pathlib import Path

from planning.errors import UsageError

PERCEPTION_SHA = "perception_sha"


def perception_sha(record: dict | None) -> str:
    """The `perception_sha` key of a --perception record ("" for none)."""
    return record["sha256"][:16] if record else ""


def key_columns(base: list[str], record: dict | None) -> list[str]:
    """The store's key columns: `base`, and `perception_sha` with a perception file."""
    return [*base, PERCEPTION_SHA] if record else list(base)


def check_store(out: Path | str, record: dict | None, runs_name: str = "runs.csv") -> None:
    """Refuse (UsageError) an --out whose run store was made with a perception file when this
    run has none, or without one when this run has one."""
    path = Path(out) / runs_name
    try:
        with open(path, newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), None)
    except (OSError, UnicodeDecodeError):
        return          # no store yet (or one RunStore reports on)
    if not header:
        return
    if PERCEPTION_SHA in header and not record:
        raise UsageError(f"--out {out}: its {runs_name} holds runs perceived with a --perception file (its "
                         "record is in results.json); rerun with that file, or use another --out")
    if record and PERCEPTION_SHA not in header:
        raise UsageError(f"--out {out}: its {runs_name} holds runs perceived with the default perception "
                         f"parameters; use another --out for --perception {record['path']}")
