#!/usr/bin/env bash
# The tests: sets up what is missing, then runs the whole suite (the slow Drake
# end-to-end tests included) in one pytest worker process per core (pytest-xdist; a test
# file's tests stay in one worker). Extra arguments go to pytest, e.g. ./test.sh -m "not slow",
# or ./test.sh -n 0 for a single process.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
# Compile (first run: about 75 s of CPU) or load numba's caches of the planner's and
# perception's kernels once, before the workers start, so that the workers do not compile them
# side by side. The three sets of kernels are disjoint (planning/kernel.py, the particle method,
# about 40 s; planning/kernel_exact.py, about 18 s; scene/perception/kernels.py, about 14 s),
# so three processes compile them at once, one set each.
warm=(
  "from planning import pomdp_planner; pomdp_planner.warm(['particles'])"
  "from planning import pomdp_planner; pomdp_planner.warm(['exact'])"
  "from scene.perception import kernels; kernels.load()"
)
pids=()
for code in "${warm[@]}"; do .venv/bin/python -c "$code" & pids+=($!); done
failed=0
for pid in "${pids[@]}"; do wait "$pid" || failed=1; done
[ "$failed" = 0 ] || { echo "test.sh: compiling the numba kernels failed (see above)" >&2; exit 1; }
# -p no:dash: the pytest plugin Dash (an open3d dependency) registers, unused here; loading it
# costs each pytest process about a second of CPU.
exec .venv/bin/python -m pytest -q -n auto --dist loadfile -p no:dash "$@"
