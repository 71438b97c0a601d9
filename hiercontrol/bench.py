"""``hiercontrol bench control``: cost of one 1 kHz tick and of one policy inference.

The baseline measured in the same run is one physics step of the same model (``mj_step2`` +
``mj_step1``, what ``mj_step`` does), so the ratios are comparable across machines. With an
estimator other than the ground truth, the ground-truth tick and controller step are measured
too, interleaved tick by tick with the estimator's on the same sensor readings, so that the
two see the same machine load and their ratio holds on a machine that is not idle.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.estimators import make_estimator
from hiercontrol.joint_laws import make_law
from hiercontrol.policies import MLPPolicy, build_observation
from hiercontrol.references.trot import TrotConfig, TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.sim import Simulation
from hiercontrol.types import Command

TARGET_TICK_US = 50.0
#: tick target with the EKF in it : the ground-truth tick plus the filter's budget
TARGET_TICK_EKF_US = 100.0
TARGET_POLICY_US = 500.0
#: with another estimator: its tick's p99 against the ground-truth tick's, in the same run
TARGET_TICK_P99_RATIO = 2.0


def _stats(ns: np.ndarray) -> tuple[float, float]:
    us = ns / 1000.0
    return round(float(np.median(us)), 2), round(float(np.percentile(us, 99)), 2)


def bench_control(
    ticks: int = 10000,
    law_name: str = "variable-impedance",
    seed: int = 0,
    estimator: str = "ground-truth",
) -> dict:
    """Median and p99 (µs) of estimator + reference + law per tick, policy inference at batch 1.

    ``estimator`` (a :func:`~hiercontrol.estimators.make_estimator` name) runs in the timed
    tick: ``"ground-truth"`` reads the simulator, ``"ekf"`` runs the IMU + kinematics filter on
    the (noise-free) sensors, with the previous tick's reference as its contact prior, as in
    the controller. Also reported, for a full picture of the loop: the simulator's sensor read
    (``Simulation.measure``) and the whole ``MultiRateController.step`` on ticks without and
    with a policy evaluation (MLP policy, 20 ms latency). For an estimator other than
    ``"ground-truth"``, the ground-truth tick and controller step as its baseline (``baseline_*``
    keys and ``*_to_baseline`` ratios), each timed beside the estimator's on the same readings
    (the estimator's drives the robot), the order alternating tick by tick.
    """
    if ticks < 10000:
        raise ValueError(f"ticks must be >= 10000 for a stable p99, got {ticks}")
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    robot = load_robot("a1")
    rates = Rates()
    est = make_estimator(estimator, robot)
    ref_gen = TrotReference(robot, TrotConfig())
    law = make_law(law_name, robot.torque_limits)
    params = law.decode(np.random.default_rng(seed).uniform(-1, 1, (1, law.action_dim)))
    # the baseline's own estimator, reference and law: nothing cached is shared with the timed one
    baseline = estimator != "ground-truth"
    gt, ref_b, law_b = (
        make_estimator("ground-truth", robot),
        TrotReference(robot, TrotConfig()),
        make_law(law_name, robot.torque_limits),
    )
    cmd = Command.forward(1.0)
    sim = Simulation(robot)
    h = ref_gen.gait[2]

    def restand():
        meas = sim.reset(ref_gen.query(np.zeros(1), cmd).q[0], np.array([0, 0, h]))
        est.reset(meas)
        return meas

    meas = restand()
    tick_ns, step_ns, meas_ns, cpu_ns = (np.empty(ticks, np.int64) for _ in range(4))
    base_ns, base_cpu_ns = np.empty(ticks, np.int64), np.empty(ticks, np.int64)
    t = np.zeros(1)
    # the thread's CPU time beside the wall clock, read outside the wall-clock interval: a tick
    # the OS preempts (several ms on a loaded machine) costs no more CPU time than the others
    clock, cpu = time.perf_counter_ns, time.thread_time_ns

    def base_tick(i: int) -> None:
        c0 = cpu()
        t0 = clock()
        s = gt.update(meas)
        law_b.torque(s.q, s.qd, ref_b.query(t, cmd), params)
        t1 = clock()
        base_cpu_ns[i], base_ns[i] = cpu() - c0, t1 - t0

    ref = None
    for i in range(ticks):
        t[0] = i * rates.physics_dt
        if baseline and i % 2:
            base_tick(i)
        c0 = cpu()
        t0 = clock()
        state = est.update(meas, ref)
        ref = ref_gen.query(t, cmd)
        tau = law.torque(state.q, state.qd, ref, params)
        t1 = clock()
        cpu_ns[i] = cpu() - c0
        if baseline and not i % 2:
            base_tick(i)
        t1b = clock()
        sim.step(tau)
        t2 = clock()
        meas = sim.measure()
        t3 = clock()
        tick_ns[i], step_ns[i], meas_ns[i] = t1 - t0, t2 - t1b, t3 - t2
        if sim.data.qpos[2] < 0.15:  # keep the inputs realistic: re-stand a fallen robot
            meas = restand()

    policy = MLPPolicy(law.action_dim)
    obs = build_observation(state, ref_gen.query(t, cmd), cmd, *ref_gen.gait)
    inf_ns = np.empty(ticks, np.int64)
    for _ in range(100):
        policy.act(obs)
    for i in range(ticks):
        t0 = clock()
        policy.act(obs)
        inf_ns[i] = clock() - t0

    ctrl = MultiRateController(est, ref_gen, law, policy, rates)
    ctrl_b = MultiRateController(gt, ref_b, law_b, copy.deepcopy(policy), rates)
    meas = restand()
    ctrl.reset(meas)
    ctrl_b.reset(meas)
    ctrl_ns, ctrl_b_ns = np.empty(ticks, np.int64), np.empty(ticks, np.int64)
    policy_tick = np.zeros(ticks, bool)
    for i in range(ticks):
        policy_tick[i] = ctrl.step_count % rates.policy_decimation == 0
        if baseline and i % 2:
            t0 = clock()
            ctrl_b.step(meas, cmd)
            ctrl_b_ns[i] = clock() - t0
        t0 = clock()
        tau = ctrl.step(meas, cmd)
        ctrl_ns[i] = clock() - t0
        if baseline and not i % 2:
            t0 = clock()
            ctrl_b.step(meas, cmd)
            ctrl_b_ns[i] = clock() - t0
        sim.step(tau)
        meas = sim.measure()
        if sim.data.qpos[2] < 0.15:
            meas = restand()
            ctrl.reset(meas)
            ctrl_b.reset(meas)

    tick_med, tick_p99 = _stats(tick_ns)
    cpu_med, cpu_p99 = _stats(cpu_ns)
    tick_target = TARGET_TICK_US if estimator == "ground-truth" else TARGET_TICK_EKF_US
    step_med, _ = _stats(step_ns)
    pol_med, pol_p99 = _stats(inf_ns)
    ctrl_med, ctrl_p99 = _stats(ctrl_ns[~policy_tick])
    ctrl_pol_med, _ = _stats(ctrl_ns[policy_tick])
    out = {
        "law": law_name,
        "estimator": estimator,
        "ticks": ticks,
        "tick_median_us": tick_med,
        "tick_p99_us": tick_p99,
        # the EKF's filter step runs every few ticks: the mean shows its cost spread out
        "tick_mean_us": round(float(tick_ns.mean()) / 1000.0, 2),
        "tick_cpu_median_us": cpu_med,
        "tick_cpu_p99_us": cpu_p99,
        "policy_inference_median_us": pol_med,
        "policy_inference_p99_us": pol_p99,
        "physics_step_median_us": step_med,
        "measure_median_us": _stats(meas_ns)[0],
        "controller_step_median_us": ctrl_med,
        "controller_step_p99_us": ctrl_p99,
        "controller_policy_step_median_us": ctrl_pol_med,
        "tick_to_physics_step_ratio": round(tick_med / step_med, 3),
        "policy_to_policy_period_ratio": round(pol_med * 1e-6 * rates.policy_hz, 5),
        "tick_target_us": tick_target,
        "policy_target_us": TARGET_POLICY_US,
        "tick_target_met": tick_med <= tick_target,
        "policy_target_met": pol_med <= TARGET_POLICY_US,
    }
    if baseline:
        base_med, base_p99 = _stats(base_ns)
        base_cpu_med, base_cpu_p99 = _stats(base_cpu_ns)
        base_pol_med, _ = _stats(ctrl_b_ns[policy_tick])
        p99_ratio = round(tick_p99 / base_p99, 3)
        out |= {
            "baseline": "ground-truth",
            "baseline_tick_median_us": base_med,
            "baseline_tick_p99_us": base_p99,
            "baseline_controller_policy_step_median_us": base_pol_med,
            "tick_median_to_baseline_ratio": round(tick_med / base_med, 3),
            "tick_p99_to_baseline_ratio": p99_ratio,
            "baseline_tick_cpu_median_us": base_cpu_med,
            "baseline_tick_cpu_p99_us": base_cpu_p99,
            "tick_cpu_p99_to_baseline_ratio": round(cpu_p99 / base_cpu_p99, 3),
            "controller_policy_step_to_baseline_ratio": round(ctrl_pol_med / base_pol_med, 3),
            "tick_p99_ratio_target": TARGET_TICK_P99_RATIO,
            "tick_p99_ratio_target_met": p99_ratio <= TARGET_TICK_P99_RATIO,
        }
    return out
