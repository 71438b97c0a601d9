"""A policy run in its own thread: the :class:`~hiercontrol.interfaces.AsyncPolicy` of a
real-time loop (:mod:`hiercontrol.evaluation.realtime`)."""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from hiercontrol.interfaces import Policy
from hiercontrol.policies.runner import PolicyRunner

_NONE: tuple = ()


class ThreadedPolicy(PolicyRunner):
    """Runs ``policy.act`` in a worker thread, one inference at a time.

    :meth:`submit` and :meth:`collect` take no lock the worker holds for long: the job goes
    through a ``SimpleQueue`` and the result comes back on a ``deque`` (both atomic under the
    GIL). An exception in the worker is raised by the next :meth:`collect`. The options, the
    in-flight guard and the timings are :class:`~hiercontrol.policies.runner.PolicyRunner`'s.
    """

    def __init__(
        self,
        policy: Policy,
        cpu: int | None = None,
        torch_threads: int | None = 1,
        warmup: int = 50,
        fifo_priority: int | None = None,
    ):
        super().__init__(policy, cpu, torch_threads, warmup, fifo_priority)
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._done: deque = deque()
        self._thread: threading.Thread | None = None
        self._warm = threading.Event()
        self._error: BaseException | None = None
        self._gen = 0  # a reset drops the results of observations handed over before it

    def start(self) -> ThreadedPolicy:
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name="policy", daemon=True)
            self._thread.start()
            self._warm.wait()
            if self._error is not None:
                self.close()
                raise RuntimeError("the policy thread failed to start") from self._error
        return self

    def close(self, timeout: float = 1.0) -> None:
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join(timeout)
            self._thread = None

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        self.policy.reset(env_ids)
        self._gen += 1
        self._busy = False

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
            self._setup_worker()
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
