# hiercontrol: 0.1.0
# commit: 08088c6bbedc5448dc9de5408d114e65f6d8ae12
# mujoco: 4.0.1
# pin: 4.1.0
# example-robot-data: 6.0.0
# rsl-rl-lib: 6.1.0
# torch: 2.13.0+cpu
# numpy: 2.4.6
# pydantic: 2.14.4
# array-api-compat: 1.16.0
# mujoco-warp: 4.0.0
# numba: 0.68.1
# cpu: AMD EPYC (x86_64, avx2)
name: a1_vi_lat20
seed: 1
env:
  robot: a1
  law: variable-impedance
  physics_hz: 1000
  policy_hz: 50
  latency_ms: 20
  num_envs: 512
  nthread: null
  episode_length_s: 20.0
  init_joint_noise: 0.05
  terrain:
    kinds:
    - stairs
    - lateral_stairs
    - uneven
    - obstacles
    length: 8.0
    width: 2.0
    margin: 1.0
    margin_y: 0.5
    resolution: 0.02
    start_flat: 0.5
    stair_run: 0.3
    stair_steps: null
    uneven_sampling: 0.04
    obstacle_width: 0.1
    obstacle_spacing:
    - 0.8
    - 1.6
    lateral_stair_length: 1.0
    max_elevation: 2.0
    base_thickness: 0.1
    floor_z: -0.01
    rgba:
    - 0.55
    - 0.55
    - 0.6
    - 1.0
    collision: heightfield
    box_pool: 32
  reference:
    h_torso_ref: 0.3
    period: 0.25
    stance_ratio: 0.3
    h_raise: 0.12
    x_foot0: 0.0
    y_foot0: 0.08
    phase_offsets:
    - 0.0
    - 0.5
    - 0.5
    - 0.0
    vx_min: -1.0
    vx_max: 3.0
    vx_step: 0.05
    vy_max: 0.0
    vy_step: 0.05
    phase_samples: 400
    lift_share: 0.2
    land_share: 0.2
    gravity_feedforward: true
  randomization:
    friction:
    - 0.3
    - 0.7
    gravity_roll:
    - -0.1
    - 0.1
    gravity_pitch:
    - -0.2
    - 0.2
    mass_scale:
    - 0.6
    - 1.4
    joint_damping: null
    frictionloss: null
    armature: null
    motor_strength: null
    solref_timeconst: null
    enabled: true
  obs_noise:
    base_lin_vel: 0.0
    base_ang_vel: 0.0
    gravity: 0.0
    joint_pos: 0.0
    joint_vel: 0.0
  error_replay:
    path: trained/estimator_error/ekf_course.npz
    scale: 1.0
  push:
    interval_s: 0.0
    lin_vel: 0.5
    ang_vel: 0.5
  reward:
    lin:
      weight: 3.0
      scale: 0.02
    rot:
      weight: 1.0
      scale: 0.01
    yaw:
      weight: 2.0
      scale: 0.01
    ori:
      weight: 2.0
      scale: 0.02
    h:
      weight: 0.5
      scale: 0.05
    jpos:
      weight: 0.5
      scale: 0.05
    torq:
      weight: -0.001
      scale: null
    jerk:
      weight: -0.5
      scale: null
    vjerk:
      weight: -0.5
      scale: null
    extra: {}
    clip_at_zero: true
  curriculum:
    enabled: true
    sigma: 0.64
    v_max: 3.0
    h_max: 0.1
    v_init: 0.5
    h_init: 0.0
    v_noise: 0.1
    v_step: 0.3
    h_noise: 0.005
    h_step: 0.01
    len_success: 0.9
    len_fail: 0.5
    v_margin_success: 0.2
    v_margin_fail: 0.5
    h_score: paper
    focus_share: 0.0
    focus_v:
    - 2.0
    - 2.4
    focus_h:
    - 0.05
    - 0.07
  max_joint_speed: 100.0
  prune_model: true
  reward_scale: 0.02
  critic_pending_action: true
  backend: mujoco
  device: cpu
ppo:
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.0
  learning_rate: 0.0003
  max_grad_norm: 1.0
  schedule: fixed
  desired_kl: 0.01
  init_std: 0.5
  symmetry:
    augment: false
    mirror_loss_coeff: 0.0
actor:
  gains:
    stance_kp: 40.0
    stance_kd: 2.2
    swing_kp: 28.0
    swing_kd: 0.7
  last_layer_gain: 0.01
  std_groups:
    gains: 0.4
    feedforward: 0.1
runner:
  iterations: 350
  num_steps_per_env: 24
  save_interval: 10
  hidden_dims:
  - 256
  - 256
  - 128
  - 128
  logger: tensorboard
  torch_threads: 1
  keep_checkpoints: false
