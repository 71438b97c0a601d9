"""The real-time runner: the policy in its own thread never holds up the 1 kHz loop; late
actions are counted; a stalled policy trips the supervisor; ``run --realtime`` reports it all.

No timing target is asserted (the numbers are the machine's, and other work shares it): the
policies here are slowed in ticks of the loop, not in seconds, so the counts are exact.
"""

from __future__ import annotations

import ctypes
import json
import os
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.interfaces import Policy

RT_FIELDS = ("ticks", "tick_lateness_p50_us", "tick_lateness_p99_us", "tick_lateness_max_us",
             "tick_work_p50_us", "tick_work_p99_us", "tick_work_max_us", "overruns",
             "actions", "late_actions", "skipped_policy_ticks", "policy_inference_p50_us",
             "policy_inference_p99_us", "policy_inference_max_us", "supervisor_p50_us",
             "supervisor_p99_us", "supervisor_max_us", "controller_work_p50_us",
             "controller_work_p99_us", "controller_work_max_us", "simulator_work_p50_us",
             "simulator_work_p99_us", "policy_runner", "loadavg_1min", "overrun_ticks",
             "preemptions", "steal_ms")  # fmt: skip


@pytest.fixture(scope="module")
def dep():
    from hiercontrol.deploy import load_deployment

    return load_deployment("default")


class TickSlow(Policy):
    """The shipped policy, whose every inference lasts ``ticks`` of the loop (it waits for the
    controller's step count); from ``stall_at`` on it never returns until :attr:`release`."""

    def __init__(self, policy: Policy, ticks: int, stall_at: int | None = None):
        self.policy, self.ticks, self.stall_at = policy, ticks, stall_at
        self.obs_dim, self.action_dim = policy.obs_dim, policy.action_dim
        self.now: Callable[[], int | None] = lambda: None  # the loop's step count, once running
        self.release = threading.Event()
        self.spans: list[tuple[int, int]] = []  # (first, last) step seen during an inference

    def act(self, obs):
        action = self.policy.act(obs)
        if threading.current_thread() is threading.main_thread():
            return action  # the first action, inferred synchronously at tick 0
        start = self.now()
        if start is None:
            return action  # the thread's warm-up
        if self.stall_at is not None and start >= self.stall_at:
            self.release.wait(30.0)
            return action
        give_up = time.monotonic() + 30.0
        while (self.now() or 0) < start + self.ticks:
            if time.monotonic() > give_up:
                raise AssertionError("the loop stopped ticking while the policy ran")
            time.sleep(1e-4)
        self.spans.append((start, self.now() or 0))
        return action


def realtime_episode(dep, policy: Policy, duration: float, rates=None, config=None,
                     runner: str = "thread"):  # fmt: skip
    """A real-time run of ``policy``; a :class:`TickSlow` one in a thread (it reads the loop's
    step count, which a forked worker would not see move)."""
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.episode import run_episode
    from hiercontrol.evaluation.realtime import RealtimeConfig, RealtimeRun
    from hiercontrol.evaluation.supervision import SupervisorMonitor
    from hiercontrol.supervisor import DefaultSupervisor

    rates = rates or dep.rates
    supervisor = DefaultSupervisor(dep.robot, config)
    rt = RealtimeRun(policy, supervisor, duration, rates, RealtimeConfig(policy_runner=runner))
    release = getattr(policy, "release", threading.Event())
    if isinstance(policy, TickSlow):
        policy.now = lambda: rt.ctrl.step_count if rt.ctrl is not None else None
    try:
        with rt:
            res = run_episode(dep.robot, GroundTruthEstimator(), dep.reference("trot", 1.0),
                              dep.law, rt.policy, 1.0, duration, rates=rates,
                              monitors=[SupervisorMonitor(supervisor)],
                              supervisor=rt.supervisor, pacer=rt)  # fmt: skip
            release.set()  # before the thread is joined
    finally:
        release.set()
    return res, rt


