"""``hiercontrol bench env``: throughput of the batched env against plain rollouts of the same work.

Baselines measured in the same run: ``raw`` re-runs ``mujoco.rollout`` on the very models,
start states and control rows the env produced (so ``ratio`` is the share of time the env spends
in MuJoCo); ``naive`` computes the law in numpy every 1 ms and calls ``mj_step`` env by env.
"""

from __future__ import annotations

import resource
import time

import mujoco
import numpy as np
import torch

from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import N_SIM, HierEnv


def bench_env(num_envs: int = 256, windows: int = 10, seed: int = 0) -> dict:
    """Env steps/s, physics steps/s, the raw and naive baselines, their ratios, peak RSS."""
    if windows < 2:
        raise ValueError(f"windows must be >= 2, got {windows}")
    env = HierEnv(EnvConfig(num_envs=num_envs), seed=seed)
    gen = torch.Generator().manual_seed(seed)

    def actions() -> torch.Tensor:
        return 0.3 * (2 * torch.rand(num_envs, env.num_actions, generator=gen) - 1)

    env.step(actions())  # warm-up: caches, thread pool
    recorded, t_env = [], 0.0
    for _ in range(windows):
        a = actions()
        t0 = time.perf_counter()
        env.step(a)
        t_env += time.perf_counter() - t0
        start, control = env.window.last_window
        recorded.append((start.copy(), control))

    sim, t_raw = env.sim, 0.0
    for start, control in recorded:
        t0 = time.perf_counter()
        sim._rollout.rollout(sim.models, sim.datas, start, control)
        t_raw += time.perf_counter() - t0

    t_naive, naive_steps = _naive(env, recorded[:2])
    physics = num_envs * N_SIM * windows
    out = {
        "num_envs": num_envs,
        "windows": windows,
        "nthread": sim.nthread,
        "env_steps_per_s": round(num_envs * windows / t_env, 1),
        "physics_steps_per_s": round(physics / t_env, 1),
        "raw_physics_steps_per_s": round(physics / t_raw, 1),
        "naive_physics_steps_per_s": round(naive_steps / t_naive, 1),
    }
    out["ratio"] = round(out["physics_steps_per_s"] / out["raw_physics_steps_per_s"], 3)
    out["speedup_vs_naive"] = round(
        out["physics_steps_per_s"] / out["naive_physics_steps_per_s"], 2
    )
    out["rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


def _naive(env: HierEnv, recorded) -> tuple[float, int]:
    """A Python loop over 1 ms steps: the law in numpy for all envs, then mj_step per env."""
    sim, law = env.sim, env.law
    datas = [mujoco.MjData(m) for m in sim.models]
    total, steps = 0.0, 0
    for start, control in recorded:
        for d, m, s in zip(datas, sim.models, start, strict=True):
            mujoco.mj_setState(m, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        kp, kd, bias = control[..., 12:24], control[..., 24:36], control[..., :12]
        t0 = time.perf_counter()
        for k in range(control.shape[1]):
            q = np.stack([d.qpos[sim.joint_qpos - 1] for d in datas])
            qd = np.stack([d.qvel[sim.joint_qvel - 1 - sim.nominal.nq] for d in datas])
            tau = law.clamp(bias[:, k] - kp[:, k] * q - kd[:, k] * qd)
            for d, m, t in zip(datas, sim.models, tau, strict=True):
                d.ctrl[:12] = t
                d.ctrl[12:] = 0.0
                mujoco.mj_step(m, d)
        total += time.perf_counter() - t0
        steps += len(datas) * control.shape[1]
    return total, steps
