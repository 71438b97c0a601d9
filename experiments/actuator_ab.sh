#!/bin/bash
# The actuator A/B as fine-tunes from the shipped default (the 20 ms preset's seed 1, iteration
# 750): the same seed, checkpoint and budget, one training at a time.
#   arm `off`: the default's recipe trained on (frictionless joints, MuJoCo's stiff contact);
#   arm `on` : joint damping U[0, 2.5] Nms/rad, friction loss U[0, 0.3] Nm, armature
#              U[0.005, 0.02] kg m^2, motor strength U[0.9, 1.1] and the contact's solref time
#              constant U[0.015, 0.05] s drawn per env at every episode start.
#   bash experiments/actuator_ab.sh train ARM [LAST]  # runs/actuator/ARM to iteration LAST (default
#                                                     # 1100: 350 more, 1.0 simulated day);
#                                                     # resumes its own run if stopped, then
#                                                     # its checkpoint -> trained/actuator_ab/ARM
set -euo pipefail
cd "$(dirname "$0")/.."
source experiments/_checkpoint.sh
HC=${HC:-.venv/bin/hiercontrol}
# the start with its optimiser state, as the `on` arm began from it (the archived
# trained/a1_vi_lat20_s1 has none, and a fresh Adam would make the arms unequal)
START=runs/actuator/start.pt
ON=(env.randomization.joint_damping=[0,2.5] env.randomization.frictionloss=[0,0.3]
    env.randomization.armature=[0.005,0.02] env.randomization.motor_strength=[0.9,1.1]
    env.randomization.solref_timeconst=[0.015,0.05])
what=${1:?train}
arm=${2:?off or on}
last=${3:-1100}
case $arm in off) extra=() ;; on) extra=("${ON[@]}") ;;
  *) echo "unknown arm $arm: off or on" >&2; exit 2 ;; esac
run=runs/actuator/$arm
if [[ $what == train ]]; then
  mkdir -p runs/actuator
  [[ -f $START ]] || git show 178cbff:trained/seeds/a1_vi_lat20_s1/checkpoint.pt > "$START"
  resume=$START
  [[ -f $run/checkpoint.pt ]] && resume=$run/checkpoint.pt
  left=$((last - $(checkpoint_iter "$resume")))
  if ((left > 0)); then
    $HC train --config configs/a1_vi_lat20.yaml --seed 1 "${extra[@]}" runner.save_interval=10 \
      runner.torch_threads=1 runner.iterations=$left --run-dir "$run" --resume "$resume" --no-progress
  fi
  require_iter "$run/checkpoint.pt" "$last"
  mkdir -p "trained/actuator_ab/$arm"
  cp "$run"/{checkpoint.pt,metrics.csv,config.yaml} "trained/actuator_ab/$arm/"
else
  echo "train, not $what" >&2; exit 2
fi
