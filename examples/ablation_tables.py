"""Markdown tables of docs/results.md's equal-budget ablation (examples/ablation_equal_budget.sh).

.venv/bin/python examples/ablation_tables.py [docs/results/ablation_523]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from _common import wilson

NAMES = {"a1_vi_lat20_it523": "VI 20 ms", "a1_pd_lat20_it523": "PD 20 ms"}


def cells(path: Path) -> dict:
    return {(c["cmd_vel"], c["height"]): c for c in json.loads(path.read_text())["cells"]}


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results/ablation_523")
    names = [n for n in NAMES if (out / f"fig11_{n}.json").exists()]
    fig11 = {n: cells(out / f"fig11_{n}.json") for n in names}
    keys = sorted(fig11[names[0]], key=lambda k: (k[1], k[0]))
    head = " | ".join(f"{NAMES[n]} success [95 %]" for n in names)
    print(f"| cmd (m/s) | height (cm) | {head} |")
    print("| --- | --- |" + " --- |" * len(names))
    for k in keys:
        row = []
        for n in names:
            c = fig11[n][k]
            lo, hi = wilson(c["success_rate"], c["episodes"])
            row.append(f"{c['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]")
        print(f"| {k[0]} | {k[1] * 100:.0f} | " + " | ".join(row) + " |")
    print()
    # the paper's Fig. 11 region where variable impedance leads: >= 2.4 m/s or >= 8 cm
    region = [k for k in keys if k[0] >= 2.4 or k[1] >= 0.08 - 1e-9]
    pooled = {}
    for n in names:
        ok = sum(round(fig11[n][k]["success_rate"] * fig11[n][k]["episodes"]) for k in region)
        total = sum(fig11[n][k]["episodes"] for k in region)
        pooled[n] = (ok, total)
        lo, hi = wilson(ok / total, total)
        print(f"{NAMES[n]}: >= 2.4 m/s or >= 8 cm ({len(region)} cells): {ok}/{total} = "
              f"{ok / total:.0%} [{lo:.0%}, {hi:.0%}]")  # fmt: skip
    if len(names) == 2:
        (a, na), (b, nb) = pooled[names[0]], pooled[names[1]]
        p = (a + b) / (na + nb)
        z = (a / na - b / nb) / math.sqrt(p * (1 - p) * (1 / na + 1 / nb))
        print(f"two-proportion z = {z:.2f} (two-sided p = {math.erfc(abs(z) / math.sqrt(2)):.3f})")
    print()
    fig12 = {n: cells(out / f"fig12_{n}.json") for n in names}
    print("| cmd (m/s) | " + " | ".join(f"{NAMES[n]} achieved (no fall)" for n in names) + " |")
    print("| --- |" + " --- |" * len(names))
    for k in sorted(fig12[names[0]]):
        row = [f"{fig12[n][k]['mean_velocity']:.2f} ± {fig12[n][k]['std_velocity']:.2f} "
               f"({fig12[n][k]['no_fall_rate']:.0%})" for n in names]  # fmt: skip
        print(f"| {k[0]} | " + " | ".join(row) + " |")
    print()
    print("| run | " + " | ".join(NAMES[n] for n in names) + " |")
    print("| --- |" + " --- |" * len(names))
    for what in ("flat", "course"):
        runs = {n: [json.loads(x) for x in (out / f"{what}_{n}.jsonl").read_text().splitlines()]
                for n in names}  # fmt: skip
        for i, r in enumerate(runs[names[0]]):
            row = []
            for n in names:
                d = runs[n][i]
                end = f"fell at {d['sim_time']:.1f} s" if d["fell"] else "no fall"
                row.append(f"{d['mean_forward_velocity']:.2f} m/s, {end}")
            print(f"| {what} {r['cmd_vel']} m/s | " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
