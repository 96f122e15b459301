"""Provenance: a short hash of the source files that determine a result (the `code` column)."""

from __future__ import annotations

import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def source_sha(globs: list[str], exclude: set[str] = frozenset()) -> str:
    """sha256 (12 hex digits) over the files matching `globs` (relative to the project root,
    `Path.glob` patterns), sorted by path, each hashed with its relative path; files whose
    relative path or name is in `exclude` are left out."""
    h = hashlib.sha256()
    files = sorted({p for g in globs for p in ROOT.glob(g) if p.is_file()})
    for p in files:
        rel = p.relative_to(ROOT).as_posix()
        if rel in exclude or p.name in exclude or "__pycache__" in rel:
            continue
        h.update(rel.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:12]


def episode_code_sha() -> str:
    """What determines a Drake episode or trial: planning/, scene/ (with its scenarios),
    sessions/ and models/ - not the experiment modules, the benchmarks or the statistics."""
    return source_sha(["planning/*.py", "scene/**/*.py", "scene/scenarios/*.yaml", "sessions/*.py", "models/**/*"],
                      exclude={"bench.py", "stats.py", "experiment_robot.py", "calibrate.py"})
