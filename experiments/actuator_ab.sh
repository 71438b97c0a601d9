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
#   bash experiments/actuator_ab.sh eval ARM [PART]   # ARM off|on|narrow|ent0|narrow_ent0|low_ent0|
#                                                     # low_ent0_long|lowfric_ent0|noise_ent0|
#                                                     # push_low_ent0|push2_low_ent0|
#                                                     # focus_ent0|focus_low_ent0|
#                                                     # replay_ent0|base
#                                                     # -> docs/results/actuator_ab/ARM/; PART one of
#                                                     # course perturbed model flat cell ekf fast
#                                                     # (default: all, each skipped once written)
#   .venv/bin/python experiments/actuator_tables.py   # the A/B tables of docs/training.md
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
# arm `narrow`: `on` with the contact's time constant narrowed to U[0.015, 0.03] s (the softest
# contacts took `on`'s curriculum from 1.53 to 0.89 m/s and kept it there)
NARROW=("${ON[@]:0:4}" env.randomization.solref_timeconst=[0.015,0.03])
# arm `ent0`: `off` without the entropy bonus (ppo.entropy_coef=0): in `off` and `on` the action
# std grew linearly from the default's 0.73 to 1.14 and 1.08 by iteration 1100
# arm `narrow_ent0`: `narrow` without the entropy bonus: the actuator and contact terms on the
# recipe of `ent0`, against it
# arm `low_ent0`: `narrow_ent0` with damping U[0, 1.2] Nms/rad and friction loss U[0, 0.15] Nm
# (narrow_ent0's U[0, 2.5] / U[0, 0.3] made legs that need damping: the nominal course 0/50)
LOW=(env.randomization.joint_damping=[0,1.2] env.randomization.frictionloss=[0,0.15]
     "${NARROW[@]:2}")
# arm `low_ent0_long`: `low_ent0` trained on from its iteration 1100 (with its optimiser state):
# whether the randomised arms' course comes back with budget (their curricula were still rising)
# arm `lowfric_ent0`: `low_ent0` with the ground friction drawn from U[0.15, 0.7] (Table 2:
# U[0.3, 0.7]): the course's slippery patch is 0.15, where low_ent0 fell in 22 of 50 runs
# arm `noise_ent0`: `ent0` with the actor's observation carrying the deployed estimator's error
# (uniform half-widths, std = s / sqrt 3): base velocity 0.2 m/s (std 0.12: the EKF's course
# RMSE 0.10), gyro 0.02 rad/s, gravity 0.05 (tilt std 1.7 deg), encoders 0.002 rad and 0.2 rad/s
# (the sensor model's 0.001 and 0.1): the EKF course's falls, against `ent0`
NOISE=(env.obs_noise.base_lin_vel=0.2 env.obs_noise.base_ang_vel=0.02 env.obs_noise.gravity=0.05
       env.obs_noise.joint_pos=0.002 env.obs_noise.joint_vel=0.2)
# arm `push_low_ent0`: `low_ent0` with pushes (a base velocity change of U[-0.5, 0.5] m/s in x
# and y and U[-1, 1] rad/s about each axis, 4 s apart on average): the randomised arms fall
# on the slippery patch 0.5 m after the floating blocks, not 2 m after (slippery_probe.sh)
PUSH=(env.push.interval_s=4 env.push.lin_vel=0.5 env.push.ang_vel=1.0)
# arm `push2_low_ent0`: `push_low_ent0` with pushes twice as often (2 s apart) and twice the
# angular change (U[-2, 2] rad/s): the blocks' exit probe did not move with the first pushes
PUSH2=(env.push.interval_s=2 env.push.lin_vel=0.5 env.push.ang_vel=2.0)
# arm `focus_ent0`: `ent0` with a quarter of the envs held at the course's condition (command
# U[2.0, 2.4] m/s on terrain U[5, 7] cm at every episode): the paper's curriculum ran its fast
# envs on 3.3 cm, and most course falls are toe catches on the 6 cm stairs at 2.2 m/s
FOCUS=(env.curriculum.focus_share=0.25 "env.curriculum.focus_v=[2.0,2.4]"
       "env.curriculum.focus_h=[0.05,0.07]")
# arm `focus_low_ent0`: `focus_ent0` on `low_ent0`'s actuator and contact randomisation: the
# stairs that the focus kept, on the damped course that the nominal model never crosses
# arm `replay_ent0`: `ent0` with the EKF's recorded error on the actor's observation (base
# velocity, angular velocity, gravity at every policy tick of 20 course runs of the default,
# trained/estimator_error/ekf_course.json), where `noise_ent0`'s white noise did not help
REPLAY=(env.error_replay.path=trained/estimator_error/ekf_course.npz)
what=${1:?train}
arm=${2:?off or on}
last=${3:-1100}
case $arm in off) extra=() ;; on) extra=("${ON[@]}") ;; narrow) extra=("${NARROW[@]}") ;;
  ent0) extra=(ppo.entropy_coef=0) ;;
  narrow_ent0) extra=("${NARROW[@]}" ppo.entropy_coef=0) ;;
  low_ent0|low_ent0_long) extra=("${LOW[@]}" ppo.entropy_coef=0) ;;
  lowfric_ent0) extra=("${LOW[@]}" env.randomization.friction=[0.15,0.7] ppo.entropy_coef=0) ;;
  noise_ent0) extra=("${NOISE[@]}" ppo.entropy_coef=0) ;;
  push_low_ent0) extra=("${LOW[@]}" "${PUSH[@]}" ppo.entropy_coef=0) ;;
  push2_low_ent0) extra=("${LOW[@]}" "${PUSH2[@]}" ppo.entropy_coef=0) ;;
  focus_ent0) extra=("${FOCUS[@]}" ppo.entropy_coef=0) ;;
  focus_low_ent0) extra=("${LOW[@]}" "${FOCUS[@]}" ppo.entropy_coef=0) ;;
  replay_ent0) extra=("${REPLAY[@]}" ppo.entropy_coef=0) ;;
  base) [[ $what == eval ]] || { echo "base is the shipped default: eval only" >&2; exit 2; } ;;
  *) echo "unknown arm $arm: off, on, narrow, ent0, narrow_ent0, low_ent0, low_ent0_long, lowfric_ent0, noise_ent0, push_low_ent0, push2_low_ent0, focus_ent0, focus_low_ent0 or replay_ent0 (or base, for eval)" >&2; exit 2 ;; esac
