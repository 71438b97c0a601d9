#!/usr/bin/env bash
# docs/robustness.md, "With and without the supervisor": the fault, push and model-error rows of
# robustness_tables.sh (the same rows, seeds and flat ground), each run with `--supervisor none`
# and `--supervisor default`, and the clean runs the supervisor must not trip on.
#
#   experiments/supervisor_tables.sh [faults|clean|pushes|model|tables|all]   (default: all)
#
# JSONs (every episode kept) go to $OUT (default runs/robustness_supervisor/) as ROW_none.json
# and ROW_default.json (the clean rows: _default only); `tables` prints the markdown tables
# (experiments/supervisor_tables.py). Episodes per row: $EPISODES (20), or per mode
# $FAULT_EPISODES, $CLEAN_EPISODES, $PUSH_EPISODES, $MODEL_EPISODES. The 0 N push and the
# nominal model are the clean flat row's episodes (same seeds): not run again.
set -euo pipefail
cd "${ROOT:-$(dirname "$0")/..}"  # ROOT: the repository (when run from a copy)
HC=${HC:-.venv/bin/hiercontrol}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/robustness_supervisor}
EPISODES=${EPISODES:-20}
POLICY=${POLICY:-default}
WORKERS=${WORKERS:-1}
mkdir -p "$OUT"
what=${1:-all}
source experiments/_robustness_rows.sh
grid() {  # grid NAME SUPERVISOR EPISODES ARGS...: flat episodes (unless ARGS say otherwise)
  local name=$1 sup=$2 n=$3; shift 3
  local file=$OUT/${name}_$sup.json
  if [[ ${RESUME:-0} == 1 && -s $file ]]; then return; fi  # RESUME=1: skip done ones
  echo "$HC eval grid --policy $POLICY --heights 0 --length 1.0 --episodes $n $* --supervisor $sup" >&2
  $HC eval grid --policy "$POLICY" --heights 0 --length 1.0 --episodes "$n" --workers "$WORKERS" \
    "$@" --supervisor "$sup" --episodes-json --json > "$file.tmp"
  mv "$file.tmp" "$file"  # a cut-off run leaves no file that RESUME would take for done
}
both() {  # both NAME EPISODES ARGS...: without the supervisor, then with it
  local name=$1; shift
  grid "$name" none "$@"
  grid "$name" default "$@"
}

if [[ $what == faults || $what == all ]]; then
  for spec in "${FAULT_SPECS[@]}"; do
    spec=$(fault_at "$spec")
    both "$(row_name fault "$spec")" "${FAULT_EPISODES:-$EPISODES}" --velocities 1.0 --fault "$spec"
  done
fi

if [[ $what == clean || $what == all ]]; then
  # the false-alarm check: the shipped default's flat ground at 1.0 and 2.2 m/s, 6 cm uneven
  # ground at 2.2 m/s (the headline cell's ground, 10 m of it)
  n=${CLEAN_EPISODES:-$EPISODES}
  grid clean_flat default "$n" --velocities 1.0,2.2
  grid clean_uneven default "$n" --velocities 2.2 --heights 0.06 --length 10  # (last wins)
  grid clean_flat-5m default "$n" --velocities 2.2 --length 5  # the 2.2 m/s push rows' ground
fi

if [[ $what == pushes || $what == all ]]; then
  # one file per force, direction and command; at 2.2 m/s 5 m of ground (the finish at about
  # 3.3 s: 1 m would end at 1.67 s, before the push), with its clean row clean_flat-5m
  for f in "${PUSH_FORCES[@]}"; do
    for d in "${PUSH_DIRECTIONS[@]}"; do
      both "push_${f}_${d}_1.0" "${PUSH_EPISODES:-$EPISODES}" --velocities 1.0 --push-force "$f" \
        --push-direction "$d"
      both "push_${f}_${d}_2.2" "${PUSH_EPISODES:-$EPISODES}" --velocities 2.2 --length 5 \
        --push-force "$f" --push-direction "$d"  # (the last --length wins)
    done
  done
fi

if [[ $what == model || $what == all ]]; then
  for p in "${MODEL_PERTURBS[@]}"; do
    both "$(row_name model "$p")" "${MODEL_EPISODES:-$EPISODES}" --velocities 1.0 --perturb "$p"
  done
fi

if [[ $what == tables || $what == all ]]; then
  $PY experiments/supervisor_tables.py "$OUT"
fi