@pytest.mark.slow  # wall-clock scheduling: on a loaded machine a held-up thread reads as a stall
def test_a_slow_policy_never_holds_up_the_loop_and_its_late_actions_are_counted(dep):
    from hiercontrol.rates import Rates
    from hiercontrol.supervisor import SupervisorConfig

    rates = Rates(latency_s=0.005)  # due 5 ticks after the observation, done 8 after it
    slow = TickSlow(dep.policy, ticks=8)
    # a loaded machine may hold the policy thread up for some ticks more: no trip for that here
    config = SupervisorConfig(policy_periods=5)
    res, rt = realtime_episode(dep, slow, 1.0, rates, config)
    out = res.extra["realtime"]
    assert res.sim_time == pytest.approx(1.0) and not res.fell
    assert out["ticks"] == 999
    # the loop went on ticking through every inference (8 ticks each: had it waited for one,
    # that inference would never have ended)
    # (how many inferences run depends on how often a loaded machine schedules the thread)
    assert len(slow.spans) >= 10 and all(b - a >= 8 for a, b in slow.spans)
    # each due 5 ticks after its observation and done 8 after: all late but the synchronous
    # first; each back before the next policy tick, unless load held the thread up
    assert out["actions"] + out["skipped_policy_ticks"] == 50 and out["actions"] >= 10
    assert out["late_actions"] == out["actions"] - 1
    assert not res.extra["supervisor"]["fired"]
    assert rt.policy.turnaround_ns and min(rt.policy.turnaround_ns) > 0


@pytest.mark.slow  # wall-clock scheduling: on a loaded machine a held-up thread reads as a stall
def test_a_stalled_policy_trips_the_policy_age_detector_two_periods_on(dep):
    stall = TickSlow(dep.policy, ticks=1, stall_at=300)
    res, rt = realtime_episode(dep, stall, 1.0)
    rec, out = res.extra["supervisor"], res.extra["realtime"]
    # the last action: observed at 280, back a tick or so later; at 300 the policy stalls
    assert rec["fired"] and rec["reason"] == "policy"
    assert "no action for 40 ticks (2.0 policy periods)" in rec["detail"]
    assert 320 < rec["tick"] <= 360  # later than 340 only if load held the thread up
    assert out["ticks"] == 999  # the loop ran on, the safe mode in charge
    assert out["skipped_policy_ticks"] >= 30  # ticks 320 ... 980, the stalled one still busy
    assert out["late_actions"] == 0


class StallsInWorker(Policy):
    """The shipped policy, whose worker never returns from its ``stall_at``-th inference after
    the warm-up (a process's copy counts its own calls)."""

    def __init__(self, policy: Policy, stall_at: int, warmup: int = 50):
        self.policy, self.stall_at, self.calls = policy, stall_at + warmup + 1, 0
        self.obs_dim, self.action_dim = policy.obs_dim, policy.action_dim

    def act(self, obs):
        self.calls += 1
        if self.calls == self.stall_at and os.getpid() != MAIN_PID:
            time.sleep(30.0)  # the worker is terminated long before
        return self.policy.act(obs)


MAIN_PID = os.getpid()


def test_a_stalled_policy_process_trips_the_policy_age_detector(dep):
    stall = StallsInWorker(dep.policy, stall_at=10)  # the 10th handed-over observation
    res, rt = realtime_episode(dep, stall, 1.0, runner="process")
    rec, out = res.extra["supervisor"], res.extra["realtime"]
    assert out["policy_runner"] == "process"
    assert rec["fired"] and rec["reason"] == "policy"
    # observed at 200, its result never comes: two periods after the one of tick 180 came back
    assert 220 < rec["tick"] <= 300  # later than ~240 only if load held the worker up
    assert out["ticks"] == 999 and out["skipped_policy_ticks"] >= 30


