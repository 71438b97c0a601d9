"""The real-time runner (``hiercontrol run --realtime``): the 1 kHz loop on wall-clock time, the
policy in its own process (or thread).

:class:`RealtimeRun` is the episode loop's :class:`~hiercontrol.evaluation.episode.Pacer`:
each physics step starts at its deadline (every 1 ms from the start), reached by a spin on
``time.perf_counter_ns`` (after a sleep until ``spin_us`` before it, when ``spin_us`` < 1000);
the simulation plays the robot. The policy runs in a
:class:`~hiercontrol.policies.process.ProcessPolicy` (a forked worker: no interpreter lock
shared with the loop) or a :class:`~hiercontrol.policies.threaded.ThreadedPolicy`, which the
controller hands each policy tick's observation and never waits for (see
:class:`~hiercontrol.controller.MultiRateController`). While the loop runs, it and the policy
are pinned to different cores, the garbage collector is frozen and off, torch keeps one thread,
an MLP policy runs as a TorchScript trace and (for a thread) a thread waiting for the GIL gets
it within 200 µs (Python's default: 5 ms). The offline monitors (fall cause, estimator error:
about 170 µs of each tick here) stay out of the loop; ``lock_memory`` keeps the process's pages
resident (``mlockall``), and the record counts the page faults, preemptions and hypervisor steal
of the run. Each is a :class:`RealtimeConfig` field;
docs/evaluation.md says what each buys. The controller's step is timed apart from the rest of
the tick (the simulator's share).

Tick 0 is not timed: the first action is inferred in it synchronously, as in training, and the
clock starts at tick 1.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.controller import MultiRateController
from hiercontrol.evaluation import rt_os
from hiercontrol.interfaces import Policy, Supervisor, SupervisorInput
from hiercontrol.policies.mlp import MLPPolicy
from hiercontrol.policies.process import ProcessPolicy
from hiercontrol.policies.threaded import ThreadedPolicy
from hiercontrol.rates import Rates
from hiercontrol.sim.single import Simulation
from hiercontrol.types import Command, Measurement


class RealtimeConfig(BaseModel):
    """How :class:`RealtimeRun` keeps time."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    spin_us: float | None = Field(
        None,
        ge=0,
        le=1000,
        description="sleep until this long before a deadline, then spin, µs; None: 1000 (spin "
        "throughout) when the loop has a core of its own (pin, 2 cores or more), else 200. An "
        "idle core's wake-up and cold caches cost more than the spin on a virtual machine",
    )
    pin: bool = Field(True, description="the 1 kHz loop and the policy on different cores")
    gc: Literal["off", "freeze", "on"] = Field(
        "off", description="off: collected, frozen and disabled in the loop; freeze: only frozen"
    )
    torch_threads: int | None = Field(
        1, ge=1, le=64, description="torch's intra-op threads in the policy thread (None: torch's)"
    )
    switch_interval_us: float | None = Field(
        200.0, gt=0, le=100000, description="the GIL's switch interval in the loop (None: Python's)"
    )
    trace_policy: bool = Field(
        True,
        description="an MLPPolicy's forward pass traced (TorchScript: one GIL take per "
        "inference, the same actions)",
    )
    diagnostics: bool = Field(
        False, description="the offline monitors (fall cause, estimator error) in the loop"
    )
    policy_runner: Literal["process", "thread"] = Field(
        "process",
        description="process: the policy in a forked worker (its own GIL); thread: in a "
        "thread of the loop's process",
    )
    hand_over: Literal["tick_end", "at_once"] = Field(
        "tick_end",
        description="tick_end: a policy process's job is posted after the policy tick's work "
        "(its inference overlaps the loop's wait); at_once: when the controller submits it",
    )
    fifo_priority: int | None = Field(
        None,
        ge=2,
        le=99,
        description="SCHED_FIFO priority of the 1 kHz thread (the policy "
        "thread's one less; Linux, needs CAP_SYS_NICE); None: the normal scheduler",
    )
    nice: int | None = Field(
        None,
        ge=-20,
        le=19,
        description="the nice value of the 1 kHz thread and of the policy worker it starts "
        "(under -0 needs CAP_SYS_NICE); None: as started. Unlike SCHED_FIFO it leaves the "
        "kernel's real-time throttling out of a spinning loop",
    )
    lock_memory: bool = Field(
        False,
        description="mlockall for the run: no page of the process is paged out or faulted in "
        "lazily while the loop runs (Linux; needs CAP_IPC_LOCK or a raised RLIMIT_MEMLOCK)",
    )


