"""A custom state estimator: ground truth with a low-pass filter on the base velocity.

``LowPassVelocity`` implements ``StateEstimator`` (``reset`` and ``update``): it asks the
ground-truth estimator for the state and smooths the body-frame linear and angular velocity
with a first-order filter (cutoff ``cutoff_hz``, one update per control tick), the kind of
filtering a real velocity estimate gets. The controller calls it at 1 kHz and the policy sees
its output. The loop is the README's (trot reference, variable-impedance law, 50 Hz policy,
20 ms latency, 1 s at 1 m/s on a ``Simulation``) with the shipped policy instead of the nominal
one, since the nominal policy ignores its observation and so any estimator; it runs once with
ground truth and once with the filter.

    python examples/custom_estimator.py
"""

from __future__ import annotations

import json

import numpy as np

from hiercontrol.controller import MultiRateController
from hiercontrol.deploy import load_deployment
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.interfaces import StateEstimator
from hiercontrol.sim import Simulation
from hiercontrol.types import Command, Measurement, Reference, RobotState


class LowPassVelocity(StateEstimator):
    """Ground truth, base velocities through y += a (x - y), a = 1 - exp(-2 pi fc dt)."""

    def __init__(self, cutoff_hz: float = 20.0, control_hz: int = 1000):
        self.truth = GroundTruthEstimator()
        self.alpha = 1.0 - np.exp(-2 * np.pi * cutoff_hz / control_hz)
        self.lin = self.ang = None

    def reset(self, meas: Measurement) -> None:
        self.truth.reset(meas)
        self.lin = self.ang = None  # start from the first reading

    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        s = self.truth.update(meas, ref)
        if self.lin is None:
            self.lin, self.ang = s.base_lin_vel.copy(), s.base_ang_vel.copy()
        self.lin += self.alpha * (s.base_lin_vel - self.lin)
        self.ang += self.alpha * (s.base_ang_vel - self.ang)
        return RobotState(base_pos=s.base_pos, base_quat=s.base_quat, base_lin_vel=self.lin.copy(),
                          base_ang_vel=self.ang.copy(), gravity=s.gravity, q=s.q, qd=s.qd,
                          contacts=s.contacts)  # fmt: skip


def trot(estimator: StateEstimator, seconds: float = 1.0, cmd_vel: float = 1.0):
    """The shipped policy (it reads the estimate) trotting on flat ground; the estimator's
    velocity and the truth at every tick."""
    dep = load_deployment("default")  # law, policy, reference config and Rates it was trained for
    reference = dep.reference("trot", cmd_vel)
    ctrl = MultiRateController(estimator, reference, dep.law, dep.policy, dep.rates)
    sim = Simulation(dep.robot)
    cmd = Command.forward(cmd_vel)
    meas = sim.reset(
        reference.query(np.zeros(1), cmd).q[0], np.array([0.0, 0.0, reference.gait[2]])
    )
    ctrl.reset(meas)
    truth = GroundTruthEstimator()
    true_v, est_v = [], []
    for _ in range(round(seconds * dep.rates.physics_hz)):
        sim.step(ctrl.step(meas, cmd))
        true_v.append(truth.update(meas).base_lin_vel[0])  # the truth at this tick
        est_v.append(ctrl.state.base_lin_vel[0])  # what the policy and the law saw
        meas = sim.measure()
    return sim, np.array(true_v), np.array(est_v)


def main() -> dict:
    out = {}
    for name, est in (("ground_truth", GroundTruthEstimator()), ("low_pass", LowPassVelocity())):
        sim, true_v, est_v = trot(est)
        rms = float(np.sqrt(np.mean((est_v - true_v) ** 2)))
        jitter = float(np.sqrt(np.mean(np.diff(est_v[:, 0]) ** 2)))  # vx change per tick
        out[name] = {
            "sim_time": round(sim.time, 3),
            "distance_x": round(float(sim.data.qpos[0]), 4),
            "velocity_rms_error": round(rms, 4),
            "vx_jitter": round(jitter, 5),
            "fell": bool(sim.fell()),
        }
        r = out[name]
        print(f"{name:>12}: {r['distance_x']:.3f} m in {r['sim_time']} s, estimate vs truth rms "
              f"{r['velocity_rms_error']:.4f} m/s, vx change per tick {r['vx_jitter']:.5f} m/s, "
              f"fell: {r['fell']}")  # fmt: skip
    return out


if __name__ == "__main__":
    print("summary", json.dumps(main()))