def test_the_policy_process_acts_as_the_policy_bit_for_bit(dep, rng):
    from hiercontrol.policies.process import ProcessPolicy

    traced = dep.policy.traced()
    with ProcessPolicy(traced) as pp:
        for k in range(30):
            obs = rng.normal(0.0, 3.0, (1, traced.obs_dim))
            assert pp.ready()
            pp.submit(obs, due=k)
            assert not pp.ready()  # one in flight at a time
            give_up = time.monotonic() + 10.0
            while not (out := pp.collect()):
                assert time.monotonic() < give_up
            [(action, due)] = out
            assert due == k and np.array_equal(action, dep.policy.act(obs))
        assert len(pp.inference_ns) == 30 and min(pp.turnaround_ns) >= min(pp.inference_ns) > 0
        assert pp.skipped == 30


def test_a_failing_or_dying_policy_process_is_an_error_in_the_loop(dep):
    from hiercontrol.policies.process import ProcessPolicy

    class Fails(Policy):
        obs_dim, action_dim = dep.policy.obs_dim, dep.policy.action_dim

        def act(self, obs):
            if obs[0, 0] == 1:
                raise FloatingPointError("bad weights")
            if obs[0, 0] == 2:
                os._exit(3)
            return np.zeros((1, self.action_dim))

    def handed(tp, first: float) -> None:
        obs = np.zeros((1, tp.obs_dim))
        obs[0, 0] = first
        tp.submit(obs, due=20)

    with ProcessPolicy(Fails()) as tp:  # the warm-up's zeros pass
        handed(tp, 1.0)
        give_up = time.monotonic() + 10.0
        with pytest.raises(RuntimeError, match="policy process failed") as err:
            while time.monotonic() < give_up:
                tp.collect()
        assert "FloatingPointError: bad weights" in str(err.value)
    with ProcessPolicy(Fails()) as tp:
        handed(tp, 2.0)
        give_up = time.monotonic() + 10.0
        with pytest.raises(RuntimeError, match="policy process died"):
            while time.monotonic() < give_up:
                tp.ready()
    with pytest.raises(RuntimeError, match="failed to start"):
        ProcessPolicy(Fails(), warmup=0, cpu=10_000).start()  # no such core


def test_the_policy_process_ends_with_the_loop_s_process(dep):
    """A loop's process killed without closing its worker leaves no worker behind."""
    import signal

    from hiercontrol.policies.process import ProcessPolicy

    read, write = os.pipe()
    loop = os.fork()
    if loop == 0:  # the loop's process: start a worker, report its pid, wait to be killed
        try:
            pp = ProcessPolicy(dep.policy, warmup=1).start()
            os.write(write, str(pp._proc.pid).encode())
            time.sleep(60.0)
        finally:
            os._exit(1)
    os.close(write)
    worker = int(os.read(read, 32) or 0)
    os.close(read)
    assert worker > 0
    os.kill(loop, signal.SIGKILL)
    os.waitpid(loop, 0)
    give_up = time.monotonic() + 10.0
    while time.monotonic() < give_up:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.kill(worker, signal.SIGKILL)
    raise AssertionError("the worker outlived its loop's process")


def test_a_failing_policy_thread_is_an_error_in_the_loop(dep):
    from hiercontrol.policies.threaded import ThreadedPolicy

    class Fails(Policy):
        obs_dim, action_dim = dep.policy.obs_dim, dep.policy.action_dim

        def act(self, obs):
            if obs.any():
                raise FloatingPointError("bad weights")
            return np.zeros((1, self.action_dim))

    with ThreadedPolicy(Fails()) as tp:  # the warm-up's zeros pass
        tp.submit(np.ones((1, tp.obs_dim)), due=20)
        give_up = time.monotonic() + 10.0
        while tp._error is None and time.monotonic() < give_up:
            time.sleep(1e-3)
        with pytest.raises(RuntimeError, match="policy thread failed") as err:
            tp.collect()
        assert isinstance(err.value.__cause__, FloatingPointError)


