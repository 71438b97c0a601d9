"""Fig. 12: achieved against command velocity on 6 cm random uneven ground (mean and spread over
episodes), for the four seed-0 preset policies in trained/.

Each curve is ``hiercontrol eval velocity --policy trained/NAME/checkpoint.pt ...``; CSVs go to
docs/results/fig12_NAME.csv and the plot to docs/img/fig12_tracking.png.

    .venv/bin/python experiments/fig12_velocity_tracking.py --episodes 10
"""

from __future__ import annotations

import argparse

from _common import LABELS, ROOT, policy_grids, rel, shipped, velocity

from hiercontrol.evaluation.plots import plot_tracking


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--velocities", default="1.0,1.5,2.0,2.5,3.0")
    ap.add_argument("--height", type=float, default=0.06)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--policies", default=",".join(shipped()))
    ap.add_argument("--reuse", action="store_true", help="read a policy's CSV when it exists")
    args = ap.parse_args()
    grids = {}
    runs = policy_grids("velocity", "fig12", args.velocities, str(args.height), args.episodes,
                        args.workers, args.policies, args.reuse)  # fmt: skip
    for name, (cmd, cells) in runs.items():
        grids[LABELS[name]] = cells
        print(f"## {name}\n\n`hiercontrol {cmd}`\n")
        print("| cmd (m/s) | achieved (m/s) | success | no fall |\n|---|---|---|---|")
        for c in cells:
            print(f"| {c['cmd_vel']:.1f} | {velocity(c)} | "
                  f"{c['success_rate']:.0%} | {c['no_fall_rate']:.0%} |")  # fmt: skip
        print()
    png = plot_tracking(grids, str(ROOT / "docs" / "img" / "fig12_tracking.png"), args.height)
    print(f"plot: {rel(png)}")


if __name__ == "__main__":
    main()
