#!/usr/bin/env bash
# The real-time loop's figures: `hiercontrol run --realtime` with the EKF and the supervisor for
# $DURATION s (60) on flat ground at 1.0 m/s, first on an idle machine, then beside a busy
# neighbour (one CPU-bound process, unpinned, started with the run). Any processes named in
# $PAUSE (PIDs: a training run, evaluations) are stopped for the measurement (SIGSTOP) and
# resumed after it, whatever happens.
#
#   PAUSE="PID ..." OUT=docs/results/realtime bash experiments/realtime_measure.sh [idle|busy|both]
set -euo pipefail
cd "${ROOT:-$(dirname "$0")/..}"
# this checkout's code, not the one the shared venv was installed from
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
HC=${HC:-.venv/bin/hiercontrol}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/realtime}
DURATION=${DURATION:-60}
what=${1:-both}
mkdir -p "$OUT"
pause=(${PAUSE:-})
resume() { ((${#pause[@]})) && kill -CONT "${pause[@]}" 2>/dev/null || true; }
trap resume EXIT
((${#pause[@]})) && kill -STOP "${pause[@]}"
sleep 2  # the stopped processes' caches and the scheduler settle
run() {  # run NAME: one real-time run, its JSON and the machine's load beside it
  { echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"; } > "$OUT/$1.txt"
  $HC run --realtime --estimator ekf --supervisor default --course flat --cmd-vel 1.0 \
    --duration "$DURATION" --seed 0 --json --no-plot > "$OUT/$1.json" 2>> "$OUT/$1.txt"
  $PY - "$OUT/$1.json" <<'PYEOF' | tee -a "$OUT/$1.txt"
import json, sys
from hiercontrol.evaluation.realtime import format_summary
run = json.load(open(sys.argv[1]))
print(format_summary(run["realtime"]))
print("fell:", run["fell"], " supervisor fired:", run["supervisor"]["fired"], run["supervisor"].get("reason"))
PYEOF
}
if [[ $what == idle || $what == both ]]; then
  run idle_ekf_supervisor_${DURATION}s
fi
if [[ $what == busy || $what == both ]]; then
  $PY -c "while True: pass" &  # the busy neighbour
  burner=$!
  run busy_ekf_supervisor_${DURATION}s
  kill "$burner"
fi
