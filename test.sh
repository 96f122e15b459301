#!/usr/bin/env bash
# The tests: sets up what is missing, then runs the whole suite (the slow Drake
# end-to-end tests included) in pytest worker processes, one more than the cores
# (pytest-xdist; a test file's tests stay in one worker). Extra arguments go to pytest, e.g.
# ./test.sh -m "not slow", or ./test.sh -n 0 for a single process.
set -euo pipefail
# The suite starts some hundred Python processes (workers, `dishbot` runs, servers); each
# imports Drake, Open3D, Textual and dishbot's own modules, and without bytecode caches each
# would compile them from source again. So the caches are written here, even where the
# caller's environment says not to (PYTHONDONTWRITEBYTECODE).
unset PYTHONDONTWRITEBYTECODE
# numba's caches of the planner's and perception's kernels are compiled (first run: about 60 s
# of CPU) or loaded once, before the test workers start, so that the workers do not compile
# them side by side. The three sets of kernels are disjoint: planning/kernel.py (the particle
# method, about 33 s), planning/kernel_exact.py (about 16 s) and scene/perception/kernels.py
# (about 14 s). Two processes compile them, the particle method's in one and the other two in
# the other; bootstrap.sh starts them as soon as their packages are installed (on a first
# install, while pip installs the rest).
DISHBOT_WARM=(
  "from planning import pomdp_planner; pomdp_planner.warm(['particles'])"
  "from planning import pomdp_planner; pomdp_planner.warm(['exact']); from scene.perception import kernels; kernels.load()"
)
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
# pytest's cache of the test files with their asserts rewritten, written once here (about 3 s
# of CPU) rather than by every worker on a fresh clone (scripts/rewrite_tests.py).
.venv/bin/python scripts/rewrite_tests.py & rewrite_pid=$!
failed=0
for pid in "${DISHBOT_WARM_PIDS[@]}"; do wait "$pid" || failed=1; done
if [ "$failed" != 0 ]; then
  # A kernel's module may import a package that was not installed yet when its compilation
  # started; everything is installed now, so compile again, one after another.
  echo "test.sh: compiling the numba kernels again, now that every package is installed" >&2
  for code in "${DISHBOT_WARM[@]}"; do
    .venv/bin/python -c "$code" || { echo "test.sh: compiling the numba kernels failed (see above)" >&2; exit 1; }
  done
fi
wait "$rewrite_pid" || echo "test.sh: pytest's cache of the rewritten test files was not written (the workers rewrite them)" >&2
# Workers: one more than the cores, since part of the suite waits on browsers, terminals and
# subprocesses. --no-loadscope-reorder keeps the order tests/conftest.py gives: files with
# slow tests first. -p no:dash: the pytest plugin Dash (an open3d dependency) registers,
# unused here; loading it costs each pytest process about a second of CPU.
workers=$(( $(nproc) + 1 ))
exec .venv/bin/python -m pytest -q -n "$workers" --dist loadfile --no-loadscope-reorder -p no:dash "$@"
