#!/bin/bash
# The headline on other draws of the course's random ground: `hiercontrol run --json` (the course
# at 2.2 m/s, the default policy) with course.seed = 0..4 (0 is the shipped course).
#   bash experiments/course_seeds.sh > docs/results/course_seeds.jsonl
cd "$(dirname "$0")/.."
for s in 0 1 2 3 4; do .venv/bin/hiercontrol run --json --no-plot course.seed=$s; done
