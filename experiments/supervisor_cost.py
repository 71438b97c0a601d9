"""The default supervisor's cost per tick, by detector, on recorded ticks of a clean run (EKF,
default sensor noise, flat ground at 1 m/s): the ticks are recorded once, then replayed through
a fresh supervisor ``--repeat`` times, so the figures hold the supervisor alone.

    .venv/bin/python experiments/supervisor_cost.py [--ticks 2000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from hiercontrol.supervisor.recorder import TickRecorder


def record(ticks: int):
    from hiercontrol.deploy import load_deployment
    from hiercontrol.estimators import make_estimator
    from hiercontrol.evaluation.episode import run_episode
    from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig

    dep = load_deployment("default")
    rec = TickRecorder()
    run_episode(dep.robot, make_estimator("ekf", dep.robot), dep.reference("auto", 1.0),
                dep.law, dep.policy, 1.0, ticks / 1000, rates=dep.rates,
                sensors=SensorModel(SensorNoiseConfig.default()), supervisor=rec)  # fmt: skip
    return dep.robot, rec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    from hiercontrol.supervisor import DefaultSupervisor

    robot, rec = record(args.ticks)
    sup = DefaultSupervisor(robot)
    clock = time.perf_counter_ns
    per: dict[str, list[int]] = {d.name: [] for d in sup.detectors}
    total: list[int] = []
    gc.collect()
    gc.disable()
    for _ in range(args.repeat):
        sup.reset(rec.meas0, rec.rates)
        for x in rec.ticks:
            t0 = clock()
            sup.step(x)
            total.append(clock() - t0)
        sup.reset(rec.meas0, rec.rates)
        for x in rec.ticks:
            for d in sup.detectors:
                t0 = clock()
                d.check(x)
                per[d.name].append(clock() - t0)
    gc.enable()
    print(f"{len(rec.ticks)} ticks x {args.repeat}; µs: p50 p99")
    for name, ns in [("supervisor.step", total), *per.items()]:
        p50, p99 = np.percentile(ns, (50, 99)) / 1000
        print(f"  {name:16s} {p50:7.2f} {p99:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
