"""Train a few PPO iterations from Python and read the metrics back.

`hiercontrol.train` is `hiercontrol train`: a preset (or YAML file) with `KEY=VALUE`
overrides, into a run folder holding `config.yaml`, `metrics.csv` (one row per iteration) and
an atomic `checkpoint.pt`; the result is the last metrics row. The tiny env here (16 envs, 8
steps) only shows the API: the preset's recipe is 512 envs x 24 steps for 751 iterations.

    python examples/train_from_python.py [--iterations 2] [--run-dir runs/example]
"""

import argparse
import csv
import json
from pathlib import Path

import hiercontrol as hc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--iterations", type=int, default=2)
p.add_argument("--run-dir", default="runs/example_train")
args = p.parse_args()

tiny = ["env.num_envs=16", "runner.num_steps_per_env=8", "ppo.num_mini_batches=2"]
row = hc.train("a1_vi_lat20", overrides=tiny, iterations=args.iterations, run_dir=args.run_dir)
with open(Path(args.run_dir) / "metrics.csv") as f:
    rows = list(csv.DictReader(f))
for r in rows:
    print(
        f"iteration {r['iteration']}: mean reward {float(r['mean_reward']):.3f}, "
        f"curriculum v_cmd {float(r['curriculum_v_cmd']):.2f} m/s"
    )
# the checkpoint is a policy: run it for a moment on flat ground
out = hc.run(str(Path(args.run_dir) / "checkpoint.pt"), course="flat", cmd_vel=0.5, duration=0.5)
print(f"its checkpoint on flat ground: {out['mean_forward_velocity']:.2f} m/s, fell {out['fell']}")
print("summary " + json.dumps({"iterations": len(rows), "last_iteration": row["iteration"],
                               "run_fell": out["fell"]}))  # fmt: skip
