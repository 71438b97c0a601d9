#!/usr/bin/env bash
# The real-time loop's figures: `hiercontrol run --realtime` with the EKF and the supervisor for
# $DURATION s (60) on flat ground at 1.0 m/s, first on an idle machine, then beside a busy
# neighbour (one CPU-bound process, unpinned, started with the run). Any processes named in
# $PAUSE (PIDs: a training run, evaluations) are stopped for the measurement (SIGSTOP) and
# resumed after it, whatever happens.
#
#   PAUSE="PID ..." OUT=docs/results/realtime bash experiments/realtime_measure.sh [idle|busy|both]
#   (PAUSE_MATCH='hiercontrol (train|eval)': the processes to stop, by pgrep -f, at each try;
#   QUIET_MAX=5 QUIET_TRIES=20: wait until the rest of the machine is quiet too;
#   RT_CONFIG=nice=-20: RealtimeConfig fields, `run --realtime-config`)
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
echo "stopping for the measurement: ${PAUSE:-} ${PAUSE_MATCH:-}" >&2
trap resume EXIT
busy_share() {  # per cent of all CPUs busy over 2 s (/proc/stat)
  local a b c d e f g h t1 i1 t2 i2
  read -r _ a b c d e f g h _ < /proc/stat; t1=$((a+b+c+d+e+f+g+h)); i1=$((d+e))
  sleep 2
  read -r _ a b c d e f g h _ < /proc/stat; t2=$((a+b+c+d+e+f+g+h)); i2=$((d+e))
  echo $((100 * ((t2 - t1) - (i2 - i1)) / (t2 - t1)))
}
# an idle machine: with $PAUSE stopped, wait (up to $QUIET_TRIES tries, 30 s apart, the paused
# processes running in between) until other work uses at most $QUIET_MAX % of the CPUs
for ((try = 1; ; try++)); do
  [[ -n ${PAUSE_MATCH:-} ]] && pause=($(pgrep -f "$PAUSE_MATCH" || true))  # restarted ones too
  ((${#pause[@]})) && kill -STOP "${pause[@]}"
  busy=$(busy_share)  # also lets the stopped processes' caches and the scheduler settle
  ((busy <= ${QUIET_MAX:-100})) && break
  if ((try >= ${QUIET_TRIES:-1})); then
    echo "busy ${busy}% with the others stopped: not measured" >&2
    exit 3
  fi
  echo "busy ${busy}% with the others stopped: waiting" >&2
  resume
  sleep 30
done
run() {  # run NAME: one real-time run; its JSON gains the machine's load before it
  local load
  load="$(cut -d' ' -f1-3 /proc/loadavg); CPUs busy ${busy}% with \$PAUSE stopped"
  $HC run --realtime --estimator ekf --supervisor default --course flat --cmd-vel 1.0 \
    --duration "$DURATION" --seed 0 ${RT_CONFIG:+--realtime-config "$RT_CONFIG"} --json \
    --no-plot > "$OUT/$1.json"
  $PY - "$OUT/$1.json" "$load" "$1" <<'PYEOF'
import json, sys
from hiercontrol.evaluation.realtime import format_summary
path, load, name = sys.argv[1:]
run = json.load(open(path))
run["machine_load_before"] = load  # 1, 5, 15 min averages (stopped processes still count)
json.dump(run, open(path, "w"), indent=1)
print(name, "(load before:", load + ")")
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
