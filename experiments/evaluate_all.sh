#!/bin/bash
set -x
# Every evaluation number of docs/results.md, into docs/results/ and docs/img/; each JSON
# carries the versions and commit it was made with. About an hour on 2 idle cores:
#   bash experiments/evaluate_all.sh
cd "$(dirname "$0")/.."
mkdir -p runs docs/results
PY=.venv/bin/python
HC=.venv/bin/hiercontrol
# the shipped default policy's folder (hiercontrol/assets/a1_vi_lat20 links to it)
DEF=$(realpath --relative-to=. hiercontrol/assets/a1_vi_lat20)
$HC bench control --json > docs/results/bench_gt.json 2>/dev/null
$HC bench control --estimator ekf --json > docs/results/bench_ekf.json 2>/dev/null
$HC --version > docs/results/versions.txt
$HC run --json --plot docs/img/fig7_course_default.png > docs/results/course_default.json 2>/dev/null
for v in 1.0 2.0 2.2 3.0; do $HC run --course flat --cmd-vel $v --duration 10 --seed 7 --json --no-plot; done > docs/results/flat_default.jsonl 2>/dev/null
REF=../shared/reference-runs/recipe-2026-12-15; CMP=$([ -d $REF ] && echo "--compare $REF")
$HC plot-training trained/a1_vi_lat20_s0 --x sim_days $CMP --out docs/img/learning_curve_a1_vi_lat20.png --json > docs/results/learning_curve.json 2>/dev/null
$HC plot-training trained/a1_vi_lat20_s0 --x wall_hours --out docs/img/learning_curve_a1_vi_lat20_wall.png --json >> docs/results/learning_curve.json 2>/dev/null
$HC plot-training $DEF --x sim_days $CMP --out docs/img/learning_curve_default.png --json > docs/results/learning_curve_default.json 2>/dev/null
$HC bench env --num-envs 1024 --windows 5 --terrain flat --json > docs/results/bench_env_flat.json 2>/dev/null
$HC bench env --num-envs 1024 --windows 5 --terrain mixed --height 0.05 --json > docs/results/bench_env_mixed.json 2>/dev/null
$PY experiments/prune_replay.py > docs/results/prune_replay.json 2>/dev/null
$HC run --estimator ekf --json --no-plot > docs/results/course_default_ekf.json 2>/dev/null
$HC run --cmd-vel 1.0 --json --no-plot > docs/results/course_default_v1.json 2>/dev/null
$HC eval grid --policy $DEF/checkpoint.pt --velocities 2.2 --heights 0.06 --episodes 50 --workers 2 --json > docs/results/cell50_default.json 2>/dev/null
# Fig. 11 and 12 of the four presets at 20 episodes per cell: the ablation at the shipped budget
# (750 iterations) writes the JSONs and the CSVs, which the figure scripts read back and plot
BUDGET=750 bash experiments/ablation_equal_budget.sh all 2>runs/ablation_750.err
$PY experiments/ablation_tables.py docs/results/ablation_750 > docs/results/ablation_750/tables.md
$PY experiments/ablation_tables.py docs/results/ablation_750 docs/results/ablation_750_seed1 > docs/results/ablation_750_seed1/pooled_tables.md
# the same policies at the other latency (rm the folder first to re-run what it holds)
$PY experiments/latency_cross.py run > /dev/null
$PY experiments/latency_cross.py table > docs/results/ablation_750/latency_cross/table.md
$PY experiments/fig12_velocity_tracking.py --episodes 20 --reuse > docs/results/fig12.md 2>runs/fig12.err
$PY experiments/fig11_success_grid.py --episodes 20 --reuse > docs/results/fig11.md 2>runs/fig11.err
$PY experiments/course_results.py --cmd-vels 2.2,1.0 > docs/results/course.md 2>runs/course.err
$PY experiments/fig5_and_fig2.py > docs/results/fig5.md 2>runs/fig5.err
for c in trained/a1_vi_lat20_s0 trained/a1_vi_lat0_s0 trained/a1_pd_lat20_s0 trained/a1_pd_lat0_s0 trained/a1_*_s1; do echo "$(basename $c) $($PY experiments/training_summary.py $c/metrics.csv)"; done > docs/results/training_summaries.txt
$PY experiments/estimator_accuracy.py > docs/results/estimator_accuracy.txt 2>/dev/null
bash experiments/course_seeds.sh > docs/results/course_seeds.jsonl 2>/dev/null
bash experiments/course_perturbed.sh > docs/results/course_perturbed.jsonl 2>/dev/null
$PY experiments/course_rate.py run > /dev/null
$PY experiments/course_rate.py run --starts 10-29 a1_vi_lat20 > /dev/null
$PY experiments/course_rate.py probe > /dev/null
$PY experiments/course_rate.py table > docs/results/course_rate/table.md
$PY experiments/core_results.py > docs/results/core.md 2>runs/core.err
echo DONE
