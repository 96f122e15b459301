"""Provenance: short hashes of the source files that determine a result (the `code` column
of the run stores, the `code` of a bench's JSON). The one home of the formulas:

- `source_sha(globs)`: one hash over a set of files (each with its path relative to the
  project root), for a run store's `code` column or key;
- `file_shas(globs)`: a hash per file, for a bench's JSON (which file changed);
- `planning_code_sha()`: what determines a simulated run (planning/ without the benches and
  the statistics), `episode_code_sha()`: what determines a Drake episode or trial.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# Modules directly in planning/ that do not change a run's result (the harness and the
# experiments are packages below planning/ and not in its `*.py`).
NOT_CODE = frozenset({"bench.py", "stats.py"})


def _files(globs: list[str], exclude: set[str] = frozenset()) -> list[Path]:
    out = []
    for p in sorted({p for g in globs for p in ROOT.glob(g) if p.is_file()}):
        rel = p.relative_to(ROOT).as_posix()
        if rel in exclude or p.name in exclude or "__pycache__" in rel:
            continue
        out.append(p)
    return out


def source_sha(globs: list[str], exclude: set[str] = frozenset()) -> str:
    """sha256 (12 hex digits) over the files matching `globs` (relative to the project root,
    `Path.glob` patterns), sorted by path, each hashed with its relative path; files whose
    relative path or name is in `exclude` are left out."""
    h = hashlib.sha256()
    for p in _files(globs, exclude):
        h.update(p.relative_to(ROOT).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:12]


def file_shas(globs: list[str], exclude: set[str] = frozenset()) -> dict[str, str]:
    """{file name: sha256 of its bytes (12 hex digits)} of the files matching `globs`, in the
    order of `globs` (a glob that matches nothing is left out)."""
    out = {}
    for g in globs:
        for p in _files([g], exclude):
            out.setdefault(p.name, hashlib.sha256(p.read_bytes()).hexdigest()[:12])
    return out


@functools.lru_cache(maxsize=None)
def planning_code_sha() -> str:
    """What determines a simulated run (the simulated experiment's `code` column): the modules
    directly in planning/ except NOT_CODE. Provenance, not part of the key: resuming after a
    code change reuses the old rows, and the results then carry a warning that they mix code
    versions. Computed once per process (when its first task runs, about when the planner
    modules are imported)."""
    return source_sha(["planning/*.py"], exclude=NOT_CODE)


def episode_code_sha() -> str:
    """What determines a Drake episode or trial: planning/, scene/ (with its scenarios),
    sessions/ and models/ - not the experiment modules, the benchmarks or the statistics."""
    return source_sha(["planning/*.py", "scene/**/*.py", "scene/scenarios/*.yaml", "sessions/*.py", "models/**/*"],
                      exclude=NOT_CODE | {"experiment_robot.py", "calibrate.py"})
