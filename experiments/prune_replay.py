"""How far the pruned training model moves a 2 s closed-loop replay, against the spread a 1e-6 rad
perturbation of the start pose causes on the unpruned model (the throughput study's yardstick).

    .venv/bin/python experiments/prune_replay.py

The last rows compare ``terrain.collision="boxes"`` with the heightfield for the piecewise-flat
kinds. A fixed closed-loop policy (the recipe's initial gains plus a small random linear
feedback on the observation), 4 envs, randomisation off, terrain height 5 cm; distance is
wrap-aware.
"""

from __future__ import annotations

import json

import numpy as np
import torch

from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv

GAINS = {"stance_kp": 40.0, "stance_kd": 2.2, "swing_kp": 28.0, "swing_kd": 0.7}


def replay(
    prune: bool,
    kinds: list[str],
    perturb: float = 0.0,
    steps: int = 100,
    collision: str = "heightfield",
) -> np.ndarray:
    """(steps, envs, 2): forward distance and base height after each policy step."""
    cfg = EnvConfig(num_envs=4, nthread=2, prune_model=prune, randomization={"enabled": False},
                    terrain={"kinds": kinds, "collision": collision})  # fmt: skip
    env = HierEnv(cfg, seed=5)
    env.curriculum.h[:] = 0.05
    env.reset_all()
    env.sim.state[:, env.sim.joint_qpos] += perturb
    base = torch.as_tensor(env.law.encode_gains(GAINS), dtype=torch.float32)
    w = 0.02 * torch.randn(67, 72, generator=torch.Generator().manual_seed(0))
    out = []
    for _ in range(steps):
        env.step(base + 0.3 * torch.tanh(env.get_observations()["policy"] @ w))
        out.append(np.c_[env.distance, env.sim.state[:, 3]])
    return np.array(out)


def main() -> None:
    rows = []
    for kinds in (["flat"], ["uneven"], ["stairs", "lateral_stairs", "uneven", "obstacles"]):
        ref = replay(False, kinds)
        spread = np.abs(replay(False, kinds, perturb=1e-6) - ref).max()
        moved = np.abs(replay(True, kinds) - ref).max()
        rows.append({"terrain": "+".join(kinds), "perturbation_1e-6_spread_m": float(spread),
                     "pruned_vs_unpruned_m": float(moved)})  # fmt: skip
    # stairs, lateral stairs and bars as boxes (terrain.collision): not the same surface (a box
    # has a vertical face where the heightfield ramps over one 2 cm cell)
    for kinds in (["stairs"], ["lateral_stairs"], ["obstacles"]):
        ref = replay(True, kinds)
        spread = np.abs(replay(True, kinds, perturb=1e-6) - ref).max()
        moved = np.abs(replay(True, kinds, collision="boxes") - ref).max()
        rows.append({"terrain": "+".join(kinds), "perturbation_1e-6_spread_m": float(spread),
                     "boxes_vs_heightfield_m": float(moved)})  # fmt: skip
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
