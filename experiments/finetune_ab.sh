#!/bin/bash
# A curriculum lever as a fine-tune A/B: the shipped default (the 20 ms preset's seed 1, iteration
# 750) trained 250 iterations more (to 1000: 3.07 M samples, 0.71 simulated days) with the
# paper's curriculum (arm `paper`) and with the lever (arm `survival`:
# env.curriculum.h_score=survival, the terrain height moved by the episode length alone), the
# same seed, checkpoint and budget, one training at a time, then both through the 1 kHz
# controller:
#   bash experiments/finetune_ab.sh train ARM   # runs/ft/ARM (resumes its own checkpoint if stopped),
#                                            # then its checkpoint, metrics, config -> trained/finetune/ARM
#   bash experiments/finetune_ab.sh eval ARM    # -> docs/results/finetune_ab/
#   bash experiments/finetune_ab.sh eval base   # the start's flat runs and grid cells (its course
#                                            # and probe rows: docs/results/course_rate/, seed 1)
#   .venv/bin/python experiments/finetune_tables.py   # the A/B table of docs/training.md
#   .venv/bin/python experiments/course_rate.py --out docs/results/finetune_ab table
set -euo pipefail
cd "$(dirname "$0")/.."
source experiments/_checkpoint.sh
HC=${HC:-.venv/bin/hiercontrol}
PY=${PY:-.venv/bin/python}
START=trained/default/checkpoint.pt
LAST=1000  # the checkpoint's iteration at the end
what=${1:?train or eval}
arm=${2:?paper or survival}
[[ $arm == paper || $arm == survival || ($arm == base && $what == eval) ]] ||
  { echo "unknown arm $arm: paper or survival (or base, for eval)" >&2; exit 2; }
run=runs/ft/$arm
if [[ $what == train ]]; then
  resume=$START
  [[ -f $run/checkpoint.pt ]] && resume=$run/checkpoint.pt
  left=$((LAST - $(checkpoint_iter "$resume")))
  if ((left > 0)); then
    $HC train --config configs/a1_vi_lat20.yaml --seed 1 env.curriculum.h_score=$arm \
      runner.torch_threads=1 runner.iterations=$left --run-dir "$run" --resume "$resume" --no-progress
  fi
  require_iter "$run/checkpoint.pt" $LAST
  mkdir -p trained/finetune/$arm
  cp "$run"/{checkpoint.pt,metrics.csv,config.yaml} trained/finetune/$arm/
elif [[ $what == eval ]]; then
  out=docs/results/finetune_ab ck=trained/finetune/$arm/checkpoint.pt
  [[ $arm == base ]] && ck=$START
  mkdir -p "$out"
  if [[ $arm != base ]]; then
    $PY experiments/course_rate.py --out $out run --starts 0-29 --policy "ft-$arm=$ck"
    $PY experiments/course_rate.py --out $out probe --policy "ft-$arm=$ck"
  fi
  for v in 1.0 2.0 2.2 3.0; do
    $HC run --policy "$ck" --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot
  done > "$out/flat_ft-$arm.jsonl"
  $HC eval grid --policy "$ck" --velocities 2.2,3.0 --heights 0.06,0.08 \
    --episodes 20 --workers 2 --json > "$out/grid_ft-$arm.json"
else
  echo "train or eval, not $what" >&2; exit 2
fi
