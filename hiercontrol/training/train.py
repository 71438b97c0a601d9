"""``hiercontrol train``: PPO (rsl-rl) on :class:`HierEnv`; logs, metrics, resumable checkpoints."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import torch
import yaml
from tqdm import tqdm

from hiercontrol.training.config import TrainConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.runner import METRICS, HierRunner, dist_info
from hiercontrol.versions import versions

__all__ = ["METRICS", "train"]


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    resume: str | Path | None = None,
    progress: bool = True,
) -> dict:
    """Train for ``cfg.runner.iterations`` more iterations; returns the last metrics row.

    ``checkpoint.pt`` (atomic) every ``save_interval`` iterations, at the end and on SIGINT or
    SIGTERM (then KeyboardInterrupt is raised); ``resume`` continues the iteration count,
    optimiser, learning rate, curriculum and random state.

    Under ``torchrun`` (``WORLD_SIZE`` > 1) each rank runs ``cfg.env.num_envs`` envs of its own
    (the batch is world size x num_envs) seeded ``cfg.seed + rank``, with its share of the
    machine's cores; PPO averages the gradients over the ranks (gloo on CPU) and only rank 0
    writes into ``run_dir``.
    """
    d = dist_info()
    run_dir = Path(run_dir)
    if d.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed + d.rank)  # each rank explores with its own noise
    cores = max(1, (os.cpu_count() or 1) // d.local_world_size)  # ranks on a machine share it
    # rollout and update alternate, so both may take every core; on a shared machine one
    # thread is safer: OpenMP's spinning threads slow the update many-fold under contention
    torch.set_num_threads(cfg.runner.torch_threads or cores)
    env_cfg = cfg.env
    if d.is_distributed and env_cfg.nthread is None:
        env_cfg = env_cfg.model_copy(update={"nthread": cores})
    env = HierEnv(env_cfg, seed=cfg.seed + d.rank)
    runner = HierRunner(env, cfg, run_dir)
    if resume is not None:
        runner.load(resume)
    env.spread_episode_starts()  # rsl-rl's init_at_random_ep_len, scored per env (curriculum)
    header = "".join(f"# {k}: {v}\n" for k, v in versions().items())
    if d.is_distributed:
        header += f"# world_size: {d.world_size} (env.num_envs is per rank)\n"
    if d.is_main:
        (run_dir / "config.yaml").write_text(
            header + yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
        )
    runner.open_metrics(resumed=resume is not None)
    start = runner.done + 1
    show = progress and d.is_main
    runner.progress = tqdm(total=cfg.runner.iterations, disable=not show, unit="it")
    restore = _interrupt_on_signals()
    try:
        runner.learn(cfg.runner.iterations)
    except KeyboardInterrupt:
        if runner.done >= start:
            runner.save()  # the interrupted iteration did not finish: it is not in the checkpoint
        raise
    finally:
        restore()
        runner.close_metrics()
        runner.progress.close()
        if d.is_distributed and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
    return runner.last_row


def _interrupt_on_signals():
    """SIGINT and SIGTERM raise KeyboardInterrupt (checkpoint, then exit) even in a process
    started in the background, where the shell leaves SIGINT ignored; returns the undo."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h)

    return restore
