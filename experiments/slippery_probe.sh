#!/bin/bash
# Where the randomised arms' slippery falls come from: the course's slippery patch alone, and
# the floating blocks before it (0.5 m before it as on the course, and 2 m), 20 starts each, ground truth, 2.2 m/s, per arm.
#   bash experiments/slippery_probe.sh ARM...   # base or trained/actuator_ab/ARM
#   -> docs/results/slippery_probe/ARM_{slippery,blocks_slippery,blocks_gap_slippery}.json
set -euo pipefail
cd "$(dirname "$0")/.."
HC=${HC:-.venv/bin/hiercontrol}
out=docs/results/slippery_probe
mkdir -p "$out"
for arm in "$@"; do
  ck=trained/actuator_ab/$arm/checkpoint.pt
  [[ $arm == base ]] && ck=default
  for c in slippery blocks_slippery blocks_gap_slippery; do
    f=$out/${arm}_$c.json
    [[ -s $f ]] && continue  # written once: rerun = rm
    $HC eval course --policy "$ck" --course-config "experiments/courses/$c.yaml" \
      --starts 100-119 --workers "${WORKERS:-1}" --out "$f" > /dev/null
  done
done
