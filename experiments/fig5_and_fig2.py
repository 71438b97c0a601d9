"""Fig. 5 (each seed-0 preset policy's curriculum at the end of its training) and Fig. 2 (the
reference foot trajectory at 2 m/s), drawn into docs/img/.

    .venv/bin/python experiments/fig5_and_fig2.py
"""

from __future__ import annotations

from _common import ROOT, cli, rel, shipped


def main() -> None:
    for name, ckpt in shipped().items():
        png = ROOT / "docs" / "img" / f"fig5_{name}.png"
        cmd = f"curriculum {rel(ckpt)} --plot {rel(png)}"
        out = cli(cmd)
        stats = {k: v for k, v in out.items() if k not in ("plot",)}
        print(f"`hiercontrol {cmd}`: {stats}")
    png = ROOT / "docs" / "img" / "fig2_a1_2ms.png"
    cmd = f"reference --cmd-vel 2.0 --plot {rel(png)}"
    print(f"`hiercontrol {cmd}`: {cli(cmd)}")


if __name__ == "__main__":
    main()
