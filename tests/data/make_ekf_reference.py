"""Writes tests/data/ekf_reference.npz: a recorded EKF run that later versions of the filter are
held to (tests/test_ekf_reference.py).

The inputs are stored with the outputs, so the check replays them open loop and does not depend
on the simulator: three 400-tick trots (default sensor noise, seeds 0-2) as one batch of three,
with sensor faults on env 1 and no contact for 300 ticks on env 2. Two configurations (the
default; reference contacts, gyro-only orientation, a 3-tick window and a covariance limit low
enough to trigger resets) each run as the batch of three and as three batches of one, since a
batch of one takes its own code paths.

    PYTHONPATH=. .venv/bin/python tests/data/make_ekf_reference.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiercontrol.controller import MultiRateController
from hiercontrol.estimators import EKFConfig, EKFEstimator, GroundTruthEstimator
from hiercontrol.joint_laws import make_law
from hiercontrol.policies import NominalPolicy
from hiercontrol.references import TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.sim import Simulation
from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig
from hiercontrol.types import Command, Measurement, Reference

PATH = Path(__file__).with_name("ekf_reference.npz")
TICKS = 400
SENSORS = ("imu_quat", "gyro", "accel", "q", "qd", "foot_force")
OUTPUTS = ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel", "gravity", "contacts")
#: name -> EKFEstimator keyword arguments
CONFIGS = {
    "default": {},
    "ref_gyro": {
        "contacts": "reference",
        "orientation": "gyro",
        "config": EKFConfig(update_every=3, covariance_limit=20.0),
    },
}
COV_EVERY = 50  # full covariance snapshots (the diagonal is kept every tick)


def record_inputs(robot, seed: int) -> dict[str, np.ndarray]:
    """Sensor readings and reference stance flags of a 1 m/s trot, ground truth in the loop."""
    ref_gen = TrotReference(robot)
    law = make_law("fixed-pd", robot.torque_limits, kp=100, kd=3)
    sim, cmd = Simulation(robot), Command.forward(1.0)
    sens = SensorModel(SensorNoiseConfig.default())
    sens.reset(seed)
    q0 = ref_gen.query(np.zeros(1), cmd).q[0]
    meas = sens(sim.reset(q0 + np.random.default_rng(seed).uniform(-0.02, 0.02, 12), [0, 0, 0.3]))
    qpos0 = meas.qpos.copy()
    ctrl = MultiRateController(GroundTruthEstimator(), ref_gen, law, NominalPolicy(12))
    ctrl.reset(meas)
    rec: dict[str, list] = {k: [] for k in SENSORS + ("stance",)}
    for _ in range(TICKS):
        for k in SENSORS:
            rec[k].append(getattr(meas, k)[0])
        # no reference before the first control step: stance all True stands for "none"
        rec["stance"].append(ctrl.ref.stance[0] if ctrl.ref is not None else np.ones(4, bool))
        sim.step(ctrl.step(meas, cmd))
        meas = sens(sim.measure())
    out = {k: np.array(v) for k, v in rec.items()}
    out["qpos0"] = qpos0[0]
    return out


def inject_faults(inputs: dict[str, np.ndarray]) -> None:
    """(T, N, ...) arrays, in place: env 1 broken sensors, env 2 no contact for 300 ticks."""
    nan, inf = float("nan"), float("inf")
    for start, stop, key, cols, value in (
        (100, 110, "gyro", [0, 1], nan),
        (150, 155, "q", [4], nan),
        (170, 175, "qd", [7], inf),
        (200, 205, "accel", [0], 500.0),
        (230, 233, "foot_force", [2], nan),
        (260, 263, "q", [0], 3.0),
    ):
        inputs[key][start:stop, 1, cols] = value
    inputs["foot_force"][60:360, 2] = 0.0
    inputs["stance"][60:360, 2] = False


def replay(robot, inputs: dict[str, np.ndarray], envs: list[int], **kwargs) -> dict:
    """Run an EKF on ``envs`` of the recorded batch; per-tick outputs (T, len(envs), ...)."""
    est = EKFEstimator(robot, **kwargs)
    ticks = inputs["gyro"].shape[0]
    rec: dict[str, list] = {k: [] for k in OUTPUTS + ("state", "cov_diag", "flags", "bias")}
    rec["cov"] = []
    for t in range(ticks):
        meas = Measurement.trusted(
            **{k: inputs[k][t, envs] for k in SENSORS},
            qpos=inputs["qpos0"][envs] if t == 0 else None,
        )
        if t == 0:
            est.reset(meas)
            ref = None
        else:
            stance = inputs["stance"][t, envs]
            ref = Reference.trusted(stance=stance)
        state = est.update(meas, ref)
        for k in OUTPUTS:
            rec[k].append(np.array(getattr(state, k)))
        rec["state"].append(est.state_vector)
        cov = est.covariance
        rec["cov_diag"].append(np.diagonal(cov, axis1=1, axis2=2).copy())
        if t % COV_EVERY == COV_EVERY - 1:
            rec["cov"].append(cov)
        rec["flags"].append(est.flags.copy())
        rec["bias"].append(est.gyro_bias)
    return {k: np.array(v) for k, v in rec.items()}


def main() -> None:
    robot = load_robot("a1")
    per_seed = [record_inputs(robot, seed) for seed in range(3)]
    inputs = {k: np.stack([s[k] for s in per_seed], axis=1) for k in SENSORS + ("stance",)}
    inputs["qpos0"] = np.stack([s["qpos0"] for s in per_seed])
    inject_faults(inputs)
    arrays = {f"in_{k}": v for k, v in inputs.items()}
    for name, kwargs in CONFIGS.items():
        runs = {"batch": replay(robot, inputs, [0, 1, 2], **kwargs)}
        singles = [replay(robot, inputs, [i], **kwargs) for i in range(3)]
        runs["single"] = {k: np.concatenate([s[k] for s in singles], axis=1) for k in singles[0]}
        for run, res in runs.items():
            arrays.update({f"{name}_{run}_{k}": v for k, v in res.items()})
    np.savez_compressed(PATH, **arrays)
    print(f"wrote {PATH} ({PATH.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
