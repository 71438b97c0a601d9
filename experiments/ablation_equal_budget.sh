#!/bin/bash
# The paper's ablation at equal budget: the four presets (variable impedance / fixed PD x 20 ms / 0 ms
# latency), each trained from scratch with the recipe for 523 iterations of 512 envs (6.44 M samples,
# 1.49 simulated days, seed 0), evaluated through the 1 kHz deployment controller:
#   bash experiments/ablation_equal_budget.sh [vi_lat20|pd_lat20|vi_lat0|pd_lat0|all]   (EPISODES=20)
# BUDGET=523 (default): vi_lat20 is the default run's iteration-523 checkpoint (the shipped
# default until 2026-12-16, from git), the others trained/a1_<preset>/checkpoint.pt as of
# commit 44b439c (git); vi_lat0's budget is 525 iterations (its stop signal went astray:
# 24 576 samples, 0.4 %, more than the others; its COMMAND.md).
# BUDGET=750: every preset's trained/a1_<preset>/checkpoint.pt (the three arms continued to
# the default's 750 iterations, 9.23 M samples, 2.14 simulated days).
# SEED=S (BUDGET=750 only): trained/a1_<preset>_sS/checkpoint.pt instead, from
# experiments/ablation_seed.sh; outputs to docs/results/ablation_750_seedS/.
# A checkpoint at another iteration than its budget is refused.
# Outputs: docs/results/ablation_$BUDGET/; tables: .venv/bin/python experiments/ablation_tables.py DIR
set -euo pipefail
cd "$(dirname "$0")/.."
source experiments/_checkpoint.sh
HC=.venv/bin/hiercontrol
EPISODES=${EPISODES:-20}
BUDGET=${BUDGET:-523}
SEED=${SEED:-0}
OUT=docs/results/ablation_$BUDGET
if [[ $SEED != 0 ]]; then
  [[ $BUDGET == 750 ]] || { echo "SEED=$SEED: further seeds are trained to BUDGET=750" >&2; exit 2; }
  OUT=${OUT}_seed$SEED
fi
mkdir -p "$OUT" runs
checkpoint() {  # checkpoint PRESET -> path of its checkpoint at the budget
  if [[ $BUDGET == 523 ]]; then
    local from=44b439c
    [[ $1 == vi_lat20 ]] && from=7fd3ee8
    git show "$from:trained/a1_$1/checkpoint.pt" > "runs/a1_$1_it523.pt"
    echo "runs/a1_$1_it523.pt"
  elif [[ $SEED != 0 ]]; then
    echo "trained/a1_$1_s$SEED/checkpoint.pt"
  else
    echo "trained/a1_$1_s0/checkpoint.pt"
  fi
}
one() {  # one PRESET
  local ck name
  ck=$(checkpoint "$1")
  local budget=$BUDGET
  [[ $1 == vi_lat0 && $BUDGET == 523 ]] && budget=525
  name="a1_$1_it$budget"
  require_iter "$ck" "$budget"
  local csv11=() csv12=()  # at 750 (the shipped checkpoints) also the CSVs the figure scripts read
  if [[ $BUDGET != 523 && $SEED == 0 ]]; then
    csv11=(--csv "docs/results/fig11_a1_$1.csv") csv12=(--csv "docs/results/fig12_a1_$1.csv")
  fi
  $HC eval grid --policy "$ck" --velocities 1.0,1.6,2.2,2.8 --heights 0.02,0.04,0.06,0.08,0.10 \
    --episodes "$EPISODES" --workers 2 "${csv11[@]}" --json > "$OUT/fig11_$name.json"
  $HC eval velocity --policy "$ck" --velocities 1.0,1.5,2.0,2.5,3.0 --heights 0.06 \
    --episodes "$EPISODES" --workers 2 "${csv12[@]}" --json > "$OUT/fig12_$name.json"
  for v in 1.0 2.0 2.2 3.0; do
    $HC run --policy "$ck" --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot
  done > "$OUT/flat_$name.jsonl"
  for v in 2.2 1.0; do $HC run --policy "$ck" --cmd-vel $v --json --no-plot; done > "$OUT/course_$name.jsonl"
}
what=${1:-all}
for p in vi_lat20 pd_lat20 vi_lat0 pd_lat0; do
  if [[ $what == "$p" || $what == all ]]; then one "$p"; fi
done
