"""Is a law hurt by a latency it was not trained with? The ablation's four 750-iteration
policies deployed at the other latency (0 <-> 20 ms), on Fig. 11's hard region (>= 2.4 m/s or
>= 8 cm: 11 cells), through the 1 kHz controller, with the episodes and seeds of their own
Fig. 11 grid (an episode's seed is seed0 + its index in every cell, so the terrain draws are the
same ones).

    .venv/bin/python experiments/latency_cross.py run [PRESET ...]  # -> ablation_750/latency_cross/
                                                  # (kept while made from the same checkpoint)
    .venv/bin/python experiments/latency_cross.py table             # the markdown table

The same policy at both latencies separates what the latency does to a law's learned control
from what it does to the learning: a policy trained at 0 ms and deployed at 20 ms meets the
delay it never saw. ``table`` sets each policy's hard region at the other latency against the
same cells of its own grid (``docs/results/ablation_750/fig11_*.json``), with 95 % intervals.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
from pathlib import Path

from _common import (
    LABELS,
    PRESETS,
    ROOT,
    cli,
    hard_region,
    rate_difference,
    rate_text,
    rel,
    successes,
    z_score,
)

GRIDS = ROOT / "docs" / "results" / "ablation_750"
EPISODES = 20
#: Fig. 11's hard region as two products of the grid's axes: the 2.8 m/s row, the 8 and 10 cm
#: columns below it
PARTS = {"fast": ("2.8", "0.02,0.04,0.06,0.08,0.10"), "high": ("1.0,1.6,2.2", "0.08,0.10")}
FLAT = (1.0, 2.0, 2.8)  # m/s, flat ground at both latencies


def other_latency(preset: str) -> int:
    return 20 if preset.endswith("lat0") else 0


def digest(path: Path) -> str:
    """The checkpoint a result was made from (sha256, 16 hex digits)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _fresh(path: Path, ckpt_digest: str) -> bool:
    """``path`` exists and every record in it was made from the checkpoint of that digest."""
    if not path.is_file():
        return False
    text = path.read_text()
    if path.suffix == ".json":
        rows = [json.loads(text)]
    else:
        rows = [json.loads(line) for line in text.splitlines() if line.strip()]
    return all(r.get("checkpoint_sha256") == ckpt_digest for r in rows)


def run(presets: list[str], grids: Path) -> None:
    """The grids and flat runs at the other latency; a result made from the same checkpoint
    (its sha256) is kept, one from another checkpoint is made again."""
    out = grids / "latency_cross"
    out.mkdir(parents=True, exist_ok=True)
    for p in presets:
        ckpt, lat = ROOT / "trained" / f"{p}_s0" / "checkpoint.pt", other_latency(p)
        sha = digest(ckpt)
        for part, (v, h) in PARTS.items():
            path = out / f"{p}_{part}.json"
            if _fresh(path, sha):
                continue
            cmd = (f"eval grid --policy {rel(ckpt)} --latency-ms {lat} --velocities {v} "
                   f"--heights {h} --episodes {EPISODES} --workers 2")  # fmt: skip
            res = {"command": f"hiercontrol {cmd} --json", "checkpoint_sha256": sha, **cli(cmd)}
            path.write_text(json.dumps(res, indent=1) + "\n")
            print(f"{p} {part}: {successes(res['cells'])}", flush=True)
        path = out / f"{p}_flat.jsonl"
        if not _fresh(path, sha):  # where it fails: flat ground, both latencies, rising speed
            rows = []
            for latency in (lat, 20 - lat):
                for v in FLAT:
                    cmd = (f"run --policy {rel(ckpt)} --latency-ms {latency} --course flat "
                           f"--cmd-vel {v} --duration 10 --seed 7 --no-plot")  # fmt: skip
                    rec = {"command": f"hiercontrol {cmd} --json", "checkpoint_sha256": sha}
                    rows.append(json.dumps({**rec, **cli(cmd)}))
            path.write_text("\n".join(rows) + "\n")


def _cell(c: dict) -> tuple[float, float, int]:
    return round(c["cmd_vel"], 3), round(c["height"], 3), c["episodes"]


def table(grids: Path) -> None:
    print("| policy (trained at) | hard region at its own latency | at the other latency | "
          "change [95 %] | z |")  # fmt: skip
    print("| --- | --- | --- | --- | --- |")
    change = {}
    for p in PRESETS:
        files = [grids / "latency_cross" / f"{p}_{part}.json" for part in PARTS]
        if not all(f.is_file() for f in files):
            continue
        own = json.loads((grids / f"fig11_{p}_it750.json").read_text())["cells"]
        own = [c for c in own if hard_region(c["cmd_vel"], c["height"])]
        cross = [c for f in files for c in json.loads(f.read_text())["cells"]]
        if sorted(map(_cell, own)) != sorted(map(_cell, cross)):
            raise SystemExit(f"{p}: the cells at the other latency are not its own grid's")
        a, b = successes(own), successes(cross)
        d, var = change[p] = rate_difference(b, a)
        half = 1.96 * math.sqrt(var)
        zv = z_score(b, a)
        print(f"| {LABELS[p]} | {rate_text(*a)} | {other_latency(p)} ms: {rate_text(*b)} | "
              f"{d:+.0%} [{d - half:+.0%}, {d + half:+.0%}] | "
              f"{'-' if zv is None else f'{zv:+.2f}'} |")  # fmt: skip
    flat_table(grids)
    for trained in ("lat0", "lat20"):
        vi, pd = change.get(f"a1_vi_{trained}"), change.get(f"a1_pd_{trained}")
        if vi and pd:
            d, half = vi[0] - pd[0], 1.96 * math.sqrt(vi[1] + pd[1])
            print(f"\n- trained at {trained[3:]} ms, deployed at the other latency: variable "
                  f"impedance's change minus fixed PD's = {d:+.0%} [{d - half:+.0%}, "
                  f"{d + half:+.0%}]")  # fmt: skip


def flat_table(grids: Path) -> None:
    """Each policy on flat ground at its own and the other latency: speed, or when it fell."""
    rows = {p: grids / "latency_cross" / f"{p}_flat.jsonl" for p in PRESETS}
    rows = {p: f for p, f in rows.items() if f.is_file()}
    if not rows:
        return
    cols = [f"{v:g} m/s at {lat} ms" for lat in (0, 20) for v in FLAT]
    print("\n| policy (trained at) | " + " | ".join(cols) + " |")
    print("| --- |" + " --- |" * len(cols))
    for p, f in rows.items():
        runs = [json.loads(line) for line in f.read_text().splitlines()]
        cell = {(round(r["latency_ms"]), r["cmd_vel"]): r for r in runs}
        out = []
        for lat in (0, 20):
            for v in FLAT:
                r = cell[(lat, v)]
                fell = f", fell at {r['sim_time']:.1f} s" if r["fell"] else ""
                out.append(f"{r['mean_forward_velocity']:.2f}{fell}")
        print(f"| {LABELS[p]} | " + " | ".join(out) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("what", choices=("run", "table"))
    ap.add_argument("presets", nargs="*", default=list(PRESETS))
    ap.add_argument("--dir", type=Path, default=GRIDS, help="the Fig. 11 grids' folder")
    args = ap.parse_args()
    bad = set(args.presets) - set(PRESETS)
    if bad:
        raise SystemExit(f"unknown presets {sorted(bad)}; one of {', '.join(PRESETS)}")
    run(args.presets, args.dir) if args.what == "run" else table(args.dir)


if __name__ == "__main__":
    main()
