"""What one PPO update of the default preset costs on this CPU, and how close to its peak it runs.

.venv/bin/python experiments/ppo_update_cost.py [--threads 1]

The update is ``ppo.num_learning_epochs`` x ``ppo.num_mini_batches`` gradient steps through the
actor (Table 1's 67 observations -> 72 actions) and the critic (145 inputs -> 1) of
``runner.hidden_dims``; this times the same steps on random data (Adam, the MLPs' forward and
backward) and prints seconds per update and GFLOP/s (2 x 3 x multiply-adds per sample: forward,
and backward at about twice the forward).
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from hiercontrol.training.config import TrainConfig


def mlp(dims: list[int]) -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    for a, b in zip(dims, dims[1:], strict=False):
        layers += [torch.nn.Linear(a, b), torch.nn.ELU()]
    return torch.nn.Sequential(*layers[:-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = TrainConfig.from_yaml("configs/a1_vi_lat20.yaml")
    hidden = list(cfg.runner.hidden_dims)
    actor, critic = mlp([67, *hidden, 72]), mlp([145, *hidden, 1])
    opt = torch.optim.Adam([*actor.parameters(), *critic.parameters()], lr=3e-4)
    samples = cfg.env.num_envs * cfg.runner.num_steps_per_env
    steps = cfg.ppo.num_learning_epochs * cfg.ppo.num_mini_batches
    batch = samples // cfg.ppo.num_mini_batches
    xa, xc = torch.randn(batch, 67), torch.randn(batch, 145)
    best = float("inf")
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            loss = actor(xa).pow(2).mean() + critic(xc).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        best = min(best, time.perf_counter() - t0)
    macs = sum(m.in_features * m.out_features for net in (actor, critic) for m in net
               if isinstance(m, torch.nn.Linear))  # fmt: skip
    flops = 6 * macs * batch * steps
    print(json.dumps({"threads": args.threads, "samples": samples, "gradient_steps": steps,
                      "seconds_per_update": round(best, 3),
                      "gflop_per_s": round(flops / best / 1e9, 1)}))  # fmt: skip


if __name__ == "__main__":
    main()
