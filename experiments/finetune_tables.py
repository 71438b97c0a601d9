"""The fine-tune A/B table (docs/training.md) from experiments/finetune_ab.sh's results.

    .venv/bin/python experiments/finetune_tables.py [docs/results/finetune_ab]

One row per arm: the start (the shipped default, iteration 750), then the arms at iteration 1000.
Through the 1 kHz controller with 20 ms latency: the course floor over thirty perturbed starts
(>= 1.8 m/s, no fall; course_rate.py's reading), the obstacles alone at 2.2 and 2.4 m/s
(crossed of ten starts), flat ground at 2.0 / 2.2 / 3.0 m/s, four grid cells (success of 20
episodes) pooled with a two-proportion z against the ``paper`` arm (the control: the same
training, the paper's curriculum); and from the checkpoint, the curriculum at the end (mean
command and height over the envs, and the mean height of the envs commanded >= 2 m/s; a second
table says how many of those Algorithm 1 caps below the global height maximum). The
start's course and probe rows are those of ``docs/results/course_rate/`` for training seed 1
(the same checkpoint). One run per arm: a difference inside the intervals is no evidence.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _common import ROOT, rate_text, successes, z_score
from course_rate import OUT as COURSE_RATE
from course_rate import _read, met

OUT = ROOT / "docs" / "results" / "finetune_ab"
START = ROOT / "trained" / "a1_vi_lat20_s1" / "checkpoint.pt"
#: each arm's checkpoint: the start, then the arms' in trained/finetune/
ARMS = {"base": START} | {
    a: ROOT / "trained" / "finetune" / a / "checkpoint.pt" for a in ("paper", "survival")
}
CELLS = ((2.2, 0.06), (2.2, 0.08), (3.0, 0.06), (3.0, 0.08))


def _runs(out: Path, arm: str) -> tuple[list[dict], list[dict]]:
    """(course runs, obstacle probe runs) of an arm."""
    if arm == "base":
        pick = [COURSE_RATE / "a1_vi_lat20.jsonl", COURSE_RATE / "obstacles_a1_vi_lat20.jsonl"]
        course, probe = ([r for r in _read(f) if r["train_seed"] == 1] for f in pick)
        return course, probe
    return _read(out / f"ft-{arm}.jsonl"), _read(out / f"obstacles_ft-{arm}.jsonl")


def _curriculum(ckpt: Path) -> str:
    import numpy as np
    import torch

    cur = torch.load(ckpt, map_location="cpu", weights_only=False)["curriculum"]
    v, h = np.asarray(cur["v_cmd"]), np.asarray(cur["h"])
    fast = v >= 2.0
    return (f"{v.mean():.2f} m/s, {100 * h.mean():.1f} cm; >= 2 m/s: {fast.sum()} envs at "
            f"{100 * h[fast].mean():.1f} cm")  # fmt: skip


def table(out: Path = OUT, arms: dict[str, Path] = ARMS) -> list[str]:
    head = ["arm", "course floor (30 starts)", "obstacles 2.2 / 2.4 m/s", "flat 2.0 / 2.2 / 3.0"]
    head += [f"{v} m/s, {100 * h:.0f} cm" for v, h in CELLS]
    head += ["pooled cells, z vs paper", "curriculum at the end"]
    lines = [f"| {' | '.join(head)} |", f"|{' --- |' * len(head)}"]
    pooled: dict[str, tuple[int, int]] = {}
    rows = {}
    for arm, ckpt in arms.items():
        grid_file = out / f"grid_ft-{arm}.json"
        course, probe = _runs(out, arm)
        if not course or not grid_file.is_file() or not ckpt.is_file():
            continue
        probe_cells = []
        for v in (2.2, 2.4):
            sub = [r for r in probe if r["cmd_vel"] == v and r.get("obstacle_spacing", 1.0) == 1.0]
            ok = sum(r["finished"] and not r["fell"] and not r["stuck"] for r in sub)
            probe_cells.append(f"{ok}/{len(sub)}")
        flat = {r["cmd_vel"]: r for r in _read(out / f"flat_ft-{arm}.jsonl")}
        flat_text = " / ".join(
            f"{flat[v]['mean_forward_velocity']:.2f}" + (" (fell)" if flat[v]["fell"] else "")
            for v in (2.0, 2.2, 3.0)
        )
        grid = {(c["cmd_vel"], c["height"]): c for c in json.loads(grid_file.read_text())["cells"]}
        cells = [grid[c] for c in CELLS]
        pooled[arm] = successes(cells)
        rows[arm] = [arm, rate_text(sum(map(met, course)), len(course)), " / ".join(probe_cells),
                     flat_text, *(f"{c['success_rate']:.0%}" for c in cells)]  # fmt: skip
        rows[arm].append(_curriculum(ckpt))
    for arm, row in rows.items():
        ok, n = pooled[arm]
        z = z_score(pooled[arm], pooled["paper"]) if "paper" in pooled and arm != "paper" else None
        row.insert(-1, f"{ok}/{n}" + (f", z = {z:+.2f}" if z is not None else ""))
        lines.append(f"| {' | '.join(row)} |")
    lines += ["", *fast_envs({a: arms[a] for a in rows})]
    return lines


def fast_envs(arms: dict[str, Path]) -> list[str]:
    """Where the curriculum's fast envs (command >= 2 m/s) are at the end, and how many of them
    Algorithm 1 caps below the global height maximum."""
    import numpy as np
    import torch

    lines = ["| arm | envs at >= 2 m/s | their height | with a height cap below the maximum | "
             "their mean cap | height of those with the full cap | envs at 1-2 m/s: height |",
             "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for arm, ckpt in arms.items():
        cur = torch.load(ckpt, map_location="cpu", weights_only=False)["curriculum"]
        v, h, cap = (np.asarray(cur[k]) for k in ("v_cmd", "h", "h_max_j"))
        fast, full = v >= 2.0, cap >= cap.max()
        mid = (v >= 1.0) & (v < 2.0)
        cm = [100 * x.mean() for x in (h[fast], cap[fast], h[fast & full], h[mid])]
        capped = (fast & ~full).sum() / fast.sum()
        cells = [
            str(fast.sum()),
            f"{cm[0]:.1f} cm",
            f"{capped:.0%}",
            *(f"{x:.1f} cm" for x in cm[1:]),
        ]
        lines.append(f"| {arm} | {' | '.join(cells)} |")
    return lines


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", type=Path, default=OUT)
    print("\n".join(table(ap.parse_args().out)))
