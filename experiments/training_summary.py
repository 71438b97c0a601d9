"""Summarise a training run from its metrics.csv (the numbers quoted in docs/training.md).

.venv/bin/python experiments/training_summary.py trained/a1_vi_lat20_s0/metrics.csv
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics


def summary(path: str, last: int = 10) -> dict:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    tail = rows[-last:]

    def mean(key: str) -> float:
        vals = [float(r[key]) for r in tail if r[key] not in ("", "nan")]
        return round(sum(vals) / len(vals), 4) if vals else float("nan")

    end = rows[-1]
    lrs = [float(r["learning_rate"]) for r in rows]
    # wall_seconds restarts at every resume: sum each segment's last value
    wall, prev, resumed = 0.0, 0.0, []
    for r in rows:
        w = float(r["wall_seconds"])
        if w < prev:
            wall += prev
            resumed.append(int(r["iteration"]))
        prev = w
    wall += prev
    return {
        "iterations": int(end["iteration"]) + 1,
        "env_steps": int(end["env_steps"]),
        "simulated_days": round(float(end["sim_seconds"]) / 86400, 3),
        "wall_hours_total": round(wall / 3600, 3),
        "wall_hours_last_segment": round(float(end["wall_seconds"]) / 3600, 3),
        # a resume starts every env's episode afresh (env state is not checkpointed)
        "resumed_at": resumed,
        f"last{last}_episode_return": mean("episode_return"),
        f"last{last}_episode_length_s": mean("episode_length_s"),
        f"last{last}_mean_forward_velocity": mean("mean_forward_velocity"),
        f"last{last}_episode_forward_velocity": mean("episode_forward_velocity"),
        f"last{last}_curriculum_v_cmd": mean("curriculum_v_cmd"),
        f"last{last}_curriculum_h": mean("curriculum_h"),
        # one iteration's two parts; they depend on what else the machine ran
        "median_collect_s": round(statistics.median(float(r["collect_s"]) for r in rows), 2),
        "median_update_s": round(statistics.median(float(r["update_s"]) for r in rows), 2),
        "first_episode_return": float(rows[min(2, len(rows) - 1)]["episode_return"]),
        "median_learning_rate": float(f"{statistics.median(lrs):.3g}"),
        # rsl-rl's adaptive schedule clips the rate at 1e-5
        "learning_rate_floor_share": round(sum(lr <= 1.0001e-5 for lr in lrs) / len(lrs), 3),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("metrics", nargs="?", default="trained/a1_vi_lat20_s0/metrics.csv")
    parser.add_argument("--last", type=int, default=10, help="rows the last-N means cover")
    args = parser.parse_args()
    print(json.dumps(summary(args.metrics, args.last)))
