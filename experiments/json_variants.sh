#!/bin/bash
# `hiercontrol run --json` variants whose numbers a refactor must leave as they are: the course
# (ground truth and EKF), flat ground, the nominal policy, a fixed-PD checkpoint and an ONNX
# file. Run before and after a change, then compare the numbers (times and versions aside):
#   bash experiments/json_variants.sh OUT_BEFORE; ...; bash experiments/json_variants.sh OUT_AFTER
#   .venv/bin/python experiments/json_compare.py OUT_BEFORE OUT_AFTER
set -euo pipefail
cd "$(dirname "$0")/.."
HC=${HC:-.venv/bin/hiercontrol}
out=${1:?output folder}
mkdir -p "$out"
$HC run --json --no-plot > "$out/course.json"
$HC run --json --no-plot --estimator ekf --duration 6 > "$out/ekf.json"
$HC run --json --course flat --cmd-vel 1.0 --duration 4 > "$out/flat.json"
$HC run --json --course flat --policy nominal --law variable-impedance --duration 2 > "$out/nominal.json"
$HC run --json --course flat --cmd-vel 1.0 --duration 3 --policy trained/a1_pd_lat20_s0/checkpoint.pt > "$out/pd.json"
$HC run --json --course flat --cmd-vel 1.0 --duration 3 --policy trained/a1_vi_lat20_s1/policy.onnx > "$out/onnx.json"