class TimedSupervisor(Supervisor):
    """``supervisor`` with the cost of each of its steps recorded (ns, by tick)."""

    def __init__(self, supervisor: Supervisor, steps: int):
        self.inner, self.ns = supervisor, np.zeros(steps, np.int64)

    def reset(self, meas: Measurement, rates: Rates) -> None:
        self.inner.reset(meas, rates)

    def step(self, tick: SupervisorInput) -> np.ndarray:
        t0 = time.perf_counter_ns()
        tau = self.inner.step(tick)
        self.ns[tick.tick] = time.perf_counter_ns() - t0
        return tau

    @property
    def tripped(self) -> np.ndarray:
        return self.inner.tripped

    def record(self, env: int = 0) -> dict:
        return self.inner.record(env)

    def command(self, command: Command) -> Command:  # the base's would hide the inner one's
        return self.inner.command(command)

    def __getattr__(self, name: str):  # a supervisor's own extras (DefaultSupervisor.phase)
        return getattr(self.inner, name)


def _us(ns: np.ndarray) -> dict[str, float | None]:
    if ns.size == 0:
        return {"p50": None, "p99": None, "max": None}
    p50, p99 = np.percentile(ns, (50, 99)) / 1000.0
    return {"p50": round(float(p50), 2), "p99": round(float(p99), 2),
            "max": round(float(ns.max()) / 1000.0, 2)}  # fmt: skip


