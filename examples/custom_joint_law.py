"""A new joint law, end to end: define it, register it, train it, run it through the controller.

The law saturates smoothly instead of clipping: tau = tau_max tanh((kp e + kd ė) / tau_max) +
tau_ff, with kp, kd and tau_ff from eq. 3's 72-D action (it subclasses the variable-impedance
law, so decoding, action groups and the actor's initial gains come for free). It is registered
in ``joint_laws.LAWS`` here, at run time, not in the library: a new law is one class plus one
registry line. Training takes it by name (``env.law``); the checkpoint then runs on a short flat
course through the same ``MultiRateController`` deployment uses, under the ``Rates`` the
training config built. Not affine in (q, q̇): training steps it per physics substep in numpy
(slower than the in-MuJoCo path of affine laws).

    python examples/custom_joint_law.py [--run-dir DIR]     # ~1 min on 2 cores
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from hiercontrol.deploy import load_mlp_policy
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.course_run import run_course
from hiercontrol.joint_laws import LAWS, VariableImpedance, select
from hiercontrol.references import TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.terrains.course import CourseConfig, Segment
from hiercontrol.training.config import TrainConfig
from hiercontrol.training.train import train


class SaturatingPD(VariableImpedance):
    """tau = tau_max tanh((kp (q_ref - q) + kd (q̇_ref - q̇)) / tau_max) + tau_ff (eq. 3 params)."""

    def torque(self, q, qd, ref, params):
        kp, kd, tau_ff, dq = select(params, ref.stance)  # the stance or swing set, per leg
        raw = kp * (ref.q + dq - q) + kd * (ref.qd - qd)
        if ref.tau_ff is not None:  # the reference's model feed-forward (gravity share)
            tau_ff = tau_ff + ref.tau_ff
        tau_max = self.torque_limits
        return self.clamp(tau_max * np.tanh(raw / tau_max) + tau_ff)

    def affine(self, ref, params):
        return None  # not affine in (q, q̇): the generic per-substep path


def main(run_dir: Path) -> dict:
    LAWS["saturating-pd"] = SaturatingPD  # the one registry line

    # 1. train it for 2 iterations: 8 envs x 4 steps, flat ground, a small network
    cfg = TrainConfig.model_validate(
        {
            "name": "saturating_pd_demo",
            "env": {"law": "saturating-pd", "num_envs": 8, "nthread": 1, "latency_ms": 20,
                    "terrain": {"kinds": ["flat"]}},
            "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1,
                       "hidden_dims": [64, 64], "torch_threads": 1},
            "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1},
        }
    )  # fmt: skip
    row = train(cfg, run_dir, progress=False)
    ckpt = run_dir / "checkpoint.pt"
    iterations = int(row["iteration"]) + 1  # rsl-rl counts from 0
    print(f"trained {cfg.env.law}: {iterations} iterations, {ckpt}")

    # 2. deploy the checkpoint: the same law, reference config and Rates as in training
    robot = load_robot(cfg.env.robot)
    law = LAWS[cfg.env.law](robot.torque_limits)
    policy = load_mlp_policy(ckpt, law.action_dim, hidden_dims=cfg.runner.hidden_dims)
    reference = TrotReference(robot, cfg.env.reference)
    rates = cfg.env.rates  # physics 1000 Hz, law 1000 Hz, policy 50 Hz, 20 ms latency
    course = CourseConfig(segments=(Segment(kind="flat", length=2.0),), start=0.5, finish=0.5)
    run = run_course(robot, GroundTruthEstimator(), reference, law, policy, cmd_vel=0.5,
                     cfg=course, duration=2.0, rates=rates)  # fmt: skip
    res = run.result
    print(f"rates: {rates.policy_decimation} physics steps per policy step, "
          f"latency {rates.latency_steps} steps")  # fmt: skip
    print(f"flat course: {res.sim_time:.2f} s, {res.distance:.3f} m, "
          f"min torso height {res.min_torso_height:.3f} m, fell: {res.fell}")  # fmt: skip
    return {
        "law": cfg.env.law,
        "iterations": iterations,
        "checkpoint": str(ckpt),
        "policy_decimation": rates.policy_decimation,
        "latency_steps": rates.latency_steps,
        "sim_time": round(res.sim_time, 3),
        "distance": round(res.distance, 4),
        "min_torso_height": round(res.min_torso_height, 4),
        "fell": res.fell,
        "diverged": res.diverged,
    }


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", type=Path, help="where the run goes (default: a temporary dir)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = main(args.run_dir or Path(tmp) / "run")
    print("summary", json.dumps(out))
