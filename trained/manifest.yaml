# What each trained policy is. `experiments/manifest.py` renders MANIFEST.md from this file and
# checks it against the folders (tests/test_manifest.py): law, latency, seed, iterations and
# simulated days are read from each checkpoint; the command and headline are written here, each
# headline with the result file it comes from.
default: a1_vi_lat20_s1
policies:
- folder: a1_vi_lat20_s1
  what: the shipped default (trained/default links here); the 20 ms preset, seed 1
  command: bash experiments/ablation_seed.sh vi_lat20 1
  headline: course floor 22/30 = 73 % [56, 86] from perturbed starts 0-29
  source: docs/results/course_rate/table.md
- folder: a1_vi_lat20_s0
  what: the 20 ms variable-impedance preset, seed 0 (the default until 2026-12-21)
  command: hiercontrol train --config configs/a1_vi_lat20.yaml runner.torch_threads=1 (COMMAND.md)
  headline: course floor 3/30 = 10 % [3, 26]
  source: docs/results/course_rate/table.md
- folder: a1_vi_lat0_s0
  what: variable impedance, 0 ms latency, seed 0
  command: hiercontrol train --config configs/a1_vi_lat0.yaml runner.torch_threads=1 (COMMAND.md)
  headline: course floor 9/10 = 90 % [60, 98]
  source: docs/results/course_rate/table.md
- folder: a1_vi_lat0_s1
  what: variable impedance, 0 ms latency, seed 1
  command: bash experiments/ablation_seed.sh vi_lat0 1
  headline: course floor 6/10 = 60 % [31, 83]
  source: docs/results/course_rate/table.md
- folder: a1_pd_lat20_s0
  what: the fixed-PD baseline (kp 28, kd 0.7), 20 ms latency, seed 0
  command: hiercontrol train --config configs/a1_pd_lat20.yaml runner.torch_threads=1 (COMMAND.md)
  headline: course floor 0/10 = 0 % [0, 28]
  source: docs/results/course_rate/table.md
- folder: a1_pd_lat20_s1
  what: the fixed-PD baseline, 20 ms latency, seed 1
  command: bash experiments/ablation_seed.sh pd_lat20 1
  headline: course floor 1/10 = 10 % [2, 40]
  source: docs/results/course_rate/table.md
- folder: a1_pd_lat0_s0
  what: the fixed-PD baseline, 0 ms latency, seed 0
  command: hiercontrol train --config configs/a1_pd_lat0.yaml runner.torch_threads=1 (COMMAND.md)
  headline: course floor 0/10 = 0 % [0, 28]
  source: docs/results/course_rate/table.md
- folder: a1_pd_lat0_s1
  what: the fixed-PD baseline, 0 ms latency, seed 1
  command: bash experiments/ablation_seed.sh pd_lat0 1
  headline: course floor 1/10 = 10 % [2, 40]
  source: docs/results/course_rate/table.md
- folder: actuator_ab/off
  what: actuator A/B control arm from the default (iteration 750 + 350), the nominal model
  command: bash experiments/actuator_ab.sh train off
  headline: course floor 17/50 = 34 % [22, 48] from starts 100-149 (ground truth)
  source: docs/results/actuator_ab/off/course_gt_100-149.json
- folder: actuator_ab/on
  what: actuator A/B arm from the default (iteration 750 + 350), joint damping, friction loss, armature, motor strength and contact softness randomised
  command: bash experiments/actuator_ab.sh train on
  headline: course floor 19/50 = 38 % [26, 52] from starts 100-149 (ground truth)
  source: docs/results/actuator_ab/on/course_gt_100-149.json
- folder: actuator_ab/ent0
  what: actuator A/B arm from the default (iteration 750 + 350), the nominal model without the entropy bonus (ppo.entropy_coef=0)
  command: bash experiments/actuator_ab.sh train ent0
  headline: course floor 35/50 = 70 % [56, 81] from starts 100-149 (ground truth); EKF 12/20
  source: docs/results/actuator_ab/ent0/course_gt_100-149.json
- folder: actuator_ab/narrow_ent0
  what: actuator A/B arm from the default (iteration 750 + 350), ent0's recipe with joint damping, friction loss, armature, motor strength and contact softness (U[0.015, 0.03] s) randomised
  command: bash experiments/actuator_ab.sh train narrow_ent0
  headline: course floor 0/50 from starts 100-149 (ground truth); damped course (damping 1 + friction loss 0.1) 10/20
  source: docs/results/actuator_ab/narrow_ent0/course_gt_100-149.json
- folder: actuator_ab/low_ent0
  what: actuator A/B arm from the default (iteration 750 + 350), narrow_ent0 with half its damping and friction-loss ranges (U[0, 1.2] Nms/rad, U[0, 0.15] Nm)
  command: bash experiments/actuator_ab.sh train low_ent0
  headline: course floor 11/50 = 22 % [13, 35] from starts 100-149 (ground truth); damped course (damping 1 + friction loss 0.1) 5/20
  source: docs/results/actuator_ab/low_ent0/course_gt_100-149.json
