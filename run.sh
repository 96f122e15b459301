#!/usr/bin/env bash
# The main job: sets up what is missing, then runs dishbot. With no arguments it opens
# the operator console on the built-in default scene; any arguments go to `dishbot`.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/scripts/bootstrap.sh"
if [ "$#" -eq 0 ]; then set -- default; fi
if [ "$1" = "default" ]; then shift; exec .venv/bin/dishbot main "$@"; fi
exec .venv/bin/dishbot "$@"
