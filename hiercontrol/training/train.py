"""``hiercontrol train``: PPO (rsl-rl) on :class:`HierEnv`; logs, metrics, resumable checkpoints."""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from hiercontrol.training import checkpoint
from hiercontrol.training.config import TrainConfig
from hiercontrol.training.env import HierEnv

METRICS = (
    "iteration", "env_steps", "sim_seconds", "wall_seconds", "steps_per_s", "mean_reward",
    "episode_return", "episode_length_s",
    "mean_forward_velocity", "episode_forward_velocity", "curriculum_v_cmd", "curriculum_h",
    "fell_share", "diverged_total", "value_loss", "surrogate_loss", "action_std", "learning_rate",
)  # fmt: skip


def _check_fits(ckpt: dict, cfg: TrainConfig, env: HierEnv) -> None:
    """A checkpoint must come from the same law, robot and observation sizes."""
    old = ckpt["config"]["env"]
    for key in ("robot", "law"):
        if old[key] != getattr(cfg.env, key):
            raise ValueError(
                f"checkpoint was trained with env.{key}={old[key]!r}, the config says "
                f"{getattr(cfg.env, key)!r}"
            )
    w = ckpt["actor_state_dict"].get("mlp.0.weight")
    obs_dim = env.get_observations()["policy"].shape[1]
    if w is not None and w.shape[1] != obs_dim:
        raise ValueError(
            f"checkpoint actor takes {w.shape[1]} observations, the env gives {obs_dim}"
        )


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    resume: str | Path | None = None,
    progress: bool = True,
) -> dict:
    """Train for ``cfg.runner.iterations`` more iterations; returns the last metrics row.

    Checkpoints (``checkpoint.pt``, atomic) every ``save_interval`` iterations, at the end and on
    Ctrl-C; ``resume`` continues the iteration count, optimiser, curriculum and random state.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(os.cpu_count() or 1)  # rollout and update alternate: no contention
    env = HierEnv(cfg.env, seed=cfg.seed)
    runner = OnPolicyRunner(env, cfg.rsl_rl(), log_dir=None, device="cpu")
    alg = runner.alg
    start = 0
    if resume is not None:
        ckpt = checkpoint.load(resume)
        _check_fits(ckpt, cfg, env)
        alg.load(ckpt, None, strict=True)
        alg.learning_rate = ckpt.get("learning_rate", alg.learning_rate)
        env.curriculum.load_state_dict(ckpt["curriculum"])
        env.rng.bit_generator.state = ckpt["env_rng"]
        torch.set_rng_state(ckpt["torch_rng"])
        start = ckpt["iter"] + 1
        env.reset_all()
    cfg.to_yaml(run_dir / "config.yaml")
    writer = SummaryWriter(str(run_dir / "tb"))
    csv_path = run_dir / "metrics.csv"
    new_csv = not csv_path.exists() or resume is None
    if not new_csv:  # rows written after the checkpoint (e.g. before a SIGKILL) are redone
        with csv_path.open() as f:
            kept = [r for r in csv.DictReader(f) if int(r["iteration"]) < start]
        with csv_path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRICS)
            w.writeheader()
            w.writerows(kept)
    csv_file = csv_path.open("w" if new_csv else "a", newline="")
    rows = csv.DictWriter(csv_file, fieldnames=METRICS)
    if new_csv:
        rows.writeheader()

    def save(it: int) -> Path:
        state = alg.save()
        state.update(
            iter=it,
            learning_rate=alg.learning_rate,
            curriculum=env.curriculum.state_dict(),
            env_rng=env.rng.bit_generator.state,
            torch_rng=torch.get_rng_state(),
            config=cfg.model_dump(mode="json"),
        )
        return checkpoint.save_atomic(state, run_dir / "checkpoint.pt")

    n_steps = cfg.runner.num_steps_per_env
    sim_per_it = n_steps * env.num_envs * 0.02
    wall0, row, done = time.perf_counter(), {}, start - 1  # done: last finished iteration
    if resume is None:  # spread episode ends (rsl-rl's init_at_random_ep_len)
        env.episode_length_buf[:] = torch.randint(0, env.max_episode_length, (env.num_envs,))
    obs = env.get_observations()
    alg.train_mode()
    bar = tqdm(range(start, start + cfg.runner.iterations), disable=not progress, unit="it")
    restore = _interrupt_on_signals()
    try:
        for it in bar:
            t0 = time.perf_counter()
            logs, rewards = [], []
            with torch.inference_mode():
                for _ in range(n_steps):
                    actions = alg.act(obs)
                    obs, rew, dones, extras = env.step(actions)
                    alg.process_env_step(obs, rew, dones, extras)
                    logs.append(extras["log"])
                    rewards.append(float(rew.mean()))
                alg.compute_returns(obs)
            loss = alg.update()
            dt = time.perf_counter() - t0
            row = _metrics(it, start, sim_per_it, n_steps * env.num_envs, dt, wall0, logs, rewards,
                           loss, alg)  # fmt: skip
            with _signals_deferred():  # the row and ``done`` change together, or neither does
                rows.writerow(row)
                csv_file.flush()
                done = it
            for k, v in row.items():
                if k != "iteration":
                    writer.add_scalar(k, v, it)
            for k in logs[-1]:
                writer.add_scalar(k, float(np.mean([lg[k] for lg in logs if k in lg])), it)
            bar.set_postfix(
                sps=f"{row['steps_per_s']:.0f}", ret=f"{row['episode_return']:.1f}",
                len=f"{row['episode_length_s']:.2f}s",
                v=f"{row['mean_forward_velocity']:.2f}", cmd=f"{row['curriculum_v_cmd']:.2f}",
                h=f"{row['curriculum_h']:.3f}",
            )  # fmt: skip
            if (it + 1 - start) % cfg.runner.save_interval == 0:
                save(it)
    except KeyboardInterrupt:
        if done >= start:
            save(done)  # the interrupted iteration did not finish: it is not in the checkpoint
        raise
    finally:
        restore()
        csv_file.close()
        writer.close()
    if done >= start:
        save(done)
    return row


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT and SIGTERM until the block ends (then the handler raises)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _interrupt_on_signals():
    """SIGINT and SIGTERM raise KeyboardInterrupt (checkpoint, then exit) even in a process
    started in the background, where the shell leaves SIGINT ignored; returns the undo."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h)

    return restore


