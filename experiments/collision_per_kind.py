"""Physics µs per step of each training terrain kind, heightfield against boxes (terrain.collision).

    .venv/bin/python experiments/collision_per_kind.py [--num-envs 256]

Each variant records 3 env windows (random actions, terrain height 5 cm) and replays them with
``mujoco.rollout``; the variants are replayed in turn four times and the best time is kept, so
machine noise hits them alike. Run it on an idle machine.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from hiercontrol.training.bench_env import _replay
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.versions import versions


def record(kind: str, collision: str, n: int):
    cfg = EnvConfig(num_envs=n, terrain={"kinds": [kind], "collision": collision})
    env = HierEnv(cfg, seed=0)
    env.curriculum.h[:] = 0.05
    env.reset_all()
    gen = torch.Generator().manual_seed(0)
    windows = []
    for _ in range(4):
        env.step(0.3 * (2 * torch.rand(n, env.num_actions, generator=gen) - 1))
        start, control = env.window.last_window
        windows.append((start.copy(), control))
    return env.sim, windows[1:]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, default=256)
    n = p.parse_args().num_envs
    variants = {}
    for kind in ("flat", "stairs", "lateral_stairs", "obstacles", "uneven"):
        for collision in ("heightfield", "boxes"):
            variants[(kind, collision)] = record(kind, collision, n)
    best = dict.fromkeys(variants, np.inf)
    for _ in range(4):
        for key, (sim, windows) in variants.items():
            best[key] = min(best[key], _replay(sim, windows))
    rows = []
    for (kind, collision), t in best.items():
        sim, windows = variants[(kind, collision)]
        steps = n * windows[0][1].shape[1] * len(windows)
        us = 1e6 * t * sim.nthread / steps
        rows.append({"kind": kind, "collision": collision, "physics_us_per_step": round(us, 2)})
    print(json.dumps({"num_envs": n, "rows": rows, "versions": versions()}, indent=1))


if __name__ == "__main__":
    main()
