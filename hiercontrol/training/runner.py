"""rsl-rl's ``OnPolicyRunner`` with the project's checkpoints, metrics and initial actor.

``save``/``load`` carry what rsl-rl does not: the curriculum, the random states, the resolved
config and the versions, written atomically to ``<run_dir>/checkpoint.pt``. An iteration
callback writes ``metrics.csv``. Signals are held from the start of each update until its
metrics row is written, so an interrupt always leaves a checkpoint and a CSV that agree.

Several processes (``torchrun``): :func:`dist_info` reads ``WORLD_SIZE``/``RANK``/``LOCAL_RANK``;
``_configure_multi_gpu`` joins the process group with gloo on CPU (nccl on CUDA) and hands
rsl-rl's PPO its ``multi_gpu`` dict, so gradients are averaged over the ranks. Only rank 0
writes into the run dir (checkpoint, metrics, TensorBoard, logs).
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np
import torch
from rsl_rl.models import MLPModel
from rsl_rl.runners import OnPolicyRunner

from hiercontrol import checkpoint
from hiercontrol.joint_laws import LAWS
from hiercontrol.training.config import TrainConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.versions import versions

METRICS = (
    "iteration", "env_steps", "sim_seconds", "wall_seconds", "steps_per_s", "collect_s",
    "update_s", "mean_reward", "episode_return", "episode_length_s",
    "mean_forward_velocity", "episode_forward_velocity", "curriculum_v_cmd", "curriculum_h",
    "fell_share", "diverged_total", "value_loss", "surrogate_loss", "action_std", "learning_rate",
    "symmetry_loss",
)  # fmt: skip
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@dataclass(frozen=True)
class DistInfo:
    """This process's place in a ``torchrun`` job (world size 1: a plain single process)."""

    world_size: int = 1
    rank: int = 0
    local_rank: int = 0
    local_world_size: int = 1

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def dist_info() -> DistInfo:
    """Rank and world size from torchrun's environment variables (rsl-rl reads the same)."""
    world = int(os.getenv("WORLD_SIZE", "1"))
    rank, local = int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0"))
    if world < 1 or not 0 <= rank < world or not 0 <= local < world:
        raise ValueError(f"bad torchrun environment: WORLD_SIZE={world}, RANK={rank}, "
                         f"LOCAL_RANK={local}")  # fmt: skip
    return DistInfo(world, rank, local, int(os.getenv("LOCAL_WORLD_SIZE", str(world))))