run=runs/actuator/$arm
if [[ $what == train ]]; then
  mkdir -p runs/actuator
  [[ -f $START ]] || git show 178cbff:trained/seeds/a1_vi_lat20_s1/checkpoint.pt > "$START"
  resume=$START
  if [[ $arm == low_ent0_long ]]; then
    resume=runs/actuator/low_ent0/checkpoint.pt
    require_iter "$resume" 1100
  fi
  [[ -f $run/checkpoint.pt ]] && resume=$run/checkpoint.pt
  left=$((last - $(checkpoint_iter "$resume")))
  if ((left > 0)); then
    $HC train --config configs/a1_vi_lat20.yaml --seed 1 "${extra[@]}" runner.save_interval=10 \
      runner.torch_threads=1 runner.iterations=$left --run-dir "$run" --resume "$resume" --no-progress
  fi
  require_iter "$run/checkpoint.pt" "$last"
  mkdir -p "trained/actuator_ab/$arm"
  cp "$run"/{metrics.csv,config.yaml} "trained/actuator_ab/$arm/"
  # archived: no optimiser state (the run keeps it for a resume)
  ${PY:-.venv/bin/python} -c "import sys; from hiercontrol.checkpoint import archive; archive(*sys.argv[1:])" \
    "$run/checkpoint.pt" "trained/actuator_ab/$arm/checkpoint.pt"
elif [[ $what == eval ]]; then
  ck=trained/actuator_ab/$arm/checkpoint.pt
  [[ $arm == base ]] && ck=default
  out=docs/results/actuator_ab/$arm
  part=${3:-all}
  mkdir -p "$out"
  W=${WORKERS:-1}
  todo() { [[ ($part == all || $part == "$1") && ! -s $out/$2 ]]; }  # written once: rerun = rm
  # the course floor as a rate on 50 starts no choice has seen (ground truth, nominal model)
  if todo course course_gt_100-149.json; then
    $HC eval course --policy "$ck" --starts 100-149 --workers "$W" --out "$out/course_gt_100-149.json"
  fi
  # the course on an actuator: damping 1 Nms/rad and friction loss 0.1 Nm on every leg joint
  if todo perturbed course_damped_100-119.json; then
    $HC eval course --policy "$ck" --starts 100-119 --workers "$W" \
      --perturb joint_damping=1,frictionloss=0.1 --out "$out/course_damped_100-119.json"
  fi
  # the model-error table at 2.0 m/s: flat ground, 10 m, 10 episodes a row (seeds 10000 + i)
  for p in nominal joint_damping=1 joint_damping=2 frictionloss=0.2 joint_damping=2,frictionloss=0.2 \
    armature=0.03 solref_timeconst=0.03 solref_timeconst=0.05; do
    f=model_2.0_$(echo "$p" | tr '=,' '__').json
    pert=(--perturb "$p"); [[ $p == nominal ]] && pert=()
    if todo model "$f"; then
      $HC eval grid --policy "$ck" --velocities 2.0 --heights 0 --length 10 --episodes 10 \
        --workers "$W" "${pert[@]}" --json > "$out/$f"
    fi
  done
  # no regression: flat ground at 1.0 / 2.0 / 2.2 m/s (seed 7, 10 s) and the 6 cm cell at 2.2 m/s
  if todo flat flat.jsonl; then
    for v in 1.0 2.0 2.2; do
      $HC run --policy "$ck" --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot
    done > "$out/flat.jsonl"
  fi
  if todo cell cell_2.2_0.06.json; then
    $HC eval grid --policy "$ck" --velocities 2.2 --heights 0.06 --episodes 50 --workers "$W" \
      --json > "$out/cell_2.2_0.06.json"
  fi
  # on the estimator, as a robot runs it: EKF with sensor noise, every segment >= 1.6 m/s,
  # never more than 1.0 m sideways
  if todo ekf course_ekf_100-119.json; then
    $HC eval course --policy "$ck" --starts 100-119 --estimator ekf --per-segment --floor 1.6 \
      --lateral-bound 1.0 --workers "$W" --out "$out/course_ekf_100-119.json"
  fi
  # the same without the EKF's standing gyro calibration (the estimator before it)
  if [[ $arm == base ]] && todo ekf course_ekf_nocal_100-119.json; then
    $HC eval course --policy "$ck" --starts 100-119 --estimator ekf --per-segment --floor 1.6 \
      --lateral-bound 1.0 --ekf gyro_calibration_s=0 --workers "$W" \
      --out "$out/course_ekf_nocal_100-119.json"
  fi
  # beyond the paper: the course at 2.5 m/s from four starts (the target: mean >= 2.2 from 3 of 4)
  if todo fast course_2.5_100-103.json; then
    $HC eval course --policy "$ck" --starts 100-103 --cmd-vel 2.5 --floor 2.2 --workers "$W" \
      --out "$out/course_2.5_100-103.json"
  fi
else
  echo "train or eval, not $what" >&2; exit 2
fi
