"""Writes pytest's cache of the test files' rewritten bytecode (tests/__pycache__/
*-pytest-*.pyc) once, before ./test.sh starts its workers.

pytest rewrites every test module's `assert`s when it imports it (about 5 s of CPU for the
suite's ~90 files) and caches the result; on a fresh clone there is no cache yet and the
workers, which collect the whole suite side by side, each rewrite every file. Here it is
done once, with pytest's own functions (so the cache is the one its import hook reads: it
checks the source's size and mtime and rewrites again on any mismatch). A failure here costs
nothing but the time: the workers then rewrite as before.
"""

from __future__ import annotations

import sys
import types
from pathlib import Path

from _pytest.assertion import rewrite

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    if sys.dont_write_bytecode:
        return 0
    state = types.SimpleNamespace(trace=lambda msg: None)
    tests = ROOT / "tests"
    for fn in sorted([*tests.glob("test_*.py"), tests / "conftest.py"]):
        pyc = rewrite.get_cache_dir(fn) / (fn.name[:-3] + rewrite.PYC_TAIL)
        if rewrite._read_pyc(fn, pyc) is not None:
            continue
        if not rewrite.try_makedirs(pyc.parent):
            return 0
        source_stat, co = rewrite._rewrite_test(fn, None)
        rewrite._write_pyc(state, co, source_stat, pyc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
