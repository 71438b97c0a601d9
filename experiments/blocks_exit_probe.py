"""What the floating blocks leave in the base's motion: the base state over the 0.5 m before
the slippery patch, after the blocks (``experiments/courses/blocks_slippery.yaml``) against
the same stretch of flat run-up without them (``slippery.yaml``), per policy.

    .venv/bin/python experiments/blocks_exit_probe.py [STARTS] POLICY... > OUT.jsonl
        # STARTS default 100-119; POLICY: default or trained/actuator_ab/ARM/checkpoint.pt

Prints, per policy and course, the median over the starts of each quantity's largest
magnitude in that stretch (body roll and pitch rates, yaw rate, world sideways and vertical
velocity, roll and pitch) and the starts that fall on the patch (stderr), and a JSON line
each with the versions, commit and policy hash (stdout).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from hiercontrol.deploy.compose import policy_sha256
from hiercontrol.evaluation import supervision as sup_mod
from hiercontrol.evaluation.course_eval import where
from hiercontrol.evaluation.run_setup import RunSetup, run
from hiercontrol.robots.conventions import quat_to_matrix
from hiercontrol.versions import versions

COURSES = {  # the stretch [x0, x1) before the patch
    "blocks_slippery": (7.0, 7.5),
    "slippery": (3.5, 4.0),
}
NAMES = ("roll_rate", "pitch_rate", "yaw_rate", "vy", "vz", "roll", "pitch")


class Stretch:
    """The largest |value| of each of NAMES while the base is in [x0, x1)."""

    def __init__(self, x0: float, x1: float):
        self.x0, self.x1 = x0, x1

    def reset(self, sim, ctrl) -> None:
        self.peak = np.zeros(len(NAMES))

    def step(self, sim, ctrl) -> bool:
        d = sim.data
        if self.x0 <= d.qpos[0] < self.x1:
            r = quat_to_matrix(d.qpos[None, 3:7])[0]
            roll, pitch = np.arctan2(r[2, 1], r[2, 2]), -np.arcsin(np.clip(r[2, 0], -1, 1))
            v = np.abs([*d.qvel[3:6], d.qvel[1], d.qvel[2], roll, pitch])
            self.peak = np.maximum(self.peak, v)
        return False

    def summary(self) -> dict:
        return {"stretch_peak": dict(zip(NAMES, self.peak.tolist(), strict=True))}


def main(starts: list[int], policies: list[str]) -> None:
    original = sup_mod.supervision
    for policy in policies:
        for course, (x0, x1) in COURSES.items():
            probe = Stretch(x0, x1)

            def with_probe(name, robot, config=None, probe=probe):
                sup, watch = original(name, robot, config)
                return sup, [*watch, probe]

            sup_mod.supervision = with_probe
            peaks, fell = [], 0
            for s in starts:
                setup = RunSetup(policy=policy, course_config=f"experiments/courses/{course}.yaml",
                                 seed=s)  # fmt: skip
                out = run(setup).summary
                peaks.append(list(out["stretch_peak"].values()))
                fell += bool(out.get("fell")) and where(out) == "slippery"
            med = np.median(np.array(peaks), axis=0)
            cells = ", ".join(f"{n} {v:.2f}" for n, v in zip(NAMES, med, strict=True))
            print(f"{policy} | {course} | {cells} | slippery falls {fell}/{len(starts)}",
                  file=sys.stderr)  # fmt: skip
            rec = {"policy": policy, "policy_sha256": policy_sha256(policy), "course": course,
                   "stretch": [x0, x1], "starts": f"{starts[0]}-{starts[-1]}",
                   "median_peak": dict(zip(NAMES, med.round(4).tolist(), strict=True)),
                   "slippery_falls": fell, "n": len(starts), "versions": versions()}  # fmt: skip
            print(json.dumps(rec), flush=True)
    sup_mod.supervision = original


if __name__ == "__main__":
    args = sys.argv[1:]
    if args and args[0][0].isdigit():
        a, b = (int(x) for x in args.pop(0).split("-"))
        starts = list(range(a, b + 1))
    else:
        starts = list(range(100, 120))
    main(starts, args or ["default"])
