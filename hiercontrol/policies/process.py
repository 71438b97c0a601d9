"""A policy run in its own process: the :class:`~hiercontrol.interfaces.AsyncPolicy` of a
real-time loop (:mod:`hiercontrol.evaluation.realtime`) that shares no interpreter lock with it.

A policy thread (:class:`~hiercontrol.policies.threaded.ThreadedPolicy`) and the 1 kHz loop take
turns at one GIL: whichever holds it, the other waits, so an inference stretches the loop's
tick and the loop's ticks stretch the inference. A forked worker has its own interpreter; the
two meet only in a shared page (the observation or its inputs, the action, the timings) and
two semaphores.
"""

from __future__ import annotations

import gc
import mmap
import multiprocessing as mp
import os
import signal
import time
import traceback
from collections.abc import Sequence

import numpy as np

from hiercontrol.interfaces import Policy
from hiercontrol.policies.observation import INPUT_DIM, observation_from_inputs
from hiercontrol.policies.runner import PolicyRunner

_NONE: tuple = ()
# the shared page's int64 header
_REQ, _DONE, _T0, _T1, _STOP, _GEN, _ERROR, _INPUTS = range(8)
_HEADER = 8  # slots: the buffers start 64 bytes in
_ORPHAN_CHECK_S = 0.5  # an idle worker looks this often whether the loop's process is alive


