#!/bin/bash
# The headline as a rate: `hiercontrol run --json` (the course at 2.2 m/s, the default policy)
# with --seed 0..9 (each seed a different initial joint perturbation and draw of the random
# ground; 0 is `make run`), under numpy's OpenBLAS kernels for this CPU and then its AVX2 ones:
#   bash experiments/course_perturbed.sh > docs/results/course_perturbed.jsonl
# One JSON line per run; `versions.cpu` says which kernels (OPENBLAS_CORETYPE) it ran with.
cd "$(dirname "$0")/.."
for kernels in "" Haswell; do
  for s in 0 1 2 3 4 5 6 7 8 9; do
    OPENBLAS_CORETYPE=$kernels .venv/bin/hiercontrol run --json --no-plot --seed $s
  done
done