class HierRunner(OnPolicyRunner):
    """PPO on :class:`HierEnv` through rsl-rl's own loop (``learn``) and logger."""

    def __init__(self, env: HierEnv, cfg: TrainConfig, run_dir: str | Path, progress=None):
        self.cfg_model, self.run_dir = cfg, Path(run_dir)
        main = dist_info().is_main  # other ranks get no log dir: rsl-rl writes nothing for them
        with contextlib.redirect_stdout(None):  # rsl-rl prints both models
            # PPO runs where the env's tensors are (the Warp device; the CPU for C MuJoCo)
            super().__init__(env, cfg.rsl_rl(), log_dir=str(self.run_dir) if main else None,
                             device=env.device)  # fmt: skip
        init_actor(self.alg.actor, env, cfg)
        if cfg.ppo.symmetry.rsl_rl() is not None:
            from hiercontrol.training import symmetry

            symmetry.prepare(env)
            for model in (self.alg.actor, self.alg.critic):
                symmetry.symmetric_normalization(model, env)
        self.add_git_repo_to_log(__file__)
        self.done = -1  # the last iteration whose metrics row is written
        self.progress = progress  # a tqdm bar or None
        self._csv: TextIO | None = None
        self._t_end = self._t_update = self._t_update_end = time.perf_counter()
        self._eta_said = False
        self._wall0 = time.perf_counter()
        update = self.alg.update

        def held_update():  # signals wait until the metrics row of this update is written
            signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            self._t_update = time.perf_counter()
            try:
                out = update()
            except BaseException:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
                raise
            self._t_update_end = time.perf_counter()
            return out

        self.alg.update = held_update
        log = self.logger.log

        def quiet_log(*args, **kwargs):  # rsl-rl's per-iteration text goes to a file
            if self.logger.writer is None:  # not rank 0 (or no writer yet): nothing to log
                return
            with (self.run_dir / "rsl_rl.log").open("a") as f, contextlib.redirect_stdout(f):
                log(*args, **kwargs)

        self.logger.log = quiet_log
        self.iteration_callbacks.append(HierRunner._after_iteration)

    # -- several processes ----------------------------------------------------------------------
    def _configure_multi_gpu(self) -> None:
        """rsl-rl's set-up for torchrun, on CPU too: gloo for CPU ranks, nccl for CUDA ones.

        rsl-rl 6.1 hard-codes nccl and ``cuda:<local_rank>``; the rest is kept, in particular
        ``cfg["multi_gpu"]``, from which PPO averages the gradients (``reduce_parameters``) and
        the adaptive learning rate over the ranks; ``learn`` broadcasts rank 0's parameters
        (normalisers included) before the first rollout.
        """
        d = dist_info()
        self.gpu_world_size, self.is_distributed = d.world_size, d.is_distributed
        self.gpu_local_rank, self.gpu_global_rank = d.local_rank, d.rank
        if not d.is_distributed:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {
            "global_rank": d.rank,
            "local_rank": d.local_rank,
            "world_size": d.world_size,
        }
        cuda = str(self.device).startswith("cuda")
        if cuda and self.device != f"cuda:{d.local_rank}":
            raise ValueError(f"device {self.device!r} on local rank {d.local_rank}: want "
                             f"'cuda:{d.local_rank}'")  # fmt: skip
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group(
                backend="nccl" if cuda else "gloo", rank=d.rank, world_size=d.world_size
            )
        if cuda:
            torch.cuda.set_device(d.local_rank)

    # -- checkpoints ----------------------------------------------------------------------------
    def save(self, path: str | None = None, infos: dict | None = None) -> None:
        """Atomic ``checkpoint.pt`` at the last finished iteration (``path`` too if kept).

        Only rank 0 saves; its curriculum and random states are the checkpoint's (the ranks'
        networks and optimisers are identical)."""
        if self.gpu_global_rank != 0:
            return
        env: HierEnv = self.env
        state = self.alg.save()
        state.update(
            iter=self.done,
            infos=infos,
            learning_rate=self.alg.learning_rate,
            curriculum=env.curriculum.state_dict(),
            env_rng=env.rng.bit_generator.state,
            torch_rng=torch.get_rng_state(),
            config=self.cfg_model.model_dump(mode="json"),
            versions=versions(),
            world_size=self.gpu_world_size,  # env.num_envs is per rank
        )
        out = checkpoint.save_atomic(state, self.run_dir / "checkpoint.pt")
        if path is not None and self.cfg_model.runner.keep_checkpoints and Path(path) != out:
            checkpoint.save_atomic(state, path)
        self.logger.save_model(str(out), self.done)

    def load(self, path, load_cfg=None, strict: bool = True, map_location=None) -> dict | None:
        """Resume: models, optimiser, learning rate, iteration, curriculum and random state."""
        env: HierEnv = self.env
        ckpt = checkpoint.load(path)
        check_fits(ckpt, self.cfg_model, self.alg)
        if checkpoint.is_archive(ckpt):
            # an archived policy keeps no optimiser moments: Adam starts from zero
            print(f"{path}: an archive (no optimiser state): Adam starts fresh", flush=True)
            load_cfg = {**(load_cfg or self.alg.get_default_load_cfg()), "optimizer": False}
        self.alg.load(ckpt, load_cfg, strict)
        self.alg.learning_rate = ckpt.get("learning_rate", self.alg.learning_rate)
        env.curriculum.load_state_dict(ckpt["curriculum"])
        env.rng.bit_generator.state = ckpt["env_rng"]
        torch.set_rng_state(ckpt["torch_rng"])
        self.current_learning_iteration = self.done = ckpt["iter"]
        if self.gpu_global_rank > 0:  # rank 0's random state: the other ranks draw anew
            seq = np.random.SeedSequence([self.cfg_model.seed, self.gpu_global_rank, ckpt["iter"]])
            env.rng.bit_generator.state = np.random.PCG64(seq).state  # the curriculum's rng too
            torch.manual_seed(int(seq.generate_state(1)[0]))
        env.reset_all()
        return ckpt.get("infos")

    # -- metrics --------------------------------------------------------------------------------
    def open_metrics(self, resumed: bool) -> None:
        """``metrics.csv``: rows past the resumed checkpoint (e.g. before a SIGKILL) are redone.
        Rank 0 only: other ranks write no metrics."""
        if self.gpu_global_rank != 0:
            self._t_end = time.perf_counter()
            return
        path = self.run_dir / "metrics.csv"
        kept = []
        if resumed and path.exists():
            with path.open() as f:
                kept = [r for r in csv.DictReader(f) if int(r["iteration"]) <= self.done]
        self._csv = out = path.open("w", newline="")
        self._rows = csv.DictWriter(out, fieldnames=METRICS, extrasaction="ignore")
        self._rows.writeheader()
        self._rows.writerows(kept)
        out.flush()
        self._t_end = time.perf_counter()

    def close_metrics(self) -> None:
        if self._csv is not None:
            self._csv.close()
            self._csv = None

    def _after_iteration(self, it: int, loss: dict, stats: dict) -> None:
        try:
            env: HierEnv = self.env
            logs = env.drain_logs()
            steps = self.cfg["num_steps_per_env"] * env.num_envs * self.gpu_world_size
            now = time.perf_counter()
            self.last_row = row = metrics_row(
                it, steps, env.step_dt, logs, loss, stats, now - self._wall0,
                collect=self._t_update - self._t_end, update=self._t_update_end - self._t_update,
            )  # fmt: skip
            if self._csv is not None:
                self._rows.writerow(row)
                self._csv.flush()
            self.done = it
            self._t_end = now
            if not self._eta_said and self.gpu_global_rank == 0:
                self._eta_said = True
                print(eta_line(now - self._wall0, self.cfg_model, self.gpu_world_size),
                      file=sys.stderr, flush=True)  # fmt: skip
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a held signal lands here
        if self.progress is not None:
            self.progress.update(1)
            self.progress.set_postfix(
                sps=f"{row['steps_per_s']:.0f}", ret=f"{row['episode_return']:.1f}",
                len=f"{row['episode_length_s']:.2f}s", v=f"{row['mean_forward_velocity']:.2f}",
                cmd=f"{row['curriculum_v_cmd']:.2f}", h=f"{row['curriculum_h']:.3f}",
            )  # fmt: skip


