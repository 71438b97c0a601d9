"""Shared by the figure scripts: the four seed-0 preset policies in trained/ and a JSON call into
the CLI."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shlex
from pathlib import Path

from hiercontrol.cli import main

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ("a1_vi_lat20", "a1_vi_lat0", "a1_pd_lat20", "a1_pd_lat0")
LABELS = {
    "a1_vi_lat20": "variable impedance, 20 ms",
    "a1_vi_lat0": "variable impedance, 0 ms",
    "a1_pd_lat20": "fixed PD, 20 ms",
    "a1_pd_lat0": "fixed PD, 0 ms",
}


def shipped(names=PRESETS) -> dict[str, Path]:
    """The presets whose checkpoint is in trained/."""
    out = {n: ROOT / "trained" / f"{n}_s0" / "checkpoint.pt" for n in names}
    return {n: p for n, p in out.items() if p.is_file()}


def cli(command: str) -> dict:
    """Run ``hiercontrol <command> --json`` in-process and return its JSON."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(shlex.split(command) + ["--json"])
    if rc != 0:
        raise SystemExit(f"hiercontrol {command} failed with exit code {rc}")
    return json.loads(buf.getvalue())


def rel(path: Path) -> str:
    return str(Path(path).resolve().relative_to(ROOT))


def policy_grids(
    sub: str,
    fig: str,
    velocities: str,
    heights: str,
    episodes: int,
    workers: int,
    policies: str,
    reuse: bool,
) -> dict[str, tuple[str, list[dict]]]:
    """``hiercontrol eval SUB`` for each shipped policy named in ``policies``: {name: (the
    command, its cells)}; the cells go to docs/results/FIG_NAME.csv (read back with ``reuse``)."""
    from hiercontrol.evaluation.grid import read_csv

    out = {}
    for name, ckpt in shipped(policies.split(",")).items():
        csv = ROOT / "docs" / "results" / f"{fig}_{name}.csv"
        cmd = (f"eval {sub} --policy {rel(ckpt)} --velocities {velocities} --heights {heights} "
               f"--episodes {episodes} --workers {workers} --csv {rel(csv)}")  # fmt: skip
        if reuse and csv.exists():
            out[name] = (cmd + "  (read from the CSV)", read_csv(str(csv)))
        else:
            out[name] = (cmd, cli(cmd)["cells"])
    return out


def velocity(cell: dict) -> str:
    """ "mean ± std" over the cell's non-diverged episodes, or why there is none."""
    if cell.get("mean_velocity") is None:
        return "all diverged"
    return f"{cell['mean_velocity']:.2f} ± {cell['std_velocity']:.2f}"


def successes(cells: list[dict], rate: str = "success_rate") -> tuple[int, int]:
    """(successes, episodes) pooled over grid cells (``rate``: another of a cell's rates)."""
    return (sum(round(c[rate] * c["episodes"]) for c in cells),
            sum(c["episodes"] for c in cells))  # fmt: skip


def z_score(a: tuple[int, int], b: tuple[int, int]) -> float | None:
    """Two-proportion z of a's rate against b's ((successes, episodes) each); None where both
    are 0 % or both 100 %."""
    (x, n), (y, m) = a, b
    p = (x + y) / (n + m)
    if p in (0.0, 1.0):
        return None
    return (x / n - y / m) / math.sqrt(p * (1 - p) * (1 / n + 1 / m))


def rate_difference(a: tuple[int, int], b: tuple[int, int]) -> tuple[float, float]:
    """a's rate minus b's and the variance of that difference (normal approximation)."""
    (x, n), (y, m) = a, b
    pa, pb = x / n, y / m
    return pa - pb, pa * (1 - pa) / n + pb * (1 - pb) / m


def hard_region(cmd_vel: float, height: float) -> bool:
    """The paper's Fig. 11 region where variable impedance leads: >= 2.4 m/s or >= 8 cm."""
    return cmd_vel >= 2.4 or height >= 0.08 - 1e-9


def wilson(rate: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate over n episodes."""
    if n <= 0:
        return (0.0, 1.0)
    centre = (rate + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * (rate * (1 - rate) / n + z * z / (4 * n * n)) ** 0.5
    return (max(0.0, centre - half), min(1.0, centre + half))


def rate_text(ok: int, n: int) -> str:
    """``ok/n = rate [95 % Wilson interval]``, e.g. ``3/30 = 10% [3%, 26%]``."""
    lo, hi = wilson(ok / n, n)
    return f"{ok}/{n} = {ok / n:.0%} [{lo:.0%}, {hi:.0%}]"
