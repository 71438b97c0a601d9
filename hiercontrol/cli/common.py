"""Output helpers shared by the subcommands: printing, run folders, output files."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from hiercontrol.joint_laws import LAWS as _LAWS
from hiercontrol.versions import versions


def strict_json(obj):
    """``obj`` with every non-finite float as None: JSON has no NaN, and strict parsers (jq,
    JavaScript, Go) reject Python's ``NaN``."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    return obj


def emit(out: dict, as_json: bool) -> int:
    """One JSON object (with the versions it was made with), or ``key: value`` lines for people.
    Non-finite numbers are written as ``null``; under ``torchrun`` only rank 0 prints."""
    if int(os.environ.get("RANK", "0")) != 0:
        return 0
    if as_json:
        print(json.dumps(strict_json({**out, "versions": versions()}), allow_nan=False))
    else:
        width = max(map(len, out))
        for k, v in out.items():
            print(f"{k:>{width}}: {v}")
    return 0


# Names the flags accept (argparse ``choices``), kept here so parsing imports nothing heavy
# (no torch, no pinocchio); tests/test_cli_errors.py checks them against the library's
# registries. The laws are the registry itself (numpy and pydantic only): a new law is one
# line in joint_laws.LAWS.
ROBOTS = ("a1", "go1")
LAWS = tuple(_LAWS)
ESTIMATORS = ("ground-truth", "ekf")
REFERENCES = ("auto", "trot", "stand")
POLICIES = ("default", "nominal", "baseline-gains")
SUPERVISORS = ("default", "none")


def choice(kind: str, options: tuple[str, ...]):
    """An argparse ``type`` for an enumerated flag (give ``choices=options`` too, for help and
    completion): an unknown name is ``argument --x: unknown <kind> 'y'; available: ...``."""

    def convert(text: str) -> str:
        if text not in options:
            raise argparse.ArgumentTypeError(
                f"unknown {kind} {text!r}; available: {', '.join(options)}"
            )
        return text

    convert.__name__ = kind
    return convert


def check_policy(name: str) -> None:
    """A ``--policy``: a built-in name or an existing file (checked before anything loads)."""
    if name not in POLICIES and not Path(name).is_file():
        raise ValueError(f"--policy {name!r}: no such file (or one of {', '.join(POLICIES)})")


#: files whose presence marks a folder as holding a training run
RUN_FILES = ("checkpoint.pt", "metrics.csv")


def new_run_dir(root: str | Path, name: str, create: bool = True) -> Path:
    """A fresh ``root/name/YYYYmmdd-HHMMSS`` (``-2``, ``-3``... if that second is taken)."""
    base = Path(root) / name / time.strftime("%Y%m%d-%H%M%S")
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    if create:
        path.mkdir(parents=True)
    return path


def check_run_dir(path: str | Path, resume: bool = False, force: bool = False) -> None:
    """Refuse (ValueError) a folder that already holds a training run unless resuming it or
    ``force``: a new run would overwrite its ``metrics.csv`` and ``checkpoint.pt``."""
    found = [f for f in RUN_FILES if (Path(path) / f).exists()]
    if found and not (resume or force):
        raise ValueError(
            f"run dir {str(path)!r} already holds a run ({', '.join(found)}); "
            "pass --resume CKPT to continue it, --force to overwrite it, or another --run-dir"
        )


def note_overwrite(path: str | Path) -> None:
    """Say on stderr that a file the user named is replaced (never silently)."""
    if Path(path).exists():
        print(f"note: overwriting {path}", file=sys.stderr)


def output_file(user: str | None, kind: str, name: str, root: str | Path = "runs") -> Path:
    """Where a command writes ``name``: the user's path (a note if it replaces a file), else
    a new folder ``root/kind/YYYYmmdd-HHMMSS/``, so no earlier output is overwritten."""
    if user:
        note_overwrite(user)
        path = Path(user)
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
    return new_run_dir(root, kind) / name
