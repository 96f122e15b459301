"""The run store: one CSV row per finished task, read back to resume.

`runs.csv` holds the key columns and the deterministic results; `timings.csv` (optional)
the same key columns and what a clock measured. Both are appended and flushed as rows
arrive, so an interrupted experiment keeps every finished task; a row cut short by a crash
(no final newline) is dropped when the file is read again. `finalize()` rewrites both files
sorted canonically (numbers as numbers), atomically, so that the same tasks give a
byte-identical `runs.csv` whatever the executor or the order in which tasks finished.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Callable

from planning.errors import InputError, UsageError
from planning.safeio import write_atomic


def _natural(s: str):
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", s) if p)


def canonical_key(key: tuple[str, ...]):
    """Sort order of the CSVs: numbers as numbers (sim-2 before sim-10, run 9 before 10)."""
    return tuple(_natural(k) for k in key)


class RunStore:
    """`runs_name` (and `timings_name` if `timing_columns`) in the directory `out`.

    `rows` and `timings` map a key (the tuple of the key columns' strings) to the row.
    `retry(row) -> bool` marks stored rows whose task must run again (for example a run
    that stopped with an error): they are not in `done_keys()`; the new row replaces them.
    """

    def __init__(self, out: Path | str, key_columns: list[str], result_columns: list[str],
                 timing_columns: list[str] | None = None, *, runs_name: str = "runs.csv",
                 timings_name: str = "timings.csv", retry: Callable[[dict], bool] | None = None):
        self.out = Path(out)
        self.key_columns = list(key_columns)
        self.run_columns = self.key_columns + list(result_columns)
        self.timing_columns = self.key_columns + list(timing_columns) if timing_columns is not None else None
        self.runs_path = self.out / runs_name
        self.timings_path = self.out / timings_name
        self.retry = retry
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--out {self.out}: cannot create the directory ({exc.strerror})") from None
        self.rows = self._read(self.runs_path, self.run_columns)
        self.timings = self._read(self.timings_path, self.timing_columns) if self.timing_columns else {}
        self._files: dict[Path, tuple] = {}

    def key_of(self, row: dict) -> tuple[str, ...]:
        return tuple(row[c] for c in self.key_columns)

    def done_keys(self) -> set[tuple[str, ...]]:
        """Keys whose stored row stands (every row unless `retry` says it must run again)."""
        if self.retry is None:
            return set(self.rows)
        return {k for k, row in self.rows.items() if not self.retry(row)}

    def _read(self, path: Path, columns: list[str]) -> dict[tuple, dict]:
        if not path.exists():
            return {}
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(str(path), None, f"cannot read: {exc}") from None
        if text and not text.endswith("\n"):  # a run killed mid-write: drop the partial row
            text = text[: text.rfind("\n") + 1]
            write_atomic(path, text, what="the run store")
        if not text:
            return {}
        reader = csv.DictReader(io.StringIO(text))
        if reader.fieldnames != columns:
            raise InputError(str(path), "header", f"not this program's experiment CSV (expected columns "
                                                  f"{','.join(columns)}); use another --out")
        rows = {}
        for i, row in enumerate(reader, start=2):
            if None in row or any(v is None for v in row.values()):
                raise InputError(str(path), f"line {i}", f"expected {len(columns)} columns")
            rows[self.key_of(row)] = row
        return rows

    def _writer(self, path: Path, columns: list[str]):
        if path not in self._files:
            new = not path.exists() or path.stat().st_size == 0
            f = open(path, "a", newline="")
            w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
            if new:
                w.writeheader()
            self._files[path] = (f, w)
        return self._files[path]

    def _tables(self):
        yield self.runs_path, self.run_columns, self.rows
        if self.timing_columns:
            yield self.timings_path, self.timing_columns, self.timings

    def append(self, rows: list[dict]) -> None:
        """Store finished rows (each holds the run columns and, if any, the timing columns)."""
        for path, columns, table in self._tables():
            f, w = self._writer(path, columns)
            for row in rows:
                table[self.key_of(row)] = {c: row[c] for c in columns}
                w.writerow(row)
            f.flush()

    def close(self) -> None:
        for f, _ in self._files.values():
            f.close()
        self._files = {}

    def finalize(self) -> None:
        """Rewrite the files sorted canonically, atomically (a retried key keeps its last row)."""
        self.close()
        for path, columns, table in self._tables():
            buf = io.StringIO()
            w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
            w.writeheader()
            for key in sorted(table, key=canonical_key):
                w.writerow(table[key])
            write_atomic(path, buf.getvalue(), what="the run store")
