"""What the operating system does to the real-time loop, and the one request made of it.

The counters (preemptions, pages faulted in, CPU time the hypervisor stole) are read at the
start and end of a run, so a run's record says how much of its lateness came from outside the
process; :func:`lock_memory` keeps every page of the process resident (``mlockall``), so the
loop never waits on a page fault, as real-time Linux guides ask of a control loop.
"""

from __future__ import annotations

import ctypes
import os

_MCL_CURRENT, _MCL_FUTURE = 1, 2  # <sys/mman.h> on Linux


def preemptions() -> int | None:
    """The process's involuntary context switches so far (None where unsupported)."""
    try:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_nivcsw
    except (ImportError, OSError):
        return None


def page_faults() -> tuple[int, int] | None:
    """The process's (minor, major) page faults so far (None where unsupported)."""
    try:
        import resource

        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_minflt, r.ru_majflt
    except (ImportError, OSError):
        return None


def steal_ms() -> int | None:
    """The machine's CPU time stolen by the hypervisor so far, ms (Linux's /proc/stat)."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1000 // os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def delta(a: int | None, b: int | None) -> int | None:
    """``b - a``, None when either is unknown."""
    return None if a is None or b is None else b - a


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def lock_memory() -> None:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)``: every page now mapped and every later one stays
    in memory. Raises ValueError naming what it needs when the system refuses."""
    try:
        libc = _libc()
        ok = libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0
    except (OSError, AttributeError) as e:  # no libc or no mlockall: not Linux-like
        raise ValueError(f"lock_memory: mlockall is not available here ({e})") from e
    if not ok:
        err = ctypes.get_errno()
        raise ValueError(
            f"lock_memory: mlockall failed ({os.strerror(err)}); it needs CAP_IPC_LOCK (root) "
            "or an RLIMIT_MEMLOCK above the process's size (ulimit -l)"
        )


def unlock_memory() -> None:
    """``munlockall()``: undo :func:`lock_memory` (nothing happens when nothing is locked)."""
    try:
        _libc().munlockall()
    except (OSError, AttributeError):
        pass
