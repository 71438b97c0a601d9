"""A policy run in its own thread: the :class:`~hiercontrol.interfaces.AsyncPolicy` of a
real-time loop (:mod:`hiercontrol.evaluation.realtime`)."""

from __future__ import annotations

import os
import queue
import threading
import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from hiercontrol.interfaces import AsyncPolicy, Policy

_NONE: tuple = ()


class ThreadedPolicy(AsyncPolicy):
    """Runs ``policy.act`` in a worker thread, one inference at a time.

    :meth:`submit` and :meth:`collect` take no lock the worker holds for long: the job goes
    through a ``SimpleQueue`` and the result comes back on a ``deque`` (both atomic under the
    GIL). :meth:`ready` is false from a submit until its action is collected, and counts those
    refusals in :attr:`skipped`. An exception in the worker is raised by the next
    :meth:`collect`. ``cpu`` pins the worker to that core; ``torch_threads`` caps torch's
    intra-op threads (one thread avoids a pool's wake-up cost at batch 1); ``fifo_priority``
    runs it under ``SCHED_FIFO`` (Linux, needs CAP_SYS_NICE). Use it as a context manager, or
    :meth:`start` and :meth:`close`.

    Per collected action it records the inference time and the turnaround (hand-over to done),
    in ns: :attr:`inference_ns`, :attr:`turnaround_ns`.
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
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._done: deque = deque()
        self._thread: threading.Thread | None = None
        self._warm = threading.Event()
        self._error: BaseException | None = None
        self._gen = 0  # a reset drops the results of observations handed over before it
        self._busy = False
        self.skipped = 0
        self.inference_ns: list[int] = []
        self.turnaround_ns: list[int] = []

    def start(self) -> ThreadedPolicy:
        """Start the worker and wait until it has warmed the policy up (before the clock)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name="policy", daemon=True)
            self._thread.start()
            self._warm.wait()
            if self._error is not None:
                self.close()
                raise RuntimeError("the policy thread failed to start") from self._error
        return self

    def close(self, timeout: float = 1.0) -> None:
        """Stop the worker (an inference in progress ends first, for at most ``timeout`` s)."""
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join(timeout)
            self._thread = None

    def __enter__(self) -> ThreadedPolicy:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self._busy:
            raise RuntimeError("ThreadedPolicy.act while an inference is in flight")
        return self.policy.act(obs)

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        self.policy.reset(env_ids)
        self._gen += 1
        self._busy = False

    def ready(self) -> bool:
        if self._busy:
            self.skipped += 1
            return False
        return True

    def submit(self, obs: np.ndarray, due: int) -> None:
        if self._thread is None:
            raise RuntimeError("ThreadedPolicy.submit before start()")
        self._busy = True
        self._jobs.put((self._gen, obs, due, time.perf_counter_ns()))

    def collect(self) -> Sequence[tuple[np.ndarray, int]]:
        if self._error is not None:
            raise RuntimeError("the policy thread failed") from self._error
        if not self._done:
            return _NONE
        out = []
        while self._done:
            gen, action, due, handed, t0, t1 = self._done.popleft()
            if gen == self._gen:
                self._busy = False
                out.append((action, due))
                self.inference_ns.append(t1 - t0)
                self.turnaround_ns.append(t1 - handed)
        return out

    def _serve(self) -> None:
        try:
            if self.cpu is not None:
                os.sched_setaffinity(0, {self.cpu})  # 0: this thread
            if self.fifo_priority is not None:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.fifo_priority))
            if self.torch_threads is not None:
                import torch

                torch.set_num_threads(self.torch_threads)
            zeros = np.zeros((1, self.obs_dim))
            for _ in range(self.warmup):
                self.policy.act(zeros)
        except BaseException as e:  # noqa: BLE001 - handed to the control thread
            self._error = e
        finally:
            self._warm.set()
        clock = time.perf_counter_ns
        while (job := self._jobs.get()) is not None:
            gen, obs, due, handed = job
            try:
                t0 = clock()
                action = self.policy.act(obs)
                self._done.append((gen, action, due, handed, t0, clock()))
            except BaseException as e:  # noqa: BLE001 - handed to the control thread
                self._error = e
                return


__all__ = ["ThreadedPolicy"]
