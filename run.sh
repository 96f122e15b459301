#!/usr/bin/env bash
# Sets up what is missing, then runs dishbot. With no arguments (or only options, e.g.
# ./run.sh --seed 3 --record run.mcap) it opens the operator console on the built-in default
# scene (`dishbot console`); otherwise the arguments go to `dishbot`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
if [ "$#" -eq 0 ] || [ "${1#-}" != "$1" ]; then
  exec .venv/bin/dishbot console "$@"
fi
exec .venv/bin/dishbot "$@"