def test_config_errors_name_the_field_and_range():
    from hiercontrol.evaluation.realtime import RealtimeConfig
    from hiercontrol.overrides import format_validation_error

    with pytest.raises(ValidationError) as err:
        RealtimeConfig(spin_us=2000)
    msg = format_validation_error(err.value)
    assert msg.startswith("spin_us: ") and "1000" in msg and "\n" not in msg
    with pytest.raises(ValidationError, match="gc"):
        RealtimeConfig(gc="sometimes")
    with pytest.raises(ValidationError, match="nice"):
        RealtimeConfig(nice=-21)


def test_cli_realtime_config_sets_the_loops_nice_value_and_restores_it(capsys):
    import os

    from hiercontrol.cli import main

    before = os.getpriority(os.PRIO_PROCESS, 0)
    rc = main(["run", "--realtime", "--realtime-config", f"nice={min(before + 2, 19)}",
               "--course", "flat", "--duration", "0.3", "--json"])  # fmt: skip
    assert rc == 0
    rt = json.loads(capsys.readouterr().out)["realtime"]
    assert rt["nice"] == min(before + 2, 19)
    if os.geteuid() == 0:  # an unprivileged process cannot lower its nice value again
        assert os.getpriority(os.PRIO_PROCESS, 0) == before
    assert main(["run", "--realtime-config", "nice=1", "--duration", "0.1"]) != 0
    assert "needs --realtime" in capsys.readouterr().err


def test_cli_realtime_run_reports_the_loop_with_ekf_and_supervisor(capsys):
    from hiercontrol.cli import main

    rc = main(["run", "--realtime", "--course", "flat", "--cmd-vel", "1.0", "--duration", "2",
               "--estimator", "ekf", "--supervisor", "default", "--json"])  # fmt: skip
    assert rc == 0
    run = json.loads(capsys.readouterr().out)
    rt = run["realtime"]
    assert set(RT_FIELDS) <= set(rt) and "cpu" in run["versions"]
    assert "estimator_velocity_rmse" not in run and "drift" not in run  # offline monitors
    assert run["sim_time"] == pytest.approx(2.0) and not run["fell"]
    assert rt["ticks"] == 1999 and 0 <= rt["overruns"] <= rt["ticks"]
    assert sum(rt["overruns_by_phase"]) == rt["overruns"] and len(rt["overruns_by_phase"]) == 20
    assert len(rt["tick_work_p50_by_phase_us"]) == 20
    slow = rt["overrun_ticks"]  # each overrunning tick, the first 50
    assert len(slow) == min(rt["overruns"], 50)
    assert all(t["work_us"] > rt["period_us"] and t["phase"] == t["tick"] % 20 for t in slow)
    if run["supervisor"]["fired"]:  # only a loaded machine's starved policy thread trips it
        assert run["supervisor"]["reason"] == "policy" and rt["skipped_policy_ticks"] > 0
    else:
        assert run["mean_forward_velocity"] > 0.5
    # the last one may still be in flight at the end
    assert rt["actions"] + rt["skipped_policy_ticks"] in (99, 100)
    assert 0 <= rt["late_actions"] <= rt["actions"]
    for what in ("tick_lateness", "tick_work", "policy_inference"):
        p50, p99, top = (rt[f"{what}_{q}_us"] for q in ("p50", "p99", "max"))
        assert 0 <= p50 <= p99 <= top
    assert 0 < rt["supervisor_p50_us"] <= rt["supervisor_p99_us"]
    assert rt["tick_work_p50_us"] > rt["supervisor_p50_us"]  # the supervisor is part of a tick
    # ... of the controller's step, which is part of the tick
    assert rt["supervisor_p50_us"] < rt["controller_work_p50_us"] < rt["tick_work_p50_us"]
    assert rt["policy_runner"] == "process" and rt["simulator_work_p50_us"] > 0
    assert run["wall_time"] >= 1.99  # held to the wall clock (no upper bound: load)


