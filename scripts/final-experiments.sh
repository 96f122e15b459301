#!/usr/bin/env bash
# The final runs of issue 13 (run them once issues 11 and 12 are on main): `dishbot calibrate`
# with its defaults into docs/calibration/, then the robot experiment with power (4 scenes x
# 20 runs x 2 methods x {the paper's theta, the calibrated theta}) into docs/robot-experiment/.
# Both resume: if interrupted, run this again. Each logs its command, wall time and the
# machine's load average to docs/<name>/run-log.txt. The session files stay out of git
# (docs/robot-experiment/sessions/ is in .gitignore).
#   scripts/final-experiments.sh [calibrate|robot|all]   (default: all)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
what="${1:-all}"
WORKERS="${WORKERS:-2}"
CAL_OUT="${CAL_OUT:-docs/calibration}"        # for a smoke test: CAL_OUT=/tmp/c ROBOT_OUT=/tmp/r TRIALS=2 RUNS=1 SCENES=1
ROBOT_OUT="${ROBOT_OUT:-docs/robot-experiment}"
extra_cal=(); [[ -n "${TRIALS:-}" ]] && extra_cal=(--trials "$TRIALS")
RUNS="${RUNS:-20}"
SCENES="${SCENES:-1,2,3,4}"

run_logged() {  # run_logged LOGFILE CMD...
  local log="$1"; shift
  mkdir -p "$(dirname "$log")"
  {
    echo "command: $*"
    echo "start: $(date -u +%FT%TZ); load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores"
  } >> "$log"
  local t0=$SECONDS
  "$@" --log-every 10 2> >(tee -a "$log" >&2) || { echo "exit status $?" >> "$log"; return 1; }
  echo "end: $(date -u +%FT%TZ); wall $((SECONDS - t0)) s; load average: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$log"
}

if [[ "$what" == calibrate || "$what" == all ]]; then
  run_logged "$CAL_OUT/run-log.txt" .venv/bin/dishbot calibrate "${extra_cal[@]}" --workers "$WORKERS" --out "$CAL_OUT"
fi
if [[ "$what" == robot || "$what" == all ]]; then
  # --log-every is calibrate's; the robot experiment writes a line per run without a terminal
  log="$ROBOT_OUT/run-log.txt"
  mkdir -p "$ROBOT_OUT"
  cmd=(.venv/bin/dishbot experiment robot --scenes "$SCENES" --runs "$RUNS" --params paper --params "$CAL_OUT/params.json"
       --workers "$WORKERS" --out "$ROBOT_OUT")
  { echo "command: ${cmd[*]}"; echo "start: $(date -u +%FT%TZ); load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) cores"; } >> "$log"
  t0=$SECONDS
  "${cmd[@]}" 2> >(tee -a "$log" >&2)
  echo "end: $(date -u +%FT%TZ); wall $((SECONDS - t0)) s; load average: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$log"
fi