def eta_line(first_s: float, cfg: TrainConfig, world_size: int = 1) -> str:
    """What the run will take, from its first iteration's wall time (said once, at the start)."""
    n = cfg.runner.iterations
    samples = n * cfg.runner.num_steps_per_env * cfg.env.num_envs * world_size
    days = samples / cfg.env.policy_hz / 86400
    return (f"first iteration {first_s:.1f} s: {n} iterations ({days:.2f} simulated days) "
            f"take about {first_s * n / 3600:.1f} h at this pace")  # fmt: skip


def init_actor(actor: MLPModel, env: HierEnv, cfg: TrainConfig) -> None:
    """The first action: output bias at ``actor.gains`` (eq. 3 inverted), small output weights,
    per-group initial std (``ppo.init_std`` where no group is given)."""
    a, law = cfg.actor, env.law
    groups = law.action_groups()
    known = {g for cls in LAWS.values() for g in _groups_of(cls, env)}
    std = np.full(law.action_dim, cfg.ppo.init_std)
    for name, value in a.std_groups.items():
        if name in groups:
            std[groups[name]] = value
        elif name not in known:
            raise ValueError(
                f"actor.std_groups: {name!r} is no action group of {cfg.env.law} "
                f"(its groups: {', '.join(groups)})"
            )
    last = actor.mlp[-1]
    with torch.no_grad():
        last.weight.mul_(a.last_layer_gain)
        if a.gains is not None:
            last.bias.copy_(torch.as_tensor(law.encode_gains(a.gains), dtype=last.bias.dtype))
        actor.distribution.log_std_param.copy_(torch.log(torch.as_tensor(std)))


