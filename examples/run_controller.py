"""Compose the controller of the shipped policy by hand and run it for 2 s on flat ground.

The four layers, as `hiercontrol.load_policy` builds them from the checkpoint: the estimator
(ground truth here), the trot reference (eq. 1, with the checkpoint's gait), the joint law
(variable impedance, eq. 2-3) and the policy (50 Hz, 20 ms latency), under one
`MultiRateController` stepping at 1 kHz on a MuJoCo `Simulation`.

    python examples/run_controller.py [--cmd-vel 1.0] [--seconds 2]
"""

import argparse
import json

import numpy as np

import hiercontrol as hc
from hiercontrol.controller import MultiRateController
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.sim import Simulation
from hiercontrol.types import Command

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--cmd-vel", type=float, default=1.0)
p.add_argument("--seconds", type=float, default=2.0)
args = p.parse_args()

dep = hc.load_policy("default")  # robot, law, policy, reference config and rates of the file
ref = dep.reference("trot", args.cmd_vel)
ctrl = MultiRateController(GroundTruthEstimator(), ref, dep.law, dep.policy, dep.rates)
sim = Simulation(dep.robot)
cmd = Command.forward(args.cmd_vel)
meas = sim.reset(ref.query(np.zeros(1), cmd).q[0], np.array([0.0, 0.0, ref.gait[2]]))
ctrl.reset(meas)
for _ in range(round(args.seconds * dep.rates.physics_hz)):  # the policy acts every 20th step
    sim.step(ctrl.step(meas, cmd))
    meas = sim.measure()

x, y, z = sim.data.qpos[:3]
out = {"law": dep.law_name, "latency_ms": dep.latency_ms, "time": round(sim.time, 3),
       "x": round(float(x), 3), "y": round(float(y), 3), "z": round(float(z), 3),
       "mean_velocity": round(float(x) / sim.time, 3)}  # fmt: skip
print(f"{dep.law_name} policy, {dep.latency_ms:g} ms: {x:.2f} m forward in {sim.time:.1f} s "
      f"({x / sim.time:.2f} m/s at {args.cmd_vel} m/s), torso at {z:.3f} m")  # fmt: skip
print("summary " + json.dumps(out))