- folder: actuator_ab/low_ent0_long
  what: actuator A/B arm low_ent0 trained on from its iteration 1100 to 1450 (the same terms, its optimiser state)
  command: bash experiments/actuator_ab.sh train low_ent0_long 1450
  headline: course floor 15/50 = 30 % [19, 44] from starts 100-149 (ground truth); damped course (damping 1 + friction loss 0.1) 2/20
  source: docs/results/actuator_ab/low_ent0_long/course_gt_100-149.json
- folder: actuator_ab/lowfric_ent0
  what: actuator A/B arm low_ent0 with the ground friction drawn from U[0.15, 0.7] (Table 2 U[0.3, 0.7]), from the default's iteration 750
  command: bash experiments/actuator_ab.sh train lowfric_ent0
  headline: course floor 8/50 = 16 % [8, 29] from starts 100-149 (ground truth); damped course 0/20; EKF course 6/20
  source: docs/results/actuator_ab/lowfric_ent0/course_gt_100-149.json
- folder: actuator_ab/noise_ent0
  what: A/B arm ent0 with the actor's observation carrying the deployed estimator's error (env.obs_noise), from the default's iteration 750
  command: bash experiments/actuator_ab.sh train noise_ent0
  headline: course floor 30/50 = 60 % [46, 72] from starts 100-149 (ground truth); EKF course 8/20; damped course 0/20
  source: docs/results/actuator_ab/noise_ent0/course_gt_100-149.json
- folder: actuator_ab/push_low_ent0
  what: A/B arm low_ent0 with pushes (env.push 4 s apart, 0.5 m/s, 1 rad/s), from the default's iteration 750
  command: bash experiments/actuator_ab.sh train push_low_ent0
  headline: course floor 20/50 = 40 % [28, 54] from starts 100-149 (ground truth); damped course 0/20; EKF course 4/20
  source: docs/results/actuator_ab/push_low_ent0/course_gt_100-149.json
- folder: actuator_ab/push2_low_ent0
  what: A/B arm low_ent0 with pushes (env.push 2 s apart, 0.5 m/s, 2 rad/s), from the default's iteration 750
  command: bash experiments/actuator_ab.sh train push2_low_ent0
  headline: course floor 13/50 = 26 % [16, 40] from starts 100-149 (ground truth); slippery patch alone 7/20
  source: docs/results/actuator_ab/push2_low_ent0/course_gt_100-149.json
- folder: actuator_ab/focus_ent0
  what: A/B arm ent0 with a quarter of the envs held at 2.0-2.4 m/s on 5-7 cm (env.curriculum.focus_share=0.25), from the default's iteration 750
  command: bash experiments/actuator_ab.sh train focus_ent0
  headline: course floor 37/50 = 74 % [60, 84] from starts 100-149 (ground truth), no stairs fall; damped course 0/20; EKF course 10/20
  source: docs/results/actuator_ab/focus_ent0/course_gt_100-149.json
- folder: finetune/paper
  what: fine-tune A/B arm from the default, the paper's curriculum (eq. 6)
  command: bash experiments/finetune_ab.sh train paper
  headline: course floor 21/30; four grid cells 73/80
  source: docs/results/finetune_ab/course_table.md
- folder: finetune/survival
  what: fine-tune A/B arm from the default, env.curriculum.h_score=survival
  command: bash experiments/finetune_ab.sh train survival
  headline: course floor 24/30; four grid cells 79/80
  source: docs/results/finetune_ab/course_table.md
- folder: levers/base
  what: lever A/B arm base from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train base
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/bias_init
  what: lever A/B arm bias_init from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train bias_init
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/adaptive_lr
  what: lever A/B arm adaptive_lr from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train adaptive_lr
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/reward_scale
  what: lever A/B arm reward_scale from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train reward_scale
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/pending_action
  what: lever A/B arm pending_action from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train pending_action
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/std_groups
  what: lever A/B arm std_groups from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train std_groups
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/envs_1024
  what: lever A/B arm envs_1024 from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train envs_1024
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/symmetry
  what: lever A/B arm symmetry from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train symmetry
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/h_survival
  what: lever A/B arm h_survival from scratch (experiments/levers.tsv)
  command: bash experiments/lever_ab.sh train h_survival
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/a1_pd_lat20-base
  what: lever A/B arm a1_pd_lat20-base from scratch (experiments/levers.tsv)
  command: PRESET=a1_pd_lat20 bash experiments/lever_ab.sh train base
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/a1_pd_lat20-offsets_std
  what: lever A/B arm a1_pd_lat20-offsets_std from scratch (experiments/levers.tsv)
  command: PRESET=a1_pd_lat20 bash experiments/lever_ab.sh train offsets_std
  headline: see the lever table of docs/training.md
  source: docs/results/levers
- folder: levers/a1_pd_lat20-adaptive_lr
  what: lever A/B arm a1_pd_lat20-adaptive_lr from scratch (experiments/levers.tsv)
  command: PRESET=a1_pd_lat20 bash experiments/lever_ab.sh train adaptive_lr
  headline: see the lever table of docs/training.md
  source: docs/results/levers