def _metrics(it, start, sim_per_it, steps, dt, wall0, logs, rewards, loss, alg) -> dict:
    def mean(key: str) -> float:
        vals = [lg[key] for lg in logs if key in lg]
        return float(np.mean(vals)) if vals else float("nan")

    return {
        "iteration": it,
        "env_steps": (it + 1) * steps,
        "sim_seconds": round((it + 1) * sim_per_it, 3),
        "wall_seconds": round(time.perf_counter() - wall0, 3),
        "steps_per_s": round(steps / dt, 1),
        "mean_reward": round(float(np.mean(rewards)), 5),
        "episode_return": round(mean("Episode/return"), 4),
        "episode_length_s": round(mean("Episode/length_s"), 4),
        "mean_forward_velocity": round(mean("Env/forward_velocity"), 4),
        "episode_forward_velocity": round(mean("Episode/forward_velocity"), 4),
        "curriculum_v_cmd": round(mean("Curriculum/v_cmd_mean"), 4),
        "curriculum_h": round(mean("Curriculum/h_mean"), 5),
        "fell_share": round(mean("Episode/fell_share"), 4),
        "diverged_total": int(logs[-1].get("Env/diverged_total", 0)),
        "value_loss": round(float(loss.get("value", loss.get("value_function", np.nan))), 5),
        "surrogate_loss": round(float(loss.get("surrogate", np.nan)), 5),
        "action_std": round(float(alg.get_policy().output_std.detach().mean()), 4),
        "learning_rate": alg.learning_rate,
    }
