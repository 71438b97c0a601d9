"""``hiercontrol bench env --backend warp``: the MuJoCo Warp backend against the C backend.

The same training spec, start states and control rows on both; Warp on its device path
(``WarpSim.run_torch``: torch in and out, the state on the device), C MuJoCo through
``BatchedSim.run`` (``mujoco.rollout`` on all cores). With the ``env.backend`` config key also
``HierEnv.step`` on each backend, the env steps/s training sees.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from hiercontrol.robots import load_robot
from hiercontrol.sim.batched import BatchedSim
from hiercontrol.sim.warp_backend import (
    STAND_HEIGHT,
    STAND_Q,
    WarpSim,
    require_warp,
    training_spec,
    warp_versions,
)
from hiercontrol.terrains.periodic import TerrainConfig
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.terrain_bank import TerrainBank


def _bench_physics(robot, name, spec, cfg, num_envs, windows, device, height, seed) -> tuple:
    """(setup s, physics steps/s, overflowing worlds) of one backend on standing controls."""
    s_sub = 20
    t0 = time.perf_counter()
    sim: BatchedSim | WarpSim
    if name == "warp":
        sim = WarpSim(robot, num_envs, spec, device=device)
    else:
        sim = BatchedSim(robot, num_envs, spec)
    bank = TerrainBank(sim, cfg, num_envs, fit=True)
    ids = np.arange(num_envs)
    bank.regenerate(ids, np.full(num_envs, height), np.random.default_rng(seed))
    q = np.broadcast_to(np.tile(STAND_Q, 4), (num_envs, 12))
    base = np.zeros((num_envs, 3))
    base[:, 2] = STAND_HEIGHT + bank.height(ids, base[:, 0], base[:, 1])
    sim.reset_envs(ids, q, base)
    kp, kd = np.full((num_envs, s_sub, 12), 40.0), np.full((num_envs, s_sub, 12), 1.0)
    ctrl = sim.affine_controls(kp, kd, kp * q[:, None])
    if isinstance(sim, WarpSim):  # the device path: torch in, torch out, on the device
        ctrl_t = torch.as_tensor(ctrl, dtype=torch.float32, device=sim.torch_device)

        def window():
            return sim.run_torch(ctrl_t)
    else:

        def window():
            return sim.run(ctrl)

    window()  # warm-up: compilation, graph capture, thread pool
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(windows):
        window()
    rate = num_envs * s_sub * windows / (time.perf_counter() - t0)
    overflow = int((sim.overflow() != 0).sum()) if isinstance(sim, WarpSim) else 0
    return setup, rate, overflow


def _bench_env(name, num_envs, windows, device, terrain_cfg, height, seed) -> float | None:
    """Env steps/s of ``HierEnv`` on ``name`` (None until the env has ``env.backend``)."""
    if "backend" not in EnvConfig.model_fields:
        return None
    extra = {"backend": "warp", "device": device} if name == "warp" else {}
    env = HierEnv(EnvConfig(num_envs=num_envs, terrain=terrain_cfg, **extra), seed=seed)
    if height:
        env.curriculum.h[:] = height
        env.reset_all()
    gen = torch.Generator().manual_seed(seed)

    def actions():
        return 0.3 * (2 * torch.rand(num_envs, env.num_actions, generator=gen) - 1)

    env.step(actions())  # warm-up
    t0 = time.perf_counter()
    for _ in range(windows):
        env.step(actions())
    return num_envs * windows / (time.perf_counter() - t0)


def bench_warp(
    num_envs: int = 256,
    windows: int = 5,
    device: str = "cpu",
    terrain: str = "flat",
    height: float = 0.05,
    collision: str | None = None,
    seed: int = 0,
    robot_name: str = "a1",
    env: bool = True,
) -> dict:
    """The Warp backend against the C backend on this machine, the same spec and work.

    Physics: ``windows`` windows of 20 steps of standing affine controls after a warm-up
    window, Warp on its device path (torch in and out) against ``BatchedSim.run``
    (``mujoco.rollout``, all cores); ``*_physics_env_steps_per_s`` = physics steps / 20.
    ``env``: also ``HierEnv.step`` on each backend with random actions (``*_env_steps_per_s``,
    the number training sees; needs the ``env.backend`` config key, else null).
    ``terrain`` "mixed": every env its training kind at ``height`` m.
    """
    require_warp()
    if terrain not in ("flat", "mixed"):
        raise ValueError(f"terrain must be 'flat' or 'mixed', got {terrain!r}")
    if windows < 1:
        raise ValueError(f"windows must be >= 1, got {windows}")
    robot = load_robot(robot_name)
    tkw: dict[str, Any] = {"kinds": ("flat",)} if terrain == "flat" else {}
    if collision is not None:
        tkw["collision"] = collision
    cfg = TerrainConfig(**tkw)
    spec = training_spec(robot, cfg)
    h = height if terrain == "mixed" else 0.0
    out: dict[str, Any] = {
        "num_envs": num_envs, "windows": windows, "device": device, "terrain": terrain
    }  # fmt: skip
    out["height"] = h
    rates = {}
    for name in ("mujoco", "warp"):
        setup, rate, overflow = _bench_physics(
            robot, name, spec, cfg, num_envs, windows, device, h, seed
        )
        rates[name] = rate
        out[f"{name}_setup_s"] = round(setup, 2)
        out[f"{name}_physics_steps_per_s"] = round(rate, 1)
        out[f"{name}_physics_env_steps_per_s"] = round(rate / 20, 1)
        if name == "warp":
            out["warp_overflow_worlds"] = overflow
    out["physics_ratio_warp_to_mujoco"] = round(rates["warp"] / rates["mujoco"], 3)
    if env:
        env_rates = {
            name: _bench_env(name, num_envs, windows, device, cfg.model_dump(), h, seed)
            for name in ("mujoco", "warp")
        }
        for name, r in env_rates.items():
            out[f"{name}_env_steps_per_s"] = None if r is None else round(r, 1)
        warp, mj = env_rates["warp"], env_rates["mujoco"]
        out["env_ratio_warp_to_mujoco"] = (
            round(warp / mj, 3) if warp is not None and mj is not None else None
        )
    out["warp_versions"] = warp_versions(device)
    return out
