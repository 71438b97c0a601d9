"""Where one tick of the real-time loop goes: the parts of ``hiercontrol run --realtime``'s tick
(EKF, default sensor noise, the default supervisor, flat ground at 1 m/s) timed with
``time.perf_counter_ns``, offline (no pacing, the policy inferred in the loop) so that each
part's own cost shows.

Each part is its object's method wrapped by a timer (about 0.1 µs each): the physics step and
the measurement (``sim.step``, ``check_diverged``, ``measure``), the sensor model, the
estimator, the reference, the policy's observation and inference (policy ticks only), the law,
the supervisor (and each of its detectors), the monitors, and ``ctrl.step`` as a whole (the
controller's own work: what the robot's computer does).

    .venv/bin/python experiments/realtime_profile.py [--duration 5] [--supervisor default]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

import numpy as np

TICK = [0]  # the tick being run, for the split by the tick's place in the policy period


def timed(record: dict, name: str, fn):
    clock = time.perf_counter_ns

    def wrapper(*args, **kwargs):
        t0 = clock()
        out = fn(*args, **kwargs)
        record[name].append(clock() - t0)
        record[name + "@"].append(TICK[0])
        return out

    return wrapper


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--supervisor", default="default")
    p.add_argument("--estimator", default="ekf")
    p.add_argument("--process", action="store_true",
                   help="the policy in its worker process, as in a real-time run")  # fmt: skip
    args = p.parse_args(argv)

    import gc

    from hiercontrol.controller import MultiRateController
    from hiercontrol.deploy import load_deployment
    from hiercontrol.estimators import make_estimator
    from hiercontrol.evaluation import episode
    from hiercontrol.evaluation.run_setup import StuckMonitor
    from hiercontrol.evaluation.supervision import supervision
    from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig
    from hiercontrol.sim.single import Simulation

    dep = load_deployment("default")
    rec: dict[str, list[int]] = defaultdict(list)
    reference = dep.reference("auto", 1.0)
    estimator = make_estimator(args.estimator, dep.robot)
    sensors = SensorModel(SensorNoiseConfig.default())
    supervisor, watch = supervision(args.supervisor, dep.robot)
    policy = dep.policy.traced()
    sim = Simulation(dep.robot)
    sim.step = timed(rec, "physics: sim.step", sim.step)
    sim.check_diverged = timed(rec, "physics: check_diverged", sim.check_diverged)
    sim.measure = timed(rec, "physics: measure", sim.measure)

    class TimedSensors:  # a dunder is looked up on the type: wrap the object
        reset = sensors.reset
        standing_gyro = sensors.standing_gyro  # the EKF's standing gyro calibration
        __call__ = staticmethod(timed(rec, "sensor model", sensors.__call__))

    estimator.update = timed(rec, "ctrl: estimator.update", estimator.update)
    reference.query = timed(rec, "ctrl: reference.query", reference.query)
    dep.law.torque = timed(rec, "ctrl: law.torque", dep.law.torque)
    policy.act = timed(rec, "ctrl: policy.act (policy ticks)", policy.act)
    worker = None
    if args.process:
        from hiercontrol.policies.process import ProcessPolicy

        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[0]})  # the loop and the worker apart, as in a real run
        worker = policy = ProcessPolicy(policy, cpu=cpus[-1])
        worker.submit = timed(rec, "ctrl: submit", worker.submit)
        worker.collect = timed(rec, "ctrl: collect", worker.collect)
        worker.submit_inputs = timed(rec, "ctrl: submit_inputs", worker.submit_inputs)
    if supervisor is not None:
        supervisor.step = timed(rec, "ctrl: supervisor.step", supervisor.step)
        for d in supervisor.detectors:
            d.check = timed(rec, f"  supervisor: {d.name}", d.check)
    monitors = [StuckMonitor(float(reference.gait[2])), *watch]
    for m in monitors:
        m.step = timed(rec, f"monitor: {type(m).__name__}", m.step)
    import hiercontrol.controller as controller_mod

    controller_mod.build_observation = timed(
        rec, "ctrl: build_observation", controller_mod.build_observation
    )
    controller_mod.pack_inputs = timed(rec, "ctrl: pack_inputs", controller_mod.pack_inputs)
    dep.law.prepare = timed(rec, "ctrl: law.prepare", dep.law.prepare)
    step = MultiRateController.step
    MultiRateController.step = timed(rec, "CONTROLLER (ctrl.step, all)", step)  # type: ignore[method-assign]
    advance = episode._advance

    def counted(*a):
        out = advance(*a)
        TICK[0] += 1
        return out

    episode._advance = timed(rec, "TICK (_advance, all)", counted)
    if worker is not None:
        worker.start()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        res = episode.run_episode(dep.robot, estimator, reference, dep.law, policy, 1.0,
                                  args.duration, rates=dep.rates, sim=sim,
                                  sensors=TimedSensors(), monitors=monitors,
                                  supervisor=supervisor)  # fmt: skip
    finally:
        MultiRateController.step = step  # type: ignore[method-assign]
        episode._advance = advance
        gc.enable()
        if worker is not None:
            worker.close()
    ticks = len(rec["TICK (_advance, all)"])
    dec = dep.rates.policy_decimation
    print(f"{ticks} ticks, fell {res.fell}; µs per call: p50 p99 max, calls, mean per tick; "
          "mean per tick on the policy tick (phase 0) and on the others")  # fmt: skip
    names = [k for k in rec if not k.endswith("@")]
    for name in sorted(names, key=lambda k: (not k.isupper() and not k[0].isupper(), k)):
        ns, at = np.array(rec[name]), np.array(rec[name + "@"]) % dec
        p50, p99 = np.percentile(ns, (50, 99)) / 1000
        on, off = ns[at == 0].sum() / (ticks / dec), ns[at != 0].sum() / (ticks - ticks / dec)
        print(f"  {name:38s} {p50:8.1f} {p99:8.1f} {ns.max() / 1000:8.1f} {ns.size:7d} "
              f"{ns.sum() / ticks / 1000:8.1f} {on / 1000:8.1f} {off / 1000:8.1f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
