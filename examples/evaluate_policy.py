"""Evaluate a policy from Python: the course floor as a rate, and one cell of Fig. 11's grid.

`hiercontrol.evaluate(policy, "course", starts=...)` runs the course of Sec. 3.2 from each
start and returns the rate that meets the floor (>= 1.8 m/s, no fall, every segment, on the
course) with its Wilson interval and where the misses happened; `"grid"` runs random uneven
ground at each (command, height) cell, as `hiercontrol eval grid`.

    python examples/evaluate_policy.py [--policy default] [--starts 0-1] [--episodes 2]
"""

import argparse
import json

import hiercontrol as hc
from hiercontrol.evaluation.course_eval import report

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--policy", default="default")
p.add_argument("--starts", default="0-1", help="course starts (run --seed), e.g. 100-149")
p.add_argument("--episodes", type=int, default=2, help="grid episodes per cell")
args = p.parse_args()

rate = hc.evaluate(args.policy, "course", starts=args.starts)
print(report(rate))
grid = hc.evaluate(args.policy, "grid", velocities=[2.2], heights=[0.06], episodes=args.episodes,
                   length=4.0)  # fmt: skip
cell = grid["cells"][0]
print(f"6 cm uneven ground at 2.2 m/s: success {cell['success_rate']:.0%} of {cell['episodes']}")
print("summary " + json.dumps({"course_rate": rate["rate"], "course_n": rate["n"],
                               "grid_success": cell["success_rate"]}))  # fmt: skip