class RealtimeRun:
    """One real-time run of ``duration`` s: pass :attr:`policy` and :attr:`supervisor` to the
    episode loop in place of the originals and the run itself as its ``pacer``, inside
    ``with run:`` (which starts the policy thread and sets the loop's affinity, scheduler, GC
    and switch interval, restoring them after)."""

    def __init__(
        self,
        policy: Policy,
        supervisor: Supervisor | None,
        duration: float,
        rates: Rates,
        config: RealtimeConfig | None = None,
    ):
        self.config = cfg = config or RealtimeConfig()
        steps = round(duration * rates.physics_hz)
        cpus = sorted(os.sched_getaffinity(0))
        pin = cfg.pin and len(cpus) > 1
        self.loop_cpu: int | None = cpus[0] if pin else None
        self.policy_cpu: int | None = cpus[-1] if pin else None
        if cfg.trace_policy and isinstance(policy, MLPPolicy):
            policy = policy.traced()
        fifo = None if cfg.fifo_priority is None else cfg.fifo_priority - 1
        runner = ProcessPolicy if cfg.policy_runner == "process" else ThreadedPolicy
        self.policy: ProcessPolicy | ThreadedPolicy = runner(
            policy, self.policy_cpu, cfg.torch_threads, fifo_priority=fifo
        )
        self._post = None
        if isinstance(self.policy, ProcessPolicy) and cfg.hand_over == "tick_end":
            self.policy.post_later = True
            self._post = self.policy.post
        self.supervisor = None if supervisor is None else TimedSupervisor(supervisor, steps)
        self.period_ns = round(rates.physics_dt * 1e9)
        self.decimation = rates.policy_decimation
        # a loop sharing its core with the policy must leave it to the policy while it waits
        self.spin_us = cfg.spin_us if cfg.spin_us is not None else (1000.0 if pin else 200.0)
        self.spin_ns = round(self.spin_us * 1000.0)
        self.lateness = np.zeros(steps, np.int64)
        self.work = np.zeros(steps, np.int64)
        self.ctrl_work = np.zeros(steps, np.int64)  # the controller's step alone
        self.ticks = 0  # the last tick timed
        self.ctrl: MultiRateController | None = None
        self.loadavg: tuple[float, float, float] | None = None
        self._start = self._t0 = 0
        self._nice: int | None = None  # the nice value before the run, to restore
        self._preempted0: int | None = None
        self._preempted1: int | None = None
        self._steal0: int | None = None
        self._steal1: int | None = None
        self._faults0: tuple[int, int] | None = None
        self._faults1: tuple[int, int] | None = None
        self._locked = False

    def __enter__(self) -> RealtimeRun:
        cfg = self.config
        self.loadavg = os.getloadavg()
        self._preempted0, self._steal0 = rt_os.preemptions(), rt_os.steal_ms()
        self._saved = (os.sched_getaffinity(0), sys.getswitchinterval(), gc.isenabled())
        try:
            if self.loop_cpu is not None:
                os.sched_setaffinity(0, {self.loop_cpu})  # 0: this thread, the 1 kHz one
            if cfg.fifo_priority is not None:
                try:
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.fifo_priority))
                except PermissionError as e:
                    raise ValueError("fifo_priority needs CAP_SYS_NICE (root, or a raised "
                                     "RLIMIT_RTPRIO)") from e  # fmt: skip
            if cfg.nice is not None:
                self._nice = os.getpriority(os.PRIO_PROCESS, 0)  # 0: this thread (Linux)
                try:
                    os.setpriority(os.PRIO_PROCESS, 0, cfg.nice)
                except PermissionError as e:
                    raise ValueError(f"nice {cfg.nice} needs CAP_SYS_NICE (root)") from e
            if cfg.lock_memory:
                rt_os.lock_memory()
                self._locked = True
            if cfg.gc != "on":
                gc.collect()
                gc.freeze()  # never scanned again; nor copied on write by a forked worker
            if cfg.gc == "off":
                gc.disable()
            self.policy.start()
            self._faults0 = rt_os.page_faults()  # the worker's start and the lock before it
            if cfg.switch_interval_us is not None:
                sys.setswitchinterval(cfg.switch_interval_us * 1e-6)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._preempted1, self._steal1 = rt_os.preemptions(), rt_os.steal_ms()
        self._faults1 = rt_os.page_faults()
        affinity, interval, enabled = self._saved
        if enabled:
            gc.enable()
        gc.unfreeze()
        sys.setswitchinterval(interval)
        if self.config.fifo_priority is not None:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        if self._nice is not None:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, self._nice)
            except PermissionError:  # unprivileged: a raised nice value cannot come down
                pass
            self._nice = None
        os.sched_setaffinity(0, affinity)
        if self._locked:
            rt_os.unlock_memory()
            self._locked = False
        self.policy.close()

    # -- Pacer -----------------------------------------------------------------------------
    def reset(self, sim: Simulation, ctrl: MultiRateController) -> None:
        self.ctrl = ctrl
        step, record, clock = ctrl.step, self.ctrl_work, time.perf_counter_ns
        last = record.size - 1

        def timed_step(meas: Measurement, command: Command) -> np.ndarray:
            # what the robot's computer does in a tick, apart from the simulator's share
            i, t0 = ctrl.step_count, clock()
            tau = step(meas, command)
            record[min(i, last)] = clock() - t0
            return tau

        ctrl.step = timed_step  # type: ignore[method-assign]  # this run's controller only

    def wait(self, tick: int) -> None:
        if tick == 0:
            return
        clock = time.perf_counter_ns
        if tick == 1:
            self._start = clock()
        deadline = self._start + (tick - 1) * self.period_ns
        left = deadline - clock()
        if left > self.spin_ns:
            time.sleep((left - self.spin_ns) * 1e-9)
        while (now := clock()) < deadline:
            pass
        self.lateness[tick] = now - deadline
        self._t0 = now

    def done(self, tick: int) -> None:
        if tick:
            self.work[tick] = time.perf_counter_ns() - self._t0
            self.ticks = tick
        if self._post is not None:
            self._post()  # a policy tick's job, after its work

    def summary(self) -> dict:
        """``realtime``: the loop's timing (µs), the actions, the supervisor's cost."""
        n, period = self.ticks, self.period_ns
        us = period / 1000.0
        late, work = self.lateness[1 : n + 1], self.work[1 : n + 1]
        pol, ctrl, cfg = self.policy, self.ctrl, self.config
        lat, wrk, own = _us(late), _us(work), _us(self.ctrl_work[1 : n + 1])
        sim_share = _us(work - self.ctrl_work[1 : n + 1])
        sup = _us(self.supervisor.ns[1 : n + 1]) if self.supervisor is not None else None
        f0, f1 = self._faults0, self._faults1 or rt_os.page_faults()
        inf, turn = _us(np.array(pol.inference_ns)), _us(np.array(pol.turnaround_ns))
        # by the tick's place in the policy period (0: the policy tick): where the work piles up
        phase = np.arange(1, n + 1) % self.decimation
        by_phase = [round(float(np.median(work[phase == k])) / 1000.0, 1) if (phase == k).any()
                    else None for k in range(self.decimation)]  # fmt: skip
        over = np.bincount(phase[work > period], minlength=self.decimation)
        slow = np.flatnonzero(work > period)[:OVERRUNS_KEPT] + 1  # the ticks themselves
        overrun_ticks = [{"tick": int(t), "phase": int(t % self.decimation),
                          "work_us": round(self.work[t] / 1000.0, 1),
                          "controller_us": round(self.ctrl_work[t] / 1000.0, 1),
                          "supervisor_us": None if self.supervisor is None
                          else round(self.supervisor.ns[t] / 1000.0, 1),
                          "lateness_us": round(self.lateness[t] / 1000.0, 1)}
                         for t in slow]  # fmt: skip
        return {"realtime": {
            "ticks": n,
            "period_us": us,
            "tick_lateness_p50_us": lat["p50"],
            "tick_lateness_p99_us": lat["p99"],
            "tick_lateness_max_us": lat["max"],
            "tick_work_p50_us": wrk["p50"],
            "tick_work_p99_us": wrk["p99"],
            "tick_work_max_us": wrk["max"],
            "overruns": int((work > period).sum()),
            # the controller's own work (estimator, reference, policy hand-off, law,
            # supervisor), and the rest of the tick: physics, sensor model, monitors
            "controller_work_p50_us": own["p50"],
            "controller_work_p99_us": own["p99"],
            "controller_work_max_us": own["max"],
            "simulator_work_p50_us": sim_share["p50"],
            "simulator_work_p99_us": sim_share["p99"],
            "tick_work_p50_by_phase_us": by_phase,
            "overruns_by_phase": [int(v) for v in over],
            "overrun_ticks": overrun_ticks,  # the first OVERRUNS_KEPT
            # what took the loop's CPU from it: its involuntary context switches, and the
            # hypervisor's steal time over all CPUs (Linux; None where unknown)
            "preemptions": rt_os.delta(self._preempted0, self._preempted1 or rt_os.preemptions()),
            "steal_ms": rt_os.delta(self._steal0, self._steal1 or rt_os.steal_ms()),
            "page_faults_minor": rt_os.delta(f0 and f0[0], f1 and f1[0]),
            "page_faults_major": rt_os.delta(f0 and f0[1], f1 and f1[1]),
            # the benchmark-style figure: the share of the period the loop's slow ticks use
            "work_p99_to_period": None if wrk["p99"] is None else round(wrk["p99"] / us, 4),
            "actions": len(pol.inference_ns) + 1,  # and the first, inferred at tick 0
            "late_actions": None if ctrl is None else ctrl.late_actions,
            "skipped_policy_ticks": pol.skipped,
            "policy_inference_p50_us": inf["p50"],
            "policy_inference_p99_us": inf["p99"],
            "policy_inference_max_us": inf["max"],
            "policy_turnaround_p50_us": turn["p50"],
            "policy_turnaround_p99_us": turn["p99"],
            "policy_turnaround_max_us": turn["max"],
            "supervisor_p50_us": None if sup is None else sup["p50"],
            "supervisor_p99_us": None if sup is None else sup["p99"],
            "supervisor_max_us": None if sup is None else sup["max"],
            "loadavg_1min": None if self.loadavg is None else round(self.loadavg[0], 2),
            "loop_cpu": self.loop_cpu,
            "policy_cpu": self.policy_cpu,
            **cfg.model_dump(),
            "spin_us": self.spin_us,  # the one used
        }}  # fmt: skip


