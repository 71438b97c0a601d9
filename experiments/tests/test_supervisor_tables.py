"""experiments/supervisor_tables.py on a synthetic docs/results/robustness_supervisor/ whose
cells come from the grid's own cell_stats (so the printer reads what `eval grid` writes)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

from hiercontrol.evaluation.grid import Episode, GridSpec, cell_stats
from hiercontrol.sim.faults import Push, parse_fault
from hiercontrol.sim.perturb import parse_perturbation

ROOT = Path(__file__).resolve().parents[2]


def hit(speed: float) -> dict:
    return {"speed": speed, "time": 2.5, "body": "x"}


def ep(v=1.0, h=0.0, fell=False, sup=None, **impacts) -> Episode:
    from hiercontrol.evaluation.impacts import outcome

    imp = {k: hit(s) for k, s in impacts.items()}
    fired = bool(sup and sup["fired"])
    return Episode(cmd_vel=v, height=h, seed=0, success=not fell, velocity=v, fell=fell,
                   sim_time=3.0, impacts=imp, supervisor=sup,
                   outcome=outcome(fell, fired, imp))  # fmt: skip


def trip(t: float, reason: str = "encoder") -> dict:
    return {"fired": True, "reason": reason, "time": t}


QUIET = {"fired": False, "reason": None, "tick": None, "time": None}


def write(out: Path, name: str, spec: GridSpec, eps: list[Episode]) -> None:
    groups = sorted({(e.cmd_vel, e.height) for e in eps})
    cells = [cell_stats([e for e in eps if (e.cmd_vel, e.height) == g], *g, spec) for g in groups]
    res = {"spec": spec.model_dump(), "cells": cells, "episode_results": [asdict(e) for e in eps]}
    (out / f"{name}_{spec.supervisor}.json").write_text(json.dumps(res))


def tables(out: Path) -> list[str]:
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "supervisor_tables.py"),
                           str(out)], capture_output=True, text=True, check=True)  # fmt: skip
    return proc.stdout.splitlines()


def test_rows_with_and_without_the_supervisor(tmp_path):
    fault = {"faults": (parse_fault("encoder_stuck:FR_calf@2.0"),)}
    write(tmp_path, "fault_encoder_stuck_FR_calf_2.0", GridSpec(**fault),
          [ep(fell=True, thigh=2.0, trunk=0.8), ep(fell=True, thigh=1.0)])  # fmt: skip
    write(tmp_path, "fault_encoder_stuck_FR_calf_2.0", GridSpec(**fault, supervisor="default"),
          [ep(sup=trip(2.01), thigh=0.2), ep(sup=trip(2.012), hip=0.9)])  # fmt: skip
    push = {"pushes": (Push(force=100.0, time=2.0, direction_deg=90.0),)}
    write(tmp_path, "push_100_90", GridSpec(**push), [ep(1.0), ep(2.2, fell=True, shank=1.0)])
    write(tmp_path, "push_100_90", GridSpec(**push, supervisor="default"),
          [ep(1.0, sup=QUIET), ep(2.2, sup=trip(2.15, "fall"))])  # fmt: skip
    model = {"perturbation": parse_perturbation("joint_damping=2")}
    write(tmp_path, "model_joint_damping_2", GridSpec(**model), [ep()])  # only without
    write(tmp_path, "clean_flat", GridSpec(supervisor="default"),
          [ep(1.0, sup=QUIET), ep(2.2, sup=trip(4.0, "saturation"))])  # fmt: skip
    write(tmp_path, "clean_uneven", GridSpec(supervisor="default"),
          [ep(2.2, 0.06, sup=QUIET) for _ in range(3)])  # fmt: skip
    lines = tables(tmp_path)
    row: dict[str, str] = {}
    for line in lines:  # the first table's row (the latency table's comes later)
        row.setdefault(line.split(" | ")[0], line)
    stuck = row["| `encoder_stuck:FR_calf`"]
    # no fall, controlled stop, uncontrolled fall; trunk/hip, thigh, shank; trips, false, latency
    assert ("| 2 | 0 % → 0 % | 50 % | 100 % → 50 % | 0.80/0.80 (1) → 0.90/0.90 (1) | "
            "2.00/1.50 (2) → 0.20/0.20 (1) | none → none | 2 (encoder 2) | 0 | 11 [10, 12] |"
            ) in stuck  # fmt: skip
    pushes = [line for line in lines if line.startswith("| 100 N | lateral (left)")]
    assert len(pushes) == 2 and "| 1 | 100 % → 100 % | 0 % |" in pushes[0]
    assert "| 100 % → 0 % |" in pushes[1] and "| 1 (fall 1) | 0 | 150 [150, 150] |" in pushes[1]
    damping = row["| joint_damping=2.0"]
    assert "100 % → n/a" in damping and damping.endswith("| n/a | n/a | - |")
    assert "| flat | 0 | 2.2 | 1 | 0 % | 1 (saturation 1) | 1 |" in "\n".join(lines)
    assert "False alarms on the clean runs: 1 of 5 episodes." in lines
    (enc,) = [line for line in lines if line.startswith("| `encoder_stuck:FR_calf` | 2 of 2")]
    assert "| 10 ms × 1, 12 ms × 1 | 11.0 | 12.0 |" in enc


def test_no_results_is_an_error(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "supervisor_tables.py"),
                           str(tmp_path)], capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "no results in" in proc.stderr
