"""The package versions and git commit a result was made with (recorded beside every result)."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("mujoco", "pin", "example-robot-data", "rsl-rl-lib", "torch", "numpy", "pydantic",
            "array-api-compat", "mujoco-warp")  # fmt: skip


def _cpu() -> str:
    """The CPU model: float results of chaotic runs (the course at speed) can differ between CPUs,
    since numpy and torch pick their kernels by instruction set."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({platform.machine()})"
    except OSError:
        pass
    return platform.processor() or platform.machine()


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
