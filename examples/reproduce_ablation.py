"""Reproduce the paper's ablation (Fig. 11, Fig. 12, the latency cross) on the public API.

Four presets: variable impedance (vi) or fixed PD (pd, kp 28, kd 0.7) x 20 or 0 ms latency,
trained at an equal budget, then each evaluated through the 1 kHz controller on random uneven
ground: Fig. 11's hard region (>= 2.4 m/s or >= 8 cm), Fig. 12's tracking at 3.0 m/s on 6 cm,
and each 20 ms policy deployed at 0 ms and the other way round. Prints the claims table.

    python examples/reproduce_ablation.py --trained    # the committed policies (trained/*_s0)
    python examples/reproduce_ablation.py --iterations 751 --episodes 20   # train them anew
    python examples/reproduce_ablation.py --quick      # a minute: tiny training, one episode

The full run at the recipe's budget takes hours per preset on 2 cores (docs/ablation.md has
the committed results and their commands).
"""

import argparse
import json
from pathlib import Path

import hiercontrol as hc

PRESETS = ("a1_vi_lat20", "a1_vi_lat0", "a1_pd_lat20", "a1_pd_lat0")
ROOT = Path(__file__).resolve().parents[1]

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--trained", action="store_true", help="evaluate trained/PRESET_s0, no training")
p.add_argument("--iterations", type=int, default=751, help="training budget per preset")
p.add_argument("--episodes", type=int, default=10, help="episodes per grid cell")
p.add_argument("--run-dir", default="runs/ablation")
p.add_argument("--quick", action="store_true", help="1 iteration of 8 envs, 1 episode, 2 cells")
p.add_argument("--workers", type=int, default=1)
args = p.parse_args()

hard = {"velocities": [2.4, 2.8], "heights": [0.04, 0.08]}
track = {"velocities": [3.0], "heights": [0.06]}
if args.quick:
    args.iterations, args.episodes = 1, 1
    hard = {"velocities": [2.4], "heights": [0.08]}

policies = {}
for name in PRESETS:  # train (or pick) each preset at the same budget
    if args.trained:
        policies[name] = str(ROOT / "trained" / f"{name}_s0" / "checkpoint.pt")
        continue
    run_dir = Path(args.run_dir) / name
    tiny = ["env.num_envs=8", "runner.num_steps_per_env=4", "ppo.num_mini_batches=2"]
    hc.train(name, overrides=tiny if args.quick else [], iterations=args.iterations,
             run_dir=run_dir)  # fmt: skip
    policies[name] = str(run_dir / "checkpoint.pt")


def success(policy: str, cells: dict, latency_ms: float | None = None) -> float:
    """Mean success over the cells (each ``args.episodes`` episodes, the same seeds for all)."""
    length = 3.0 if args.quick else 10.0
    res = hc.evaluate(policy, "grid", episodes=args.episodes, length=length,
                      latency_ms=latency_ms, workers=args.workers, **cells)  # fmt: skip
    return sum(c["success_rate"] for c in res["cells"]) / len(res["cells"])


hard_rate = {n: success(ck, hard) for n, ck in policies.items()}
track_rate = {n: success(ck, track) for n, ck in policies.items()}
cross = {n: success(ck, hard, latency_ms=0.0 if "lat20" in n else 20.0)
         for n, ck in policies.items()}  # fmt: skip

rows = [
    ("Fig. 11: VI beats PD in the hard region, 20 ms", hard_rate["a1_vi_lat20"],
     hard_rate["a1_pd_lat20"]),
    ("Fig. 11: VI beats PD in the hard region, 0 ms", hard_rate["a1_vi_lat0"],
     hard_rate["a1_pd_lat0"]),
    ("Fig. 12: VI tracks 3.0 m/s on 6 cm more often, 20 ms", track_rate["a1_vi_lat20"],
     track_rate["a1_pd_lat20"]),
    ("latency costs VI (0 ms vs 20 ms)", hard_rate["a1_vi_lat0"], hard_rate["a1_vi_lat20"]),
    ("latency costs PD (0 ms vs 20 ms)", hard_rate["a1_pd_lat0"], hard_rate["a1_pd_lat20"]),
    ("deployed at the other latency: VI 20 ms policy at 0 ms vs PD's", cross["a1_vi_lat20"],
     cross["a1_pd_lat20"]),
]  # fmt: skip
print("| claim | first | second | holds |\n| --- | --- | --- | --- |")
for claim, a, b in rows:
    print(f"| {claim} | {a:.0%} | {b:.0%} | {'yes' if a > b else 'no'} |")
print(f"({args.episodes} episodes a cell; first > second is the claim)")
print("summary " + json.dumps({"hard": hard_rate, "track": track_rate, "cross": cross}))