def _groups_of(cls, env: HierEnv) -> list[str]:
    try:
        return list(cls(env.robot.torque_limits).action_groups())
    except TypeError:
        return []


def check_fits(ckpt: dict, cfg: TrainConfig, alg) -> None:
    """A checkpoint must come from the same robot and law and fit both networks (one line)."""
    old = ckpt["config"]["env"]
    for key in ("robot", "law"):
        if old[key] != getattr(cfg.env, key):
            raise ValueError(
                f"checkpoint was trained with env.{key}={old[key]!r}, the config says "
                f"{getattr(cfg.env, key)!r}"
            )
    for part, model in (("actor", alg.get_policy()), ("critic", alg._raw_critic)):
        mine = model.state_dict()
        theirs = ckpt[f"{part}_state_dict"]
        for k in sorted(set(mine) | set(theirs)):
            a, b = theirs.get(k), mine.get(k)
            if a is None or b is None or tuple(a.shape) != tuple(b.shape):
                hint = (
                    " (checkpoints from before the critic saw the pending action: set "
                    "env.critic_pending_action=false)"
                    if part == "critic" and old.get("critic_pending_action") is None
                    else ""
                )
                raise ValueError(
                    f"checkpoint {part} {k} has shape {None if a is None else tuple(a.shape)}, "
                    f"this config builds {None if b is None else tuple(b.shape)}{hint}"
                )


def metrics_row(it, steps, step_dt, logs, loss, stats, wall, collect, update) -> dict:
    """One ``metrics.csv`` row from the env's per-step logs and rsl-rl's losses and stats."""

    def mean(key: str) -> float:
        vals = [lg[key] for lg in logs if key in lg]
        return float(np.mean(vals)) if vals else float("nan")

    return {
        "iteration": it,
        "env_steps": (it + 1) * steps,
        "sim_seconds": round((it + 1) * steps * step_dt, 3),
        "wall_seconds": round(wall, 3),
        "steps_per_s": round(steps / max(collect + update, 1e-9), 1),
        "collect_s": round(collect, 4),
        "update_s": round(update, 4),
        "mean_reward": round(mean("Env/reward"), 5),
        "episode_return": round(mean("Episode/return"), 4),
        "episode_length_s": round(mean("Episode/length_s"), 4),
        "mean_forward_velocity": round(mean("Env/forward_velocity"), 4),
        "episode_forward_velocity": round(mean("Episode/forward_velocity"), 4),
        "curriculum_v_cmd": round(mean("Curriculum/v_cmd_mean"), 4),
        "curriculum_h": round(mean("Curriculum/h_mean"), 5),
        "fell_share": round(mean("Episode/fell_share"), 4),
        "diverged_total": int(logs[-1].get("Env/diverged_total", 0)) if logs else 0,
        "value_loss": round(float(loss.get("value", np.nan)), 5),
        "surrogate_loss": round(float(loss.get("surrogate", np.nan)), 5),
        "action_std": round(float(stats.get("Model/mean_policy_std", np.nan)), 4),
        "learning_rate": stats.get("Optimizer/learning_rate", np.nan),
        "symmetry_loss": round(float(loss.get("symmetry", np.nan)), 6),  # nan: symmetry off
    }
