"""Fig. 11: success rate over command velocity x terrain height on random uneven ground, for the
four seed-0 preset policies in trained/ (variable impedance / fixed PD, 0 / 20 ms latency).

Each policy's grid is ``hiercontrol eval grid --policy trained/NAME/checkpoint.pt ...``; the
CSVs go to docs/results/fig11_NAME.csv and the heatmaps to docs/img/fig11_success.png.

    .venv/bin/python experiments/fig11_success_grid.py --episodes 10
"""

from __future__ import annotations

import argparse

from _common import LABELS, ROOT, policy_grids, rel, shipped, velocity, wilson

from hiercontrol.evaluation.plots import plot_success


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--velocities", default="1.0,1.6,2.2,2.8")
    ap.add_argument("--heights", default="0.02,0.04,0.06,0.08,0.10")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--policies", default=",".join(shipped()))
    ap.add_argument("--reuse", action="store_true", help="read a policy's CSV when it exists")
    args = ap.parse_args()
    grids = {}
    runs = policy_grids("grid", "fig11", args.velocities, args.heights, args.episodes, args.workers,
                        args.policies, args.reuse)  # fmt: skip
    for name, (cmd, cells) in runs.items():
        grids[LABELS[name]] = cells
        print(f"## {name}\n\n`hiercontrol {cmd}`\n")
        print("| cmd (m/s) | height (cm) | success [95 % interval] | no fall | diverged "
              "| velocity (m/s) |\n|---|---|---|---|---|---|")  # fmt: skip
        for c in cells:
            lo, hi = wilson(c["success_rate"], int(c["episodes"]))
            print(f"| {c['cmd_vel']:.1f} | {100 * c['height']:.0f} | {c['success_rate']:.0%} "
                  f"[{lo:.0%}, {hi:.0%}] | {c['no_fall_rate']:.0%} | "
                  f"{c.get('diverged_rate', 0):.0%} | {velocity(c)} |")  # fmt: skip
        print()
    png = plot_success(grids, str(ROOT / "docs" / "img" / "fig11_success.png"))
    print(f"plot: {rel(png)}")


if __name__ == "__main__":
    main()
