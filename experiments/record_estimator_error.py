"""Record the EKF's error in the policy's observation on course runs, for training to replay.

    .venv/bin/python experiments/record_estimator_error.py SEEDS OUT [--policy CKPT]

SEEDS is a range (``300-319``): one course run each at 2.2 m/s with the EKF and the default
sensor noise through the 1 kHz controller (as ``hiercontrol run --estimator ekf --seed N``).
OUT.npz gets one array ``trace_K`` per run, (policy ticks, 9): base velocity, angular
velocity and gravity of the estimate minus the truth (hiercontrol.estimators.metrics
.ObservationErrorTrace); OUT.json the runs' seeds, lengths, falls, each column's RMS, the
policy's hash and the versions. ``env.error_replay.path=OUT.npz`` replays them in training.
A run that fell keeps its trace up to 0.5 s before the fall: what the estimate does while the
robot is on the ground is no error a running policy should learn to carry.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hiercontrol.deploy import load_deployment
from hiercontrol.deploy.compose import policy_sha256
from hiercontrol.estimators import make_estimator
from hiercontrol.estimators.metrics import ObservationErrorTrace
from hiercontrol.evaluation.course_eval import parse_starts
from hiercontrol.evaluation.course_run import run_course
from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig
from hiercontrol.versions import versions

FALL_TRIM = 25  # policy ticks (0.5 s) cut before a fall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("seeds", type=parse_starts)
    ap.add_argument("out", type=Path, help="path without suffix: OUT.npz and OUT.json")
    ap.add_argument("--policy", default="default")
    args = ap.parse_args()
    dep = load_deployment(args.policy)
    traces, runs = {}, []
    for k, seed in enumerate(args.seeds):
        trace = ObservationErrorTrace()
        ekf = make_estimator("ekf", dep.robot)
        sensors = SensorModel(SensorNoiseConfig.default())
        run = run_course(dep.robot, ekf, dep.reference("auto", 2.2), dep.law, dep.policy, 2.2,
                         seed=seed, rates=dep.rates, sensors=sensors, monitors=[trace])  # fmt: skip
        kept = trace.trace[:-FALL_TRIM] if run.result.fell else trace.trace
        traces[f"trace_{k}"] = kept
        rms = np.sqrt((kept.astype(np.float64) ** 2).mean(0)).round(4).tolist()
        runs.append({"seed": seed, "ticks": len(kept), "fell": bool(run.result.fell),
                     "sim_time": round(run.result.sim_time, 3), "rms": rms})  # fmt: skip
        print(json.dumps(runs[-1]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out.with_suffix(".npz"), **traces)
    every = np.concatenate(list(traces.values())).astype(np.float64)
    meta = {
        "what": "EKF error in the actor observation at each policy tick, estimate - truth",
        "columns": ["v_x", "v_y", "v_z", "w_x", "w_y", "w_z", "g_x", "g_y", "g_z"],
        "command": "experiments/record_estimator_error.py", "cmd_vel": 2.2,
        "policy": args.policy, "policy_sha256": policy_sha256(args.policy),
        "rms_all": np.sqrt((every**2).mean(0)).round(4).tolist(),
        "runs": runs, "versions": versions(),
    }  # fmt: skip
    args.out.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    main()
