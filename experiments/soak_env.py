"""Soak the batched training env at its hardest curriculum levels.

Every env commands v_max 3.0 m/s on terrain of height h_max 0.10 m (the curriculum disabled and
pinned there), on all terrain kinds, with random actions around the recipe's initial gains
(``actor.gains``, eq. 3 inverted) plus large Gaussian noise. Runs ``--env-steps`` env steps (one
step = one env for one policy step, 20 ms; default 1e6) and prints one JSON object at the end:
env steps, wall time, steps/s, resets, ``diverged_total`` and the exception, if one ended it.

    python experiments/soak_env.py --env-steps 20000 --num-envs 64     # a short run, ~1 min
    python experiments/soak_env.py                                     # the full soak (1e6 steps)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from hiercontrol.terrains.periodic import KINDS  # noqa: E402
from hiercontrol.training.config import TrainConfig  # noqa: E402
from hiercontrol.training.env import HierEnv  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-steps", type=float, default=1e6, help="env steps in all (all envs)")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--noise", type=float, default=0.8, help="action noise std (actions in [-1, 1])")
    p.add_argument("--v", type=float, default=3.0, help="forward command, m/s (v_max)")
    p.add_argument("--h", type=float, default=0.10, help="terrain height, m (h_max)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--nthread", type=int, help="rollout threads (default: all cores)")
    args = p.parse_args(argv)

    cfg = TrainConfig()
    env_cfg = cfg.env.model_copy(
        update={
            "num_envs": args.num_envs,
            "nthread": args.nthread,
            "terrain": cfg.env.terrain.model_copy(update={"kinds": tuple(KINDS)}),
            "curriculum": cfg.env.curriculum.model_copy(
                update={
                    "enabled": False,
                    "v_init": args.v,
                    "v_max": args.v,
                    "h_init": args.h,
                    "h_max": args.h,
                }  # fmt: skip
            ),
        }
    )
    env_cfg = type(env_cfg).model_validate(env_cfg.model_dump())  # the config's own checks
    env = HierEnv(env_cfg, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    gains = cfg.actor.gains
    centre = env.law.encode_gains(gains) if gains is not None else np.zeros(env.num_actions)
    centre = np.broadcast_to(np.asarray(centre, dtype=np.float64), (env.num_envs, env.num_actions))

    n_iter = int(np.ceil(args.env_steps / env.num_envs))
    steps = resets = 0
    error = None
    t0 = time.perf_counter()
    try:
        for _ in range(n_iter):
            a = centre + args.noise * rng.standard_normal(centre.shape)
            _, _, done, _ = env.step(torch.as_tensor(a, dtype=torch.float32))
            steps += env.num_envs
            resets += int(done.sum())
            v, h = env.curriculum.v_cmd, env.curriculum.h
            if not (np.all(v == args.v) and np.all(h == args.h)):
                raise RuntimeError(f"curriculum left its pinned levels: v {v.min()}, h {h.min()}")
            env.drain_logs()
    except Exception as e:  # a soak reports what stopped it
        error = f"{type(e).__name__}: {e}"
        traceback.print_exc(file=sys.stderr)
    wall = time.perf_counter() - t0
    out = {
        "env_steps": steps,
        "num_envs": env.num_envs,
        "wall_s": round(wall, 2),
        "steps_per_s": round(steps / wall, 1) if wall > 0 else None,
        "resets": resets,
        "diverged_total": int(env.diverged_total),
        "v_cmd": args.v,
        "h": args.h,
        "terrain_kinds": list(KINDS),
        "noise": args.noise,
        "exception": error,
    }
    print(json.dumps(out))
    return 1 if error else 0


if __name__ == "__main__":
    sys.exit(main())