def test_cli_realtime_prints_its_block(capsys):
    from hiercontrol.cli import main

    assert main(["run", "--realtime", "--course", "flat", "--duration", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "real time: 299 ticks of 1000 µs" in out
    assert "tick lateness  p50" in out and "overruns" in out and "late" in out
    assert "controller     p50" in out and "policy process inference" in out


def test_without_late_actions_a_realtime_run_is_the_offline_run():
    from hiercontrol.evaluation.realtime import RealtimeConfig
    from hiercontrol.evaluation.run_setup import RunSetup, run

    setup = dict(course="flat", cmd_vel=1.0, duration=1.0, estimator="ekf", supervisor="default")
    offline = run(RunSetup(**setup)).summary
    # the traced policy's actions too; with the offline monitors, for all the keys
    config = RealtimeConfig(diagnostics=True)
    rt = run(RunSetup(**setup, realtime=True, realtime_config=config)).summary
    timing = ("wall_time", "real_time_factor", "realtime")
    if rt["realtime"]["late_actions"] or rt["realtime"]["skipped_policy_ticks"]:
        pytest.skip("a loaded machine made an action late: the runs differ by design")
    # each action is due 20 ticks after its observation, so when it comes back is invisible
    assert {k: v for k, v in rt.items() if k not in timing} == {
        k: v for k, v in offline.items() if k not in timing
    }


def test_the_traced_policy_acts_as_the_policy_bit_for_bit(dep, rng):
    traced = dep.policy.traced()
    obs = rng.normal(0.0, 3.0, (64, dep.policy.obs_dim))
    assert np.array_equal(traced.act(obs), dep.policy.act(obs))
    assert traced.obs_dim == dep.policy.obs_dim and traced.action_dim == dep.policy.action_dim


def test_the_timed_supervisor_hands_on_the_inner_ones_command():
    """The real-time wrapper times the inner supervisor and hands its command on (a policy
    stop lowers it), not the base class's unchanged one."""
    from hiercontrol.evaluation.realtime import TimedSupervisor
    from hiercontrol.supervisor.recorder import TickRecorder
    from hiercontrol.types import Command

    class Halving(TickRecorder):
        def command(self, command: Command) -> Command:
            return Command(v_xy=command.v_xy / 2, yaw_rate=command.yaw_rate, yaw=command.yaw)

    out = TimedSupervisor(Halving(), 10).command(Command.forward(1.0))
    assert out.v_xy[0, 0] == 0.5


def _locked_kb() -> int:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmLck:"))


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="Linux's /proc")
def test_lock_memory_locks_the_process_for_the_run_and_counts_page_faults(capsys, monkeypatch):
    from hiercontrol.cli import main
    from hiercontrol.evaluation import rt_os

    seen, lock = [], rt_os.lock_memory
    monkeypatch.setattr(rt_os, "lock_memory", lambda: (lock(), seen.append(_locked_kb())))

    rc = main(["run", "--realtime", "--realtime-config", "lock_memory=true", "--course", "flat",
               "--duration", "0.3", "--json"])  # fmt: skip
    out = capsys.readouterr()
    if rc != 0:  # an unprivileged process with a small RLIMIT_MEMLOCK: refused by name
        assert "lock_memory: mlockall failed" in out.err and "RLIMIT_MEMLOCK" in out.err
        return
    rt = json.loads(out.out)["realtime"]
    assert rt["lock_memory"] is True
    assert seen and seen[0] > 100_000  # the whole process (torch, MuJoCo): hundreds of MB
    assert rt["page_faults_minor"] >= 0 and rt["page_faults_major"] >= 0
    assert _locked_kb() == 0  # unlocked after the run


def test_lock_memory_refused_names_what_it_needs(monkeypatch):
    from hiercontrol.evaluation import rt_os

    class NoLock:
        def mlockall(self, flags):
            ctypes.set_errno(1)  # EPERM
            return -1

    monkeypatch.setattr(rt_os, "_libc", NoLock)
    with pytest.raises(ValueError, match=r"lock_memory: mlockall failed \(.*\).*CAP_IPC_LOCK"):
        rt_os.lock_memory()
