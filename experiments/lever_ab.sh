#!/bin/bash
# The per-lever A/Bs: the default recipe against the recipe with one lever set
# back to the paper's (or rsl-rl's) value; seed 0, the same budget for each (350 iterations of
# 12 288 samples: 4.3 M samples, 1.0 simulated day), one training at a time, in the background:
#   bash experiments/lever_ab.sh train LEVER   # runs/levers/LEVER; resumes its checkpoint if stopped
#   bash experiments/lever_ab.sh eval LEVER    # through the 1 kHz controller -> docs/results/levers/
#   .venv/bin/python experiments/lever_tables.py   # the A/B table of docs/training.md
# LEVER is one of the arms of experiments/levers.tsv: the recipe with one lever set back, or
# (symmetry) with one lever added that the default does not use yet. PRESET=a1_pd_lat20 (any configs/ preset) runs
# the same arms on that preset, for the ablation's care of the baseline (its own initial std,
# `offsets_std`, and learning rate, `adaptive_lr`), named PRESET-LEVER (a1_pd_lat20-base).
set -euo pipefail
cd "$(dirname "$0")/.."
source experiments/_checkpoint.sh
HC=.venv/bin/hiercontrol
ITERATIONS=350
PRESET=${PRESET:-a1_vi_lat20}
[[ -f configs/$PRESET.yaml ]] || { echo "unknown preset $PRESET (configs/)" >&2; exit 2; }
# the arms and their overrides: experiments/levers.tsv (the table's change column reads it too)
declare -A LEVERS=()
while IFS=$'\t' read -r arm overrides _ || [[ -n $arm ]]; do  # a last line without its newline too
  arm=${arm%$'\r'} overrides=${overrides%$'\r'}
  [[ -z $arm || $arm == \#* ]] && continue
  [[ $overrides == - ]] && overrides=""
  LEVERS[$arm]=$overrides
done < experiments/levers.tsv
what=${1:?train or eval}
lever=${2:?lever name}
[[ -v LEVERS[$lever] ]] || { echo "unknown lever $lever; one of: ${!LEVERS[*]}" >&2; exit 2; }
name=$lever
[[ $PRESET == a1_vi_lat20 ]] || name=$PRESET-$lever
run=runs/levers/$name
if [[ $what == train ]]; then
  done_iter=-1 resume=()
  if [[ -f $run/checkpoint.pt ]]; then
    done_iter=$(checkpoint_iter "$run/checkpoint.pt")
    resume=(--resume "$run/checkpoint.pt")
  fi
  left=$((ITERATIONS - 1 - done_iter))
  ((left > 0)) || { echo "$lever: already at iteration $done_iter"; exit 0; }
  # shellcheck disable=SC2086  # the overrides are words
  $HC train --config "configs/$PRESET.yaml" ${LEVERS[$lever]} runner.torch_threads=1 \
    runner.iterations=$left --run-dir "$run" "${resume[@]}" --no-progress
elif [[ $what == eval ]]; then
  out=docs/results/levers
  mkdir -p "$out"
  ck=$run/checkpoint.pt
  {
    for v in 1.0 2.0 2.2; do
      $HC run --policy "$ck" --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot
    done
    $HC run --policy "$ck" --json --no-plot
  } > "$out/$name.jsonl"
  # after one simulated day the headline cell may still be out of reach: a middle cell too
  $HC eval grid --policy "$ck" --velocities 1.5,2.2 --heights 0.03,0.06 --episodes 20 \
    --workers 2 --json > "$out/${name}_grid.json"
  cp "$run/metrics.csv" "$out/${name}_metrics.csv"
else
  echo "usage: [PRESET=NAME] bash experiments/lever_ab.sh train|eval LEVER" >&2; exit 2
fi
