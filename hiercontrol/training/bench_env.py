"""``hiercontrol bench env``: throughput of the batched env against plain rollouts of the same work.

Baselines measured in the same run, each window's right after it: ``raw`` re-runs
``mujoco.rollout`` on the very models, start states and control rows the env produced (so
``ratio`` is the share of time the env spends in MuJoCo); ``unpruned`` replays the same rows
on the full robot model (every sensor, islands on; ``speedup_vs_unpruned``); ``naive``
computes the law in numpy every 1 ms and calls ``mj_step`` env by env. ``terrain`` "flat" is
the curriculum's start; "mixed" gives every env its terrain kind (stairs, lateral stairs,
uneven, obstacles) at ``height``; ``collision`` overrides ``terrain.collision`` (heightfield or
boxes for the piecewise-flat kinds).
"""

from __future__ import annotations

import resource
import time
from typing import Any

import mujoco
import numpy as np
import torch

from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv


def _env(
    num_envs: int, terrain: str, height: float, seed: int, prune: bool, collision: str | None
) -> HierEnv:
    tcfg = EnvConfig().terrain.model_dump()
    if terrain == "flat":
        tcfg["kinds"] = ["flat"]
    if collision is not None:
        tcfg["collision"] = collision
    env = HierEnv(EnvConfig(num_envs=num_envs, prune_model=prune, terrain=tcfg), seed=seed)
    if terrain == "mixed":
        env.curriculum.h[:] = height
        env.reset_all()
    return env


def bench_env(
    num_envs: int = 256,
    windows: int = 10,
    seed: int = 0,
    terrain: str = "flat",
    height: float = 0.05,
    collision: str | None = None,
) -> dict:
    """Env steps/s, physics steps/s, the raw, unpruned and naive baselines, ratios, peak RSS."""
    if windows < 2:
        raise ValueError(f"windows must be >= 2, got {windows}")
    if terrain not in ("flat", "mixed"):
        raise ValueError(f"terrain must be 'flat' or 'mixed', got {terrain!r}")
    if not 0.0 <= height <= 0.2:
        raise ValueError(f"height must be in [0, 0.2] m, got {height}")
    env = _env(num_envs, terrain, height, seed, prune=True, collision=collision)
    gen = torch.Generator().manual_seed(seed)

    def actions() -> torch.Tensor:
        return 0.3 * (2 * torch.rand(num_envs, env.num_actions, generator=gen) - 1)

    for _ in range(2):  # warm-up: caches, thread pool (the first window after one still lags)
        env.step(actions())
    sim = env.sim
    full = _env(num_envs, terrain, height, seed, False, collision).sim  # same seed: same maps
    recorded, t_env, t_raw, t_full, shares = [], 0.0, 0.0, 0.0, []
    for _ in range(windows):
        a = actions()
        t0 = time.perf_counter()
        env.step(a)
        dt_env = time.perf_counter() - t0
        t_env += dt_env
        assert env.window.last_window is not None  # every affine window records its own
        start, control = env.window.last_window
        recorded.append((start.copy(), control))
        # each window's baselines right after it: a shared machine's speed drifts over a run
        dt_raw = _replay(sim, recorded[-1:])
        t_raw += dt_raw
        shares.append(dt_raw / dt_env)
        t_full += _replay(full, recorded[-1:])

    t_naive, naive_steps = _naive(env, recorded[:2])
    physics = num_envs * env.rates.policy_decimation * windows
    out: dict[str, Any] = {
        "num_envs": num_envs,
        "windows": windows,
        "terrain": terrain,
        "height": height if terrain == "mixed" else 0.0,
        "collision": env.cfg.terrain.collision,
        "nthread": sim.nthread,
        "env_steps_per_s": round(num_envs * windows / t_env, 1),
        "physics_steps_per_s": round(physics / t_env, 1),
        "raw_physics_steps_per_s": round(physics / t_raw, 1),
        "naive_physics_steps_per_s": round(naive_steps / t_naive, 1),
    }
    out["physics_us_per_step"] = round(1e6 * t_raw * sim.nthread / physics, 2)
    out["unpruned_physics_us_per_step"] = round(1e6 * t_full * sim.nthread / physics, 2)
    out["speedup_vs_unpruned"] = round(t_full / t_raw, 3)
    # the median window's share of time in MuJoCo: robust to a slow window on a shared VM
    out["ratio"] = round(float(np.median(shares)), 3)
    out["ratio_of_totals"] = round(t_raw / t_env, 3)
    out["speedup_vs_naive"] = round(
        out["physics_steps_per_s"] / out["naive_physics_steps_per_s"], 2
    )
    out["rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


def _replay(sim, recorded) -> float:
    """Seconds to re-run the recorded windows with ``mujoco.rollout`` (best of two passes)."""
    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        for start, control in recorded:
            sim._rollout.rollout(sim.models, sim.datas, start, control)
        best = min(best, time.perf_counter() - t0)
    return best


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
