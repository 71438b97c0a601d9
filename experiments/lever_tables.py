"""The per-lever A/B table (docs/training.md) from experiments/lever_ab.sh's results.

.venv/bin/python experiments/lever_tables.py [docs/results/levers] [--preset a1_pd_lat20]

One row per lever with results (``base`` first): through the 1 kHz controller with 20 ms latency,
flat ground at 1.0 / 2.0 / 2.2 m/s and the course at 2.2 m/s (mean forward velocity, or the time
of the fall); the grid cells (success over 20 episodes, 95 % Wilson interval) and their pooled
success against ``base`` (two-proportion z); and from metrics.csv, the curriculum's command and
height at the end (mean of the last 10 iterations) and the simulated days until the curriculum's
mean command first reached 1.0 m/s. Seed 0 and one run per arm: a difference inside the
intervals is not evidence either way. ``--preset`` reads the arms run on another preset
(``PRESET=... bash experiments/lever_ab.sh``, named PRESET-LEVER). ``--update docs/training.md``
writes the table between that file's ``<!-- lever-table -->`` markers (another preset's:
``<!-- lever-table PRESET -->``, e.g. in docs/results.md), and the arms without results on the
line after them, instead of printing it.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
from pathlib import Path

from _common import ROOT, successes, wilson, z_score


def levers() -> dict[str, str]:
    """The arms of experiments/levers.tsv, in its order: name -> what the arm changes."""
    lines = (ROOT / "experiments" / "levers.tsv").read_text().splitlines()
    rows = (line.split("\t") for line in lines)
    return {r[0]: r[2] for r in rows if r[0] and not r[0].startswith("#")}


LEVERS = levers()
DAY = 86400.0
# the arms each preset's table expects: the default's levers; the fixed-PD baseline's own care
# (the ablation's baseline care: its initial std on the offsets and its learning rate)
EXPECTED = {
    "a1_vi_lat20": [lv for lv in LEVERS if lv != "offsets_std"],
    "a1_pd_lat20": ["base", "offsets_std", "adaptive_lr"],
}


def runs(out: Path, lever: str) -> tuple[list[dict], dict, list[dict]]:
    """(the flat and course runs, the grid, the metrics rows) of one lever."""
    jsonl = [json.loads(line) for line in (out / f"{lever}.jsonl").read_text().splitlines()]
    grid = json.loads((out / f"{lever}_grid.json").read_text())
    with open(out / f"{lever}_metrics.csv") as f:
        rows = list(csv.DictReader(f))
    return jsonl, grid, rows


def run_cell(r: dict) -> str:
    if r.get("diverged"):
        return "diverged"
    v = f"{r['mean_forward_velocity']:.2f}"
    if r["fell"]:
        return f"{v}, falls at {r['sim_time']:.1f} s"
    if r.get("course") == "paper":
        return v + (", finishes" if r.get("finished") else ", does not finish")
    return v


def training(rows: list[dict]) -> str:
    last = rows[-10:]
    v = sum(float(r["curriculum_v_cmd"]) for r in last) / len(last)
    h = sum(float(r["curriculum_h"]) for r in last) / len(last)
    first = next((r for r in rows if float(r["curriculum_v_cmd"]) >= 1.0), None)
    days = f"{float(first['sim_seconds']) / DAY:.2f}" if first else "not reached"
    return f"{v:.2f} m/s, {100 * h:.1f} cm | {days}"


def table(out: Path, preset: str) -> tuple[list[str], list[str]]:
    """(the markdown table's lines, the arms without results) of the arms run on ``preset``."""
    prefix = "" if preset == "a1_vi_lat20" else f"{preset}-"
    done = [lv for lv in LEVERS if (out / f"{prefix}{lv}_grid.json").is_file()]
    if "base" not in done:
        raise SystemExit(f"{out}: no results for {prefix}base yet "
                         f"(PRESET={preset} bash experiments/lever_ab.sh eval base)")  # fmt: skip
    base_grid = runs(out, prefix + "base")[1]
    heads = [f"{c['cmd_vel']:g} m/s, {100 * c['height']:g} cm" for c in base_grid["cells"]]
    tail = ["pooled, z vs base", "curriculum at the end", "days to 1.0 m/s"]
    cols = ["lever", "change", "flat 1.0", "flat 2.0", "flat 2.2", "course 2.2", *heads, *tail]
    lines = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for lv in done:
        jsonl, grid, rows = runs(out, prefix + lv)
        flat = {r["cmd_vel"]: run_cell(r) for r in jsonl if r["course"] == "flat"}
        course = next(run_cell(r) for r in jsonl if r["course"] == "paper")
        cells = []
        for c in grid["cells"]:
            lo, hi = wilson(c["success_rate"], c["episodes"])
            cells.append(f"{100 * c['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]")
        ok, n = successes(grid["cells"])
        zv = z_score((ok, n), successes(base_grid["cells"]))
        vs = "" if lv == "base" else f", z = {'-' if zv is None else f'{zv:+.2f}'}"
        row = [lv, LEVERS[lv], flat[1.0], flat[2.0], flat[2.2], course, *cells]
        lines.append("| " + " | ".join(row) + f" | {ok}/{n}{vs} | {training(rows)} |")
    return lines, [lv for lv in EXPECTED.get(preset, ["base"]) if lv not in done]


def update(doc: Path, lines: list[str], missing: list[str], preset: str) -> None:
    """Replace the table between ``doc``'s lever-table markers of ``preset`` and the line after."""
    text = doc.read_text()
    tag = "lever-table" if preset == "a1_vi_lat20" else f"lever-table {preset}"
    pending = ", ".join(f"`{lv}`" for lv in missing) if missing else "none"
    block = "\n".join([f"<!-- {tag} -->", *lines, "<!-- /lever-table -->", "",
                        f"Arms not run yet: {pending}."])  # fmt: skip
    pat = re.compile(
        rf"<!-- {re.escape(tag)} -->\n.*?<!-- /lever-table -->\n\nArms not run yet: [^\n]*", re.S
    )
    if not pat.search(text):
        raise SystemExit(f"{doc}: no <!-- {tag} --> ... <!-- /lever-table --> block, "
                         "a blank line, then 'Arms not run yet: ...'")  # fmt: skip
    doc.write_text(pat.sub(lambda _: block, text, count=1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("out", nargs="?", type=Path, default=ROOT / "docs" / "results" / "levers")
    ap.add_argument("--preset", default="a1_vi_lat20")
    ap.add_argument("--update", type=Path, help="write the table into this markdown file")
    args = ap.parse_args()
    lines, missing = table(args.out, args.preset)
    if args.update:
        update(args.update, lines, missing, args.preset)
    else:
        print("\n".join(lines))


if __name__ == "__main__":
    main()
