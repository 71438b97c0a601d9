"""A custom reference generator: stand and sway sideways, driven by the multi-rate controller.

``StandingSway`` implements ``ReferenceGenerator`` (``gait`` and ``query``): the stand pose of
``StandReference`` with every hip abduction joint swung by ``amplitude * sin(2 pi f t)``, which
rocks the torso left and right over planted feet. It is independent of the robot's state, as
the paper's references are. The controller runs it at 1 kHz with the variable-impedance law and
the nominal policy (eq. 3's zero action) at 50 Hz, 20 ms latency, for 1 s on a ``Simulation``.

    python examples/custom_reference.py
"""

from __future__ import annotations

import json

import numpy as np

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.interfaces import ReferenceGenerator
from hiercontrol.joint_laws import VariableImpedance
from hiercontrol.policies import NominalPolicy
from hiercontrol.references import StandReference, TrotConfig
from hiercontrol.robots import load_robot
from hiercontrol.sim import Simulation
from hiercontrol.types import Command, Reference

HIPS = np.arange(0, 12, 3)  # FR, FL, RR, RL x (hip, thigh, calf): the abduction joints


class StandingSway(ReferenceGenerator):
    """The stand pose plus a sinusoidal sway of the hip abduction joints (all in phase)."""

    def __init__(self, robot, config: TrotConfig, amplitude: float = 0.12, freq_hz: float = 1.5):
        self.stand = StandReference(robot, config)  # pose and gravity feed-forward
        self.config, self.amplitude, self.omega = config, amplitude, 2 * np.pi * freq_hz

    @property
    def gait(self) -> tuple[float, float, float]:
        return self.config.gait  # (T, mu, h_torso_ref): what the policy observes

    def query(self, t: np.ndarray, command: Command) -> Reference:
        ref = self.stand.query(t, command)  # (N, 12) pose, all legs in stance
        q, qd = ref.q.copy(), ref.qd.copy()
        q[:, HIPS] += self.amplitude * np.sin(self.omega * t)[:, None]
        qd[:, HIPS] += self.amplitude * self.omega * np.cos(self.omega * t)[:, None]
        return Reference(q=q, qd=qd, stance=ref.stance, phase=ref.phase, tau_ff=ref.tau_ff)


def main() -> dict:
    robot = load_robot("a1")
    reference = StandingSway(robot, TrotConfig())
    law = VariableImpedance(robot.torque_limits)
    rates = Rates(latency_s=0.02)  # physics 1000 Hz, law 1000 Hz, policy 50 Hz
    ctrl = MultiRateController(GroundTruthEstimator(), reference, law, NominalPolicy(72), rates)

    sim = Simulation(robot)
    cmd = Command.forward(0.0)
    h0 = reference.gait[2]
    meas = sim.reset(reference.query(np.zeros(1), cmd).q[0], np.array([0.0, 0.0, h0]))
    ctrl.reset(meas)
    y, z, hip_err = [], [], []
    for _ in range(round(1.0 * rates.physics_hz)):  # 1 s
        sim.step(ctrl.step(meas, cmd))
        meas = sim.measure()
        y.append(sim.data.qpos[1])
        z.append(sim.data.qpos[2])
        hip_err.append(ctrl.ref.q[0, HIPS] - meas.q[0, HIPS])
    y, z, hip_err = np.array(y), np.array(z), np.array(hip_err)
    out = {
        "sim_time": round(sim.time, 3),
        "policy_calls": ctrl.step_count // rates.policy_decimation,
        "base_y_range": round(float(y.max() - y.min()), 4),  # m, the sway
        "min_torso_height": round(float(z.min()), 4),
        "hip_rms_error": round(float(np.sqrt(np.mean(hip_err**2))), 4),  # rad
        "fell": bool(sim.fell()),
    }
    print(f"swayed {out['sim_time']} s ({out['policy_calls']} policy steps): base y range "
          f"{out['base_y_range']} m, min torso height {out['min_torso_height']} m, "
          f"hip tracking rms {out['hip_rms_error']} rad, fell: {out['fell']}")  # fmt: skip
    return out


if __name__ == "__main__":
    print("summary", json.dumps(main()))
