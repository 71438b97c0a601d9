"""Accuracy of the EKF in the loop: a 1 m/s trot (fixed PD, kp 100, kd 3), default sensor noise.

Prints the body-frame velocity and base-height RMSE (EstimatorErrorMonitor) for each variant of
the filter; the controller runs on the estimate. Run from the repository root:

    .venv/bin/python experiments/estimator_accuracy.py [--duration 10] [--seeds 0 1 2] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from hiercontrol.estimators import EKFConfig, EKFEstimator
from hiercontrol.estimators.metrics import EstimatorErrorMonitor
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.joint_laws import make_law
from hiercontrol.policies import NominalPolicy
from hiercontrol.references import TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig

#: name -> EKFEstimator keyword arguments
VARIANTS = {
    "default (complementary, force contacts)": {},
    "gyro orientation": {"orientation": "gyro"},
    "reference contacts": {"contacts": "reference"},
    "update every tick": {"config": EKFConfig(update_every=1)},
}


def evaluate(name: str, kwargs: dict, duration: float, seeds: list[int]) -> dict:
    """Mean (over seeds) of the monitor's RMSEs for one EKF variant."""
    robot = load_robot("a1")
    law = make_law("fixed-pd", robot.torque_limits, kp=100, kd=3)
    rows = []
    for seed in seeds:
        res = run_episode(
            robot,
            EKFEstimator(robot, **kwargs),
            TrotReference(robot),
            law,
            NominalPolicy(law.action_dim),
            cmd_vel=1.0,
            duration=duration,
            seed=seed,
            sensors=SensorModel(SensorNoiseConfig.default()),
            monitors=[EstimatorErrorMonitor(detail=True)],
        )
        rows.append(
            {**res.extra, "fell": res.fell, "mean_forward_velocity": res.mean_forward_velocity}
        )
    keys = [k for k in rows[0] if k.startswith("estimator_")]
    out = {"variant": name, "seeds": seeds, "duration_s": duration}
    out.update({k: round(float(np.mean([r[k] for r in rows])), 4) for k in keys})
    out["per_seed_velocity_rmse"] = [round(r["estimator_velocity_rmse"], 4) for r in rows]
    out["fell"] = any(r["fell"] for r in rows)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of simulated time")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--json", action="store_true", help="one JSON object per variant")
    args = ap.parse_args()
    for name in args.variants:
        res = evaluate(name, VARIANTS[name], args.duration, args.seeds)
        if args.json:
            print(json.dumps(res))
        else:
            print(
                f"{name:42s} velocity RMSE {res['estimator_velocity_rmse']:.3f} m/s  "
                f"height RMSE {res['estimator_height_rmse']:.3f} m  "
                f"tilt RMSE {np.degrees(res['estimator_tilt_rmse']):.2f} deg  "
                f"(per seed {res['per_seed_velocity_rmse']})"
            )


if __name__ == "__main__":
    main()
