"""Atomic checkpoints: a crash or SIGKILL leaves the previous file intact, never a torn one."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import torch


def save_atomic(obj: dict, path: str | Path) -> Path:
    """``torch.save`` to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load(path: str | Path) -> dict:
    """Load a training checkpoint written by :func:`save_atomic`."""
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    for key in ("actor_state_dict", "critic_state_dict", "iter", "config"):
        if key not in ckpt:
            raise ValueError(f"{path}: not a hiercontrol training checkpoint (no {key!r})")
    return ckpt
