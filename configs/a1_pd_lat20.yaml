# hiercontrol train --config configs/a1_pd_lat20.yaml
# Omitted keys take the defaults of hiercontrol/training/config.py (the paper's values).
name: a1_pd_lat20
seed: 0
env:
  robot: a1
  law: fixed-pd
  latency_ms: 20
  num_envs: 1024
  episode_length_s: 20.0
runner:
  iterations: 1000
  num_steps_per_env: 24
  save_interval: 25
