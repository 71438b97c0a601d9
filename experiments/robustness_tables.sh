#!/usr/bin/env bash
# Every number in docs/robustness.md: pushes, actuator/sensor faults, model error, for the
# shipped default policy on flat ground (the grid's course with height 0: a 1.5 m run-up,
# --length m of ground, the finish 0.5 m after it; seeds 10000 + episode).
#
#   experiments/robustness_tables.sh [divergence|pushes|faults|model|tables|all]   (default: all)
#
# JSON results go to $OUT (default runs/robustness/); `tables` prints the markdown tables of
# docs/robustness.md from them.
set -euo pipefail
cd "${ROOT:-$(dirname "$0")/..}"  # ROOT: the repository (when run from a copy)
HC=${HC:-.venv/bin/hiercontrol}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/robustness}
EPISODES=${EPISODES:-20}
POLICY=${POLICY:-default}
mkdir -p "$OUT"
what=${1:-all}
source experiments/_robustness_rows.sh
grid() {  # grid NAME EPISODES ARGS...: flat episodes at the given command(s)
  local name=$1 n=$2; shift 2
  if [[ ${RESUME:-0} == 1 && -s $OUT/$name.json ]]; then return; fi  # RESUME=1: skip done ones
  echo "$HC eval grid --policy $POLICY --heights 0 --length 1.0 --episodes $n $* --json" >&2
  $HC eval grid --policy "$POLICY" --heights 0 --length 1.0 --episodes "$n" "$@" \
    --json > "$OUT/$name.json"
}

if [[ $what == divergence || $what == all ]]; then
  # the reported cell with today's code (seed 10011 and the cell), then seed 10011 with the code
  # before 34c766d (from git, read-only) to show what made its 383837.8 m/s
  grid cell50 50 --velocities 2.2 --heights 0.06 --length 10.0 --episodes-json  # (last wins)
  $PY - "$OUT/cell50.json" <<'PYEOF'
