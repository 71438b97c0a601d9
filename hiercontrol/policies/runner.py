"""What a policy run beside the real-time loop shares, whether in a thread
(:class:`~hiercontrol.policies.threaded.ThreadedPolicy`) or a process
(:class:`~hiercontrol.policies.process.ProcessPolicy`): one inference at a time, the in-flight
guard, the worker's setup and the timings."""

from __future__ import annotations

import os
from typing import Self

import numpy as np

from hiercontrol.interfaces import AsyncPolicy, Policy


class PolicyRunner(AsyncPolicy):
    """Base of a policy whose ``act`` runs in a worker, one inference at a time.

    :meth:`ready` is false from a submit until its action is collected and counts those
    refusals in :attr:`skipped`; :meth:`act` (synchronous) refuses while one is in flight.
    ``cpu`` pins the worker to that core; ``torch_threads`` caps torch's intra-op threads (one
    thread avoids a pool's wake-up cost at batch 1); ``fifo_priority`` runs it under
    ``SCHED_FIFO`` (Linux, needs CAP_SYS_NICE). Use it as a context manager, or :meth:`start`
    and :meth:`close`. Per collected action it records the inference time and the turnaround
    (hand-over to done), in ns: :attr:`inference_ns`, :attr:`turnaround_ns`.
    """

    def __init__(
        self,
        policy: Policy,
        cpu: int | None = None,
        torch_threads: int | None = 1,
        warmup: int = 50,
        fifo_priority: int | None = None,
    ):
        self.policy, self.cpu, self.torch_threads, self.warmup = policy, cpu, torch_threads, warmup
        self.fifo_priority = fifo_priority
        self.obs_dim, self.action_dim = policy.obs_dim, policy.action_dim
        self._busy = False
        self.skipped = 0
        self.inference_ns: list[int] = []
        self.turnaround_ns: list[int] = []

    def start(self) -> Self:
        """Start the worker and wait until it has warmed the policy up (before the clock)."""
        raise NotImplementedError

    def close(self, timeout: float = 1.0) -> None:
        """Stop the worker (an inference in progress ends first, for at most ``timeout`` s)."""
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._busy:
            raise RuntimeError(f"{type(self).__name__}.act while an inference is in flight")
        return self.policy.act(obs)

    def ready(self) -> bool:
        if self._busy:
            self.skipped += 1
            self._check_worker()
            return False
        return True

    def _check_worker(self) -> None:
        """Raise if the worker is gone (called while an inference is in flight)."""

    def _setup_worker(self) -> None:
        """In the worker, before its warm-up: pinning, scheduling, torch's threads."""
        if self.cpu is not None:
            os.sched_setaffinity(0, {self.cpu})  # 0: the calling thread
        if self.fifo_priority is not None:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.fifo_priority))
        if self.torch_threads is not None:
            import torch

            torch.set_num_threads(self.torch_threads)


__all__ = ["PolicyRunner"]