#: the overrunning ticks a run's record lists, the first ones
OVERRUNS_KEPT = 50


def format_summary(rt: dict) -> str:
    """The ``realtime`` record as a few lines for people."""

    def f(key: str) -> str:
        v = rt.get(key)
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:g}"

    return "\n".join([
        f"real time: {rt['ticks']} ticks of {f('period_us')} µs on the wall clock "
        f"(load {f('loadavg_1min')} at the start)",
        f"  tick lateness  p50 {f('tick_lateness_p50_us')}  p99 {f('tick_lateness_p99_us')}  "
        f"max {f('tick_lateness_max_us')} µs",
        f"  tick work      p50 {f('tick_work_p50_us')}  p99 {f('tick_work_p99_us')}  "
        f"max {f('tick_work_max_us')} µs, overruns {rt['overruns']}",
        f"  controller     p50 {f('controller_work_p50_us')}  p99 {f('controller_work_p99_us')}  "
        f"max {f('controller_work_max_us')} µs of it (the simulator's share p50 "
        f"{f('simulator_work_p50_us')}  p99 {f('simulator_work_p99_us')} µs)",
        "  overruns by tick of the policy period (0: the policy tick): "
        + (", ".join(f"{k}: {v}" for k, v in enumerate(rt["overruns_by_phase"]) if v) or "none")
        + f"; the loop preempted {rt.get('preemptions')} times, {rt.get('steal_ms')} ms stolen "
        f"by the hypervisor, {rt.get('page_faults_minor')} minor and "
        f"{rt.get('page_faults_major')} major page faults",
        f"  supervisor     p50 {f('supervisor_p50_us')}  p99 {f('supervisor_p99_us')}  "
        f"max {f('supervisor_max_us')} µs per tick",
        f"  policy {rt.get('policy_runner', 'thread'):7s} inference p50 "
        f"{f('policy_inference_p50_us')}  p99 "
        f"{f('policy_inference_p99_us')}  max {f('policy_inference_max_us')} µs; "
        f"{rt['actions']} actions, {rt['late_actions']} late, {rt['skipped_policy_ticks']} "
        "policy ticks skipped (busy)",
    ])  # fmt: skip


__all__ = ["RealtimeConfig", "RealtimeRun", "TimedSupervisor", "format_summary"]