import json, sys
res = json.load(open(sys.argv[1]))
print("today's cell:", res["cells"][0])
print("today's seed 10011:", [e for e in res["episode_results"] if e["seed"] == 10011][0])
PYEOF
  old=$(mktemp -d)
  git archive 34c766d^ | tar -x -C "$old"
  py=$PY; [[ $py == /* ]] || py=$PWD/$PY
  # from inside the old tree: python puts the working directory before PYTHONPATH
  (cd "$old" && PYTHONPATH=$old $py - <<'PYEOF'
import numpy as np
import hiercontrol
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.course_run import run_course
from hiercontrol.evaluation.grid import GridSpec, _course, _deployment
assert "/tmp" in hiercontrol.__file__, hiercontrol.__file__  # the old code
dep, seed = _deployment(GridSpec()), 10011
class Watch:  # largest joint speed, MuJoCo warnings, the last state
    def reset(self, sim, ctrl): self.qd, self.warn = 0.0, 0
    def step(self, sim, ctrl):
        d = sim.data
        self.qd = max(self.qd, float(np.abs(d.qvel[sim.qvel_adr]).max()))
        self.warn = sum(w.number for w in d.warning)
        self.x, self.t = float(d.qpos[0]), float(d.time)
        return False
    def summary(self): return {}
w = Watch()
run = run_course(dep.robot, GroundTruthEstimator(), dep.reference("trot", 2.2), dep.law,
                 dep.policy, 2.2, _course(0.06, 10.0, seed), seed=seed, rates=dep.rates,
                 monitors=[w])
seg = run.result.extra["segments"][0]
print(f"old code, seed 10011: segment velocity {seg['mean_forward_velocity']} m/s, entered at "
      f"{seg['t_enter']} s, run ended at {w.t:.3f} s at x = {w.x:.6f} m, fell "
      f"{run.result.fell}; largest joint speed {w.qd:.1f} rad/s, MuJoCo warnings {w.warn}; "
      f"whole-run velocity {run.result.mean_forward_velocity:.3f} m/s")
PYEOF
  )
  rm -rf "$old"
fi

if [[ $what == pushes || $what == all ]]; then
  # a push of F newtons for 0.1 s at t = 2.0 s; survival judged 1 s after it ends
  grid push_0 "$EPISODES" --velocities 1.0,2.2 --push-force 0
  for f in "${PUSH_FORCES[@]}"; do
    for d in "${PUSH_DIRECTIONS[@]}"; do
      grid "push_${f}_${d}" "$EPISODES" --velocities 1.0,2.2 --push-force "$f" --push-direction "$d"
    done
  done
fi

if [[ $what == faults || $what == all ]]; then
  # one fault from t = 2.0 s at 1.0 m/s; survival judged 1 s after the onset
  for spec in "${FAULT_SPECS[@]}"; do
    spec=$(fault_at "$spec")
    grid "$(row_name fault "$spec")" "$EPISODES" --velocities 1.0 --fault "$spec"
  done
fi

if [[ $what == model || $what == all ]]; then
  # model error, one quantity at a time, at 1.0 m/s (docs/robustness.md: the ranges)
  grid model_nominal "$EPISODES" --velocities 1.0
  for p in "${MODEL_PERTURBS[@]}"; do
    grid "$(row_name model "$p")" "$EPISODES" --velocities 1.0 --perturb "$p"
  done
fi

if [[ $what == tables || $what == all ]]; then
  $PY - "$OUT" <<'PYEOF'
import glob, json, os, sys
out = sys.argv[1]
def load(name):
    with open(os.path.join(out, name + ".json")) as f:
        return json.load(f)["cells"]
def pct(x):
    return "-" if x is None else f"{100 * x:.0f} %"
def vel(c):
    return "-" if c["mean_velocity"] is None else f"{c['mean_velocity']:.2f} ± {c['std_velocity']:.2f}"
if os.path.exists(os.path.join(out, "push_0.json")):
    print("| push (0.1 s) | direction | cmd (m/s) | up at push | survived 1 s | no fall (episode) | diverged | velocity (m/s) |")
    print("|---|---|---|---|---|---|---|---|")
    names = ["push_0"] + [f"push_{f}_{d}" for f in (50, 100, 150) for d in (0, 90, 180)]
    dirs = {"0": "forward", "90": "lateral (left)", "180": "backward"}
    for n in names:
        if not os.path.exists(os.path.join(out, n + ".json")):
            continue
        parts = n.split("_")
        force = parts[1] + " N"
        d = dirs[parts[2]] if len(parts) > 2 else "-"
        for c in load(n):
            print(f"| {force} | {d} | {c['cmd_vel']} | {pct(c['up_at_onset_rate'])} | "
                  f"{pct(c['survival_rate'])} | {pct(c['no_fall_rate'])} | "
                  f"{pct(c['diverged_rate'])} | {vel(c)} |")
    print()
faults = sorted(glob.glob(os.path.join(out, "fault_*.json")))
if faults:
    print("| fault (from 2.0 s) | up at onset | survived 1 s | no fall (episode, 8 s) | diverged | velocity (m/s) |")
    print("|---|---|---|---|---|---|")
    for p in faults:
        with open(p) as f:
            res = json.load(f)
        (c,) = res["cells"]
        (flt,) = res["spec"]["faults"]
        label = flt["kind"] + (f"={flt['scale']}" if flt["kind"] == "torque_limit" else "")
        label += f":{flt['joint']}" if flt["joint"] else ""
        label += f" for {flt['duration']} s" if flt["duration"] else ""
        print(f"| `{label}` | {pct(c['up_at_onset_rate'])} | {pct(c['survival_rate'])} | "
              f"{pct(c['no_fall_rate'])} | {pct(c['diverged_rate'])} | {vel(c)} |")
    print()
models = sorted(glob.glob(os.path.join(out, "model_*.json")))
if models:
    print("| model | no fall (episode, 8 s) | diverged | velocity (m/s), command 1.0 |")
    print("|---|---|---|---|")
    for p in models:
        with open(p) as f:
            res = json.load(f)
        (c,) = res["cells"]
        pert = res["spec"]["perturbation"] or {}
        label = ", ".join(f"{k}={v}" for k, v in pert.items() if v is not None) or "nominal"
        print(f"| {label} | {pct(c['no_fall_rate'])} | {pct(c['diverged_rate'])} | {vel(c)} |")
PYEOF
fi
