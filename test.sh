#!/usr/bin/env bash
# The tests: sets up what is missing, then runs the whole suite (the slow Drake
# end-to-end tests included) in one pytest worker process per core (pytest-xdist; a test
# file's tests stay in one worker). Extra arguments go to pytest, e.g. ./test.sh -m "not slow",
# or ./test.sh -n 0 for a single process.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
# Compile (first run: about 1.5 min) or load numba's caches of the planner's and perception's
# kernels once, before the workers start, so that they do not compile them side by side.
.venv/bin/python -c "from planning import pomdp_planner; pomdp_planner.warm(); from scene.perception import kernels; kernels.load()"
exec .venv/bin/python -m pytest -q -n auto --dist loadfile "$@"
