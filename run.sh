#!/usr/bin/env bash
# Sets up what is missing, then runs dishbot. With no arguments (or only options, e.g.
# ./run.sh --seed 3 --record run.mcap) it opens the operator console on the built-in default
# scene (`dishbot console`); otherwise the arguments go to `dishbot`.
# dishbot runs in the folder run.sh was started from, so relative paths (--record run.mcap,
# a scenario file) are relative to where the user is, not to the checkout.
set -euo pipefail
HERE="$(pwd)"
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"   # sets ROOT and works there
cd "$HERE"
if [ "$#" -eq 0 ] || [ "${1#-}" != "$1" ]; then
  exec "$ROOT/.venv/bin/dishbot" console "$@"
fi
exec "$ROOT/.venv/bin/dishbot" "$@"
