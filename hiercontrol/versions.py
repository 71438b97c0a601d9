"""The package versions and git commit a result was made with (recorded beside every result)."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("mujoco", "pin", "example-robot-data", "rsl-rl-lib", "torch", "numpy", "pydantic",
            "array-api-compat", "mujoco-warp", "numba")  # fmt: skip


def _cpu(cpuinfo: str | None = None) -> str:
    """The CPU model, its widest vector instruction set and any forced OpenBLAS kernel: float
    results of chaotic runs (the course at speed) differ between AVX2 and AVX-512 machines, since
    numpy's OpenBLAS picks its kernels by instruction set (docs/results.md, "What moved")."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            cpuinfo = ""
    model, flags = platform.processor() or platform.machine(), set[str]()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name":
            model = value.strip()
        elif key.strip() in ("flags", "Features") and not flags:
            flags = set(value.split())
    isa = next((f for f in ("avx512f", "avx2", "avx", "asimd") if f in flags), None)
    tags = [platform.machine()] + ([isa] if isa else [])
    if os.environ.get("OPENBLAS_CORETYPE"):
        tags.append(f"OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']}")
    return f"{model} ({', '.join(tags)})"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    """HEAD of the checkout this package runs from (``+dirty`` if tracked files changed)."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return None
    try:
        run = functools.partial(
            subprocess.run, cwd=root, capture_output=True, text=True, timeout=5, check=True
        )
        head = run(["git", "rev-parse", "HEAD"]).stdout.strip()
        dirty = run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


@functools.cache
def versions() -> dict[str, str | None]:
    """``{"hiercontrol": ..., "commit": ..., <package>: <version>}``; None where unknown."""
    out: dict[str, str | None] = {"hiercontrol": _version("hiercontrol"), "commit": _git_commit()}
    out.update({p: _version(p) for p in PACKAGES})
    out["cpu"] = _cpu()
    return out
