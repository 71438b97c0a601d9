#!/bin/bash
# A further seed of the equal-budget ablation (experiments/ablation_equal_budget.sh): PRESET trained
# from scratch with seed SEED to the same 750 iterations (9.23 M samples, 2.14 simulated days),
# one update thread as the shipped seed-0 runs, in the background, resumable; when it reaches the
# budget its checkpoint, metrics.csv and config.yaml are copied to trained/a1_PRESET_sSEED/:
#   bash experiments/ablation_seed.sh PRESET SEED    # vi_lat20|pd_lat20|vi_lat0|pd_lat0
# then evaluated as seed 0 was: BUDGET=750 SEED=SEED bash experiments/ablation_equal_budget.sh PRESET
set -euo pipefail
cd "$(dirname "$0")/.."
source experiments/_checkpoint.sh
BUDGET=750
preset=${1:?preset: vi_lat20, pd_lat20, vi_lat0 or pd_lat0}
seed=${2:?seed}
[[ -f configs/a1_$preset.yaml ]] || { echo "unknown preset $preset" >&2; exit 2; }
run=runs/seeds/a1_${preset}_s$seed
done_iter=-1 resume=()
if [[ -f $run/checkpoint.pt ]]; then
  done_iter=$(checkpoint_iter "$run/checkpoint.pt")
  resume=(--resume "$run/checkpoint.pt")
fi
left=$((BUDGET - done_iter))
if ((left > 0)); then
  .venv/bin/hiercontrol train --config "configs/a1_$preset.yaml" --seed "$seed" \
    runner.torch_threads=1 runner.iterations=$left --run-dir "$run" "${resume[@]}" --no-progress
fi
require_iter "$run/checkpoint.pt" $BUDGET
out=trained/a1_${preset}_s$seed
mkdir -p "$out" && cp "$run"/{checkpoint.pt,metrics.csv,config.yaml} "$out/"
