#!/usr/bin/env bash
# The tests: sets up what is missing, then runs the whole suite (the slow Drake
# end-to-end tests included). Extra arguments go to pytest, e.g. ./test.sh -m "not slow".
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
exec .venv/bin/python -m pytest -q "$@"
