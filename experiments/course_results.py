"""The course of Sec. 3.2 (the main job) for each of the four seed-0 preset policies in trained/ at
the paper's 2.2 m/s command, and at slower commands; prints markdown tables and draws their Fig. 7
plots (the default's is ``hiercontrol run --plot``, in evaluate_all.sh).

Each row is ``hiercontrol run --policy trained/NAME/checkpoint.pt --cmd-vel V ...``.

    .venv/bin/python experiments/course_results.py [--cmd-vels 2.2,1.0,0.5]
"""

from __future__ import annotations

import argparse

from _common import ROOT, cli, rel, shipped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cmd-vels", default="2.2,1.0,0.5")
    ap.add_argument("--estimator", default="ground-truth")
    args = ap.parse_args()
    for v in [float(x) for x in args.cmd_vels.split(",")]:
        for name, ckpt in shipped().items():
            png = ROOT / "docs" / "img" / f"fig7_course_{name}_{v:g}.png"
            cmd = (f"run --policy {rel(ckpt)} --cmd-vel {v} --estimator {args.estimator} "
                   f"--plot {rel(png)}")  # fmt: skip
            out = cli(cmd)
            print(f"### {name}, command {v} m/s\n\n`hiercontrol {cmd}`\n")
            print(f"mean forward velocity {out['mean_forward_velocity']:.2f} m/s, distance "
                  f"{out['distance']:.1f} m in {out['sim_time']:.1f} s, fell: {out['fell']}, "
                  f"finished: {out['finished']}\n")  # fmt: skip
            print("| segment | mean forward velocity (m/s) | passed |\n|---|---|---|")
            for s in out["segments"]:
                mv = (
                    "-"
                    if s["mean_forward_velocity"] is None
                    else f"{s['mean_forward_velocity']:.2f}"
                )
                print(f"| {s['name']} | {mv} | {'yes' if s['passed'] else 'no'} |")
            print()


if __name__ == "__main__":
    main()
