#!/bin/bash
# The law effect at equal budget (the ablation issue, first pair): variable impedance and fixed
# PD, both 20 ms latency, both trained from scratch with the recipe for 523 iterations of 512 envs
# (6.44 M samples, 1.49 simulated days, seed 0), through the 1 kHz deployment controller:
#   bash examples/ablation_equal_budget.sh [vi|pd|all]
# vi: the default run's iteration-523 checkpoint (the shipped default until 2026-12-16, from git);
# pd: trained/a1_pd_lat20 (stopped after iteration 523). Outputs: docs/results/ablation_523/.
set -euo pipefail
cd "$(dirname "$0")/.."
HC=.venv/bin/hiercontrol
OUT=docs/results/ablation_523
mkdir -p "$OUT" runs
what=${1:-all}
one() {  # one NAME CHECKPOINT
  local name=$1 ck=$2
  $HC eval grid --policy "$ck" --velocities 1.0,1.6,2.2,2.8 --heights 0.02,0.04,0.06,0.08,0.10 \
    --episodes 10 --workers 2 --json > "$OUT/fig11_$name.json"
  $HC eval velocity --policy "$ck" --velocities 1.0,1.5,2.0,2.5,3.0 --heights 0.06 \
    --episodes 10 --workers 2 --json > "$OUT/fig12_$name.json"
  for v in 1.0 2.0 2.2 3.0; do
    $HC run --policy "$ck" --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot
  done > "$OUT/flat_$name.jsonl"
  for v in 2.2 1.0; do $HC run --policy "$ck" --cmd-vel $v --json --no-plot; done > "$OUT/course_$name.jsonl"
}
if [[ $what == vi || $what == all ]]; then
  git show 7fd3ee8:trained/a1_vi_lat20/checkpoint.pt > runs/a1_vi_lat20_it523.pt
  one a1_vi_lat20_it523 runs/a1_vi_lat20_it523.pt
fi
if [[ $what == pd || $what == all ]]; then
  one a1_pd_lat20_it523 trained/a1_pd_lat20/checkpoint.pt
fi
