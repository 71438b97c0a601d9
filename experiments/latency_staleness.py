"""How much a 20 ms stale action costs each law: the torque change of each new policy action.

With 20 ms latency the joints run the previous action's law for a whole policy period. At each
policy step this measures, at the robot's state and reference of that instant, the torque the
new action's law commands minus the previous action's (``law.torque`` of both, clamped): the
torque error a one-period-stale action makes. Fig. 11's seeds and course, through the 1 kHz
deployment controller (``run_course``), ground truth.

    .venv/bin/python experiments/latency_staleness.py [--episodes 4] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess

import numpy as np
from _common import LABELS, ROOT

from hiercontrol.deploy import load_deployment
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.course_run import run_course
from hiercontrol.evaluation.grid import EVAL_SEED0, uneven_course
from hiercontrol.versions import versions

#: the first ablation's iteration-523 checkpoints (525 for VI 0 ms), from git: the arms in
#: trained/ have been continued to 750 since (docs/results.md)
CHECKPOINTS = {"a1_vi_lat20": "7fd3ee8", "a1_pd_lat20": "44b439c", "a1_vi_lat0": "44b439c",
               "a1_pd_lat0": "44b439c"}  # fmt: skip
CELLS = ((2.8, 0.06), (2.2, 0.08))  # hard cells where every policy succeeds at times


class Staleness:
    """A monitor: per policy step, the RMS over joints of tau(new action) - tau(previous)."""

    def __init__(self):
        self.rows: list[tuple[float, float, float]] = []

    def reset(self, sim, ctrl) -> None:
        self.prev = None

    def step(self, sim, ctrl) -> bool:
        a = ctrl.last_action
        if a is None or a is self.prev:
            return False
        if self.prev is not None:
            law, s, r = ctrl.law, ctrl.state, ctrl.ref
            new, old = law.decode(a), law.decode(self.prev)
            d = law.torque(s.q, s.qd, r, new) - law.torque(s.q, s.qd, r, old)
            dff = np.abs(new.tau_ff - old.tau_ff).mean()
            dkp = np.abs(np.log(new.kp / old.kp)).mean()  # relative stiffness change
            self.rows.append((float(np.sqrt(np.mean(d**2))), float(dff), float(dkp)))
        self.prev = a
        return False

    def summary(self) -> dict:
        return {}


def checkpoint(name: str) -> str:
    path = ROOT / "runs" / f"{name}_ablation523.pt"
    path.parent.mkdir(exist_ok=True)
    where = f"{CHECKPOINTS[name]}:trained/{name}/checkpoint.pt"
    path.write_bytes(subprocess.run(["git", "show", where], cwd=ROOT, check=True,
                                    capture_output=True).stdout)  # fmt: skip
    return str(path)


def measure(name: str, episodes: int) -> dict:
    dep = load_deployment(checkpoint(name))
    out = {"policy": name, "label": LABELS[name], "cells": []}
    for v, h in CELLS:
        mon, falls = Staleness(), 0
        for e in range(episodes):
            seed = EVAL_SEED0 + e
            run = run_course(dep.robot, GroundTruthEstimator(), dep.reference("trot", v), dep.law,
                             dep.policy, v, uneven_course(h, 10.0, seed), seed=seed,
                             rates=dep.rates, monitors=[mon])  # fmt: skip
            falls += bool(run.result.fell)
        d = np.array(mon.rows)
        out["cells"].append({
            "cmd_vel": v, "height": h, "episodes": episodes, "falls": falls,
            "policy_steps": len(d),
            "dtau_rms_nm": {"mean": round(float(d[:, 0].mean()), 3),
                            "p90": round(float(np.percentile(d[:, 0], 90)), 3)},
            "dtau_ff_nm": round(float(d[:, 1].mean()), 3),
            "dlog_kp": round(float(d[:, 2].mean()), 4),
        })  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    result = {"policies": [measure(n, args.episodes) for n in CHECKPOINTS], "versions": versions()}
    text = json.dumps(result, indent=1)
    if args.out:
        (ROOT / args.out).write_text(text + "\n")
    print("| policy | cell | falls | RMS torque change per action (Nm) mean / p90 | mean |Δτ_ff| "
          "(Nm) | mean |Δ ln kp| |\n| --- | --- | --- | --- | --- | --- |")  # fmt: skip
    for p in result["policies"]:
        for c in p["cells"]:
            print(f"| {p['label']} | {c['cmd_vel']} m/s, {100 * c['height']:.0f} cm | "
                  f"{c['falls']}/{c['episodes']} | {c['dtau_rms_nm']['mean']} / "
                  f"{c['dtau_rms_nm']['p90']} | {c['dtau_ff_nm']} | {c['dlog_kp']} |")  # fmt: skip


if __name__ == "__main__":
    main()