class ProcessPolicy(PolicyRunner):
    """Runs ``policy.act`` in a forked worker process, one inference at a time.

    The worker is a copy of this process at :meth:`start`: it holds the same policy object
    (weights, trace, runtime session) without pickling it, and acts exactly as ``policy.act``
    would here. :meth:`submit` writes the observation into a shared buffer and posts the job
    semaphore (``sem_post``: it never blocks); :meth:`submit_inputs` writes the observation's
    inputs instead (:func:`~hiercontrol.policies.observation.pack_inputs`, one row) and the
    worker builds the observation from them with the loop's function
    (:func:`~hiercontrol.policies.observation.observation_from_inputs`), out of the loop's
    tick; :attr:`observation` is the one it built. :meth:`collect` tries the result semaphore
    without waiting (``sem_trywait``, a userspace atomic while nothing is there) and copies the
    action out. The semaphores order the buffers' writes and reads on any CPU. :meth:`ready`
    is false from a submit until its action is collected and counts those refusals in
    :attr:`skipped`; it also notices a worker that died. An exception in the worker is raised
    by the next :meth:`collect` (its traceback in the message). :meth:`reset` resets this
    copy of the policy and, before its next inference, the worker's. A worker whose loop's
    process died without stopping it ends by itself within half a second.

    Linux and macOS (it forks). The options, the in-flight guard and the timings are
    :class:`~hiercontrol.policies.runner.PolicyRunner`'s.
    """

    builds_observation = True

    def __init__(
        self,
        policy: Policy,
        cpu: int | None = None,
        torch_threads: int | None = 1,
        warmup: int = 50,
        fifo_priority: int | None = None,
        start_timeout: float = 60.0,
    ):
        if "fork" not in mp.get_all_start_methods():
            raise ValueError("ProcessPolicy forks its worker: use ThreadedPolicy on this system")
        super().__init__(policy, cpu, torch_threads, warmup, fifo_priority)
        self.start_timeout = start_timeout
        self._proc: mp.process.BaseProcess | None = None
        self._due = 0
        self._handed = 0
        #: hold a submitted job until :meth:`post` or the next :meth:`collect` (the real-time
        #: loop posts it at its tick's end: the inference overlaps the loop's wait, not its tick)
        self.post_later = False
        self._unposted = False

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> ProcessPolicy:
        """Fork the worker and wait until it has warmed the policy up (before the clock)."""
        if self._proc is not None:
            return self
        probe = np.asarray(self.policy.act(np.zeros((1, self.obs_dim))))
        self._act_shape, self._act_dtype = probe.shape, probe.dtype
        obs_bytes = 8 * self.obs_dim
        size = 8 * _HEADER + obs_bytes + probe.nbytes + 8 * INPUT_DIM + 8
        pages = -(-size // mmap.PAGESIZE)
        self._buf = mmap.mmap(-1, pages * mmap.PAGESIZE)  # anonymous, shared with the child
        self._hdr = memoryview(self._buf).cast("B").cast("q")
        self._obs = np.frombuffer(self._buf, np.float64, self.obs_dim, 8 * _HEADER)
        self._obs = self._obs.reshape(1, self.obs_dim)
        self._act = np.frombuffer(
            self._buf, probe.dtype, probe.size, 8 * _HEADER + obs_bytes
        ).reshape(probe.shape)
        at = 8 * _HEADER + obs_bytes + probe.nbytes
        at += -at % 8  # float64-aligned
        self._inputs = np.frombuffer(self._buf, np.float64, INPUT_DIM, at).reshape(1, INPUT_DIM)
        ctx = mp.get_context("fork")
        self._job, self._result = ctx.Semaphore(0), ctx.Semaphore(0)
        self._errors_in, self._errors_out = ctx.Pipe(duplex=False)
        self._gen = 0
        self._parent = os.getpid()
        self._proc = ctx.Process(target=self._serve, name="policy", daemon=True)
        self._proc.start()
        self._errors_out.close()  # the worker's end
        give_up = time.monotonic() + self.start_timeout
        while not self._result.acquire(timeout=0.1):
            if not self._proc.is_alive() or time.monotonic() > give_up:
                self.close()
                raise RuntimeError("the policy process failed to start (it died or hung)")
        if self._hdr[_ERROR]:
            err = self._worker_error()
            self.close()
            raise RuntimeError(f"the policy process failed to start:\n{err}")
        return self

    def close(self, timeout: float = 1.0) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        self._hdr[_STOP] = 1
        self._job.release()
        proc.join(timeout)
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout)
        self._errors_in.close()

    # -- Policy / AsyncPolicy --------------------------------------------------------------
    def reset(self, env_ids: np.ndarray | None = None) -> None:
        self.policy.reset(env_ids)
        if self._proc is not None:
            if self._unposted:  # never handed over: nothing to wait for
                self._unposted = False
            elif self._busy:  # the result of an observation handed over before the reset
                self._drop_in_flight()
            self._gen += 1
            self._hdr[_GEN] = self._gen
        self._busy = False

    def _check_worker(self) -> None:
        if self._proc is not None and self._proc.exitcode is not None:
            raise RuntimeError(f"the policy process died (exit code {self._proc.exitcode})")

    def submit(self, obs: np.ndarray, due: int) -> None:
        if self._proc is None:
            raise RuntimeError("ProcessPolicy.submit before start()")
        if obs.shape != self._obs.shape:
            raise ValueError(f"ProcessPolicy takes one observation {self._obs.shape}, got "
                             f"{obs.shape}")  # fmt: skip
        self._obs[...] = obs
        self._hand_over(due, 0)

    def submit_inputs(self, inputs: np.ndarray, due: int) -> None:
        if self._proc is None:
            raise RuntimeError("ProcessPolicy.submit_inputs before start()")
        if inputs.shape != self._inputs.shape:
            raise ValueError(f"ProcessPolicy takes one row of inputs {self._inputs.shape}, got "
                             f"{inputs.shape}")  # fmt: skip
        self._inputs[...] = inputs
        self._hand_over(due, 1)

    @property
    def observation(self) -> np.ndarray:
        """The observation of the last collected action, as the worker had it (a copy)."""
        return self._obs.copy()

    def post(self) -> None:
        """Hand a job held by :attr:`post_later` over to the worker (nothing if none is held)."""
        if self._unposted:
            self._unposted = False
            self._handed = time.perf_counter_ns()
            self._job.release()

    def _hand_over(self, due: int, inputs: int) -> None:
        self._busy, self._due = True, due
        self._hdr[_INPUTS] = inputs
        self._hdr[_REQ] += 1
        if self.post_later:
            self._unposted = True
        else:
            self._handed = time.perf_counter_ns()
            self._job.release()

    def collect(self) -> Sequence[tuple[np.ndarray, int]]:
        if self._unposted:  # held past its tick's end (a loop without the pacer's post)
            self.post()
            return _NONE
        if not self._busy or not self._result.acquire(False):
            return _NONE
        hdr = self._hdr
        if hdr[_ERROR]:
            raise RuntimeError(f"the policy process failed:\n{self._worker_error()}")
        self._busy = False
        action = self._act.copy()
        self.inference_ns.append(hdr[_T1] - hdr[_T0])
        self.turnaround_ns.append(hdr[_T1] - self._handed)  # one clock: CLOCK_MONOTONIC
        return ((action, self._due),)

    # -- internals -------------------------------------------------------------------------
    def _drop_in_flight(self) -> None:
        give_up = time.monotonic() + 5.0
        while not self._result.acquire(timeout=0.01):
            if self._proc is None or not self._proc.is_alive() or time.monotonic() > give_up:
                raise RuntimeError("the policy process stopped answering")

    def _worker_error(self) -> str:
        if self._errors_in.poll(1.0):
            return self._errors_in.recv()
        return "(no report: the worker died)"

    def _fail(self, e: BaseException) -> None:
        self._hdr[_ERROR] = 1
        self._errors_out.send("".join(traceback.format_exception(e)))
        self._result.release()

    def _serve(self) -> None:  # the worker process
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the loop's to handle
        self._errors_in.close()
        try:
            self._setup_worker()
            zeros = np.zeros((1, self.obs_dim))
            for _ in range(self.warmup):
                self.policy.act(zeros)
                observation_from_inputs(np.zeros((1, INPUT_DIM)))
            gc.collect()
            gc.freeze()
            gc.disable()  # no collection in the middle of an inference
        except BaseException as e:  # noqa: BLE001 - handed to the control process
            self._fail(e)
            return
        self._result.release()  # warm
        hdr, clock, gen, obs = self._hdr, time.perf_counter_ns, 0, np.empty_like(self._obs)
        while True:
            if not self._job.acquire(timeout=_ORPHAN_CHECK_S):
                if os.getppid() != self._parent:
                    return  # the loop's process died without stopping it (SIGKILL)
                continue
            if hdr[_STOP]:
                return
            try:
                if hdr[_GEN] != gen:
                    gen = hdr[_GEN]
                    self.policy.reset()
                if hdr[_INPUTS]:  # built here, out of the loop's tick; the loop may read it
                    self._obs[...] = obs[...] = observation_from_inputs(self._inputs)
                else:
                    obs[...] = self._obs
                t0 = clock()
                action = self.policy.act(obs)
                t1 = clock()
                self._act[...] = action
                hdr[_T0], hdr[_T1], hdr[_DONE] = t0, t1, hdr[_REQ]
            except BaseException as e:  # noqa: BLE001 - handed to the control process
                self._fail(e)
                return
            self._result.release()


__all__ = ["ProcessPolicy"]
