# hiercontrol train --config configs/a1_vi_lat20.yaml
# Omitted keys take the defaults of hiercontrol/training/config.py; docs/training.md lists
# where those depart from the paper (e.g. 512 envs here; the paper used 1024).
name: a1_vi_lat20
seed: 0
env:
  robot: a1
  law: variable-impedance
  latency_ms: 20
  num_envs: 512
  episode_length_s: 20.0
runner:
  iterations: 751  # the recipe's budget: 2.14 simulated days of 512 envs x 24 steps
  num_steps_per_env: 24
  save_interval: 25
