"""The checkpoint format, shared by training (which writes it) and deployment (which reads it).

Writes are atomic: a crash or SIGKILL leaves the previous file intact, never a torn one. A
training checkpoint holds the actor and critic (with their input normalisers), the optimiser,
the curriculum, random states, the training config and the package versions; an *archived*
one (:func:`archive`) is the same without the optimiser state, so resuming it starts Adam fresh.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

import torch


def _write_error(path: Path, err: OSError) -> OSError:
    """One line naming the checkpoint and the reason (``No space left on device``)."""
    reason = err.strerror or str(err)
    return OSError(err.errno, f"cannot write checkpoint {path}: {reason}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save_atomic(obj: dict, path: str | Path) -> Path:
    """``torch.save`` to a temporary file in the same folder, fsync, then rename over ``path``.

    The checkpoint is serialised in memory first, so a full disk or a read-only folder is an
    ``OSError`` (``cannot write checkpoint PATH: No space left on device``) rather than
    torch's zip-writer error; the previous ``path`` stays intact and no temporary file is left.
    """
    path = Path(path)
    buf = io.BytesIO()
    torch.save(obj, buf)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise _write_error(path, e) from e
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would hide a checkpoint from others
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getbuffer())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise _write_error(path, e) from e
        raise
    return path


def read(path: str | Path) -> dict:
    """``torch.load`` of a checkpoint file; a file that is no checkpoint (truncated, corrupt,
    not a dict) is a ValueError naming it."""
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except OSError:
        raise
    except Exception as e:  # zip, pickle, tar (torch's legacy format) errors: a corrupt file
        reason = str(e).split(". ")[0].strip() or type(e).__name__
        raise ValueError(f"{path}: not a checkpoint file ({reason})") from e
    if not isinstance(ckpt, dict):
        raise ValueError(f"{path}: not a checkpoint file (holds {type(ckpt).__name__}, not dict)")
    return ckpt


#: what a training checkpoint holds, and the type of each
_FIELDS = {"actor_state_dict": dict, "critic_state_dict": dict, "iter": int, "config": dict}


def load(path: str | Path) -> dict:
    """Load a training checkpoint written by :func:`save_atomic`."""
    ckpt = read(path)
    for key, kind in _FIELDS.items():
        if key not in ckpt:
            raise ValueError(f"{path}: not a hiercontrol training checkpoint (no {key!r})")
        if not isinstance(ckpt[key], kind):
            raise ValueError(f"{path}: corrupt checkpoint ({key!r} is not {kind.__name__})")
    if "curriculum" in ckpt and not isinstance(ckpt["curriculum"], dict):
        raise ValueError(f"{path}: corrupt checkpoint ('curriculum' is not dict)")
    return ckpt


#: what an archive drops: the optimiser's moments are two thirds of a checkpoint and only resume
ARCHIVE_DROPS = ("optimizer_state_dict",)


def is_archive(ckpt: dict) -> bool:
    """True for a checkpoint written by :func:`archive` (no optimiser state)."""
    return "optimizer_state_dict" not in ckpt


def archive(src: str | Path, dst: str | Path) -> Path:
    """Write ``src`` without its optimiser state to ``dst`` (atomically); returns ``dst``."""
    ckpt = load(src)
    return save_atomic({k: v for k, v in ckpt.items() if k not in ARCHIVE_DROPS}, dst)


def deployment_meta(ckpt: dict) -> dict:
    """What a checkpoint was trained with, as deployment needs it: ``law``, ``latency_ms``,
    ``robot``, ``reference`` (TrotConfig fields), ``iteration`` and ``name``; empty for a plain
    rsl-rl checkpoint (no hiercontrol config)."""
    config = ckpt.get("config")
    if not isinstance(config, dict) or not config.get("env"):
        return {}
    env = config["env"]
    return {
        "law": env["law"],
        "latency_ms": env["latency_ms"],
        "robot": env["robot"],
        "reference": env.get("reference", {}),
        "iteration": ckpt.get("iter"),
        "name": config.get("name"),
    }
