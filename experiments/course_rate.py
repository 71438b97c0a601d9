"""The ablation's course floor as a rate: every trained seed of the four presets on the course at
2.2 m/s (`hiercontrol run`, the main job) from ten perturbed starts (``--seed`` 0-9: each a
different initial joint perturbation and draw of the random ground; 0 is ``make run``'s).

    .venv/bin/python experiments/course_rate.py run [PRESET ...]    # -> docs/results/course_rate/
    .venv/bin/python experiments/course_rate.py run --starts 10-29 a1_vi_lat20  # more starts
    .venv/bin/python experiments/course_rate.py probe [PRESET ...]  # the obstacles alone
    .venv/bin/python experiments/course_rate.py table               # the markdown tables
    .venv/bin/python experiments/course_rate.py --out DIR run --policy NAME=CKPT  # any checkpoint

One run of a single episode is chaotic (docs/results.md, the headline as a rate), so the floor
"the course at 2.2 m/s, >= 1.8 m/s, no fall" is read here as how often a policy meets it. A
preset's file holds one JSON line per (training seed, start); a line made from another checkpoint
(its sha256) is dropped, and made again when its start is run. ``probe`` runs where most runs
end, the obstacles, alone (experiments/courses/obstacles.yaml: eight bars after a 4 m run-up) at
commands around 2.2 m/s and at 2.2 m/s with the bars 0.8 and 1.3 m apart, from the same ten
starts, into ``obstacles_PRESET.jsonl`` (default: the 20 ms variable-impedance preset).
``--policy NAME=CKPT`` (repeatable) runs a checkpoint outside trained/ under NAME instead, its
training seed read from the checkpoint's config.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from collections import Counter
from pathlib import Path

from _common import LABELS, PRESETS, ROOT, cli, rate_text, rel

OUT = ROOT / "docs" / "results" / "course_rate"
STARTS = range(10)
FLOOR = 1.8  # m/s: the default's floor of the ablation, no fall
OBSTACLES = ROOT / "experiments" / "courses" / "obstacles.yaml"
PROBE_VELS = (1.6, 2.0, 2.2, 2.4, 2.8)  # m/s
#: (command m/s, bar start to bar start m): the commands at the course's 1 m, then 2.2 m/s with
#: the bars closer and farther apart (10 and 6 bars in the same 8 m)
PROBE = tuple((v, 1.0) for v in PROBE_VELS) + ((2.2, 0.8), (2.2, 1.3))


#: NAME -> checkpoint given with --policy, run and tabled like a preset
EXTRA: dict[str, Path] = {}


def checkpoints(preset: str) -> dict[int, Path]:
    """{training seed: checkpoint}: trained/PRESET_sSEED/ for every seed trained."""
    if preset in EXTRA:
        import torch

        ck = torch.load(EXTRA[preset], map_location="cpu", weights_only=False)
        return {int(ck["config"]["seed"]): EXTRA[preset]}
    out = {}
    for p in sorted((ROOT / "trained").glob(f"{preset}_s*/checkpoint.pt")):
        out[int(p.parent.name.rsplit("_s", 1)[1])] = p
    return {s: p for s, p in out.items() if p.is_file()}


def _read(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _key(r: dict) -> tuple:
    sp = r.get("obstacle_spacing", 1.0)
    return r["train_seed"], round(r["cmd_vel"], 3), sp, r["seed"], r["checkpoint_sha256"]


def run(presets: list[str], out: Path = OUT, probe: bool = False, starts: range = STARTS) -> None:
    """Each preset's runs for ``starts``, added to those its file holds that were made from the
    current checkpoints (a made run is kept)."""
    out.mkdir(parents=True, exist_ok=True)
    for p in presets:
        path = out / (f"obstacles_{p}.jsonl" if probe else f"{p}.jsonl")
        shas = {
            s: hashlib.sha256(c.read_bytes()).hexdigest()[:16] for s, c in checkpoints(p).items()
        }
        kept = {
            _key(r): r for r in _read(path) if shas.get(r["train_seed"]) == r["checkpoint_sha256"]
        }
        rows = [r for r in kept.values() if r["seed"] not in starts]
        for train_seed, ckpt in checkpoints(p).items():
            sha = shas[train_seed]
            for (v, sp), s in [(c, s) for c in (PROBE if probe else ((2.2, 1.0),)) for s in starts]:
                rec = kept.get((train_seed, v, sp, s, sha))
                if rec is None:
                    cmd = f"run --policy {rel(ckpt)} --seed {s} --cmd-vel {v} --no-plot"
                    if probe:
                        cmd += f" --course-config {rel(OBSTACLES)}"
                    if sp != 1.0:
                        cmd += f" course.segments.0.obstacle_spacing={sp}"
                    rec = {"command": f"hiercontrol {cmd} --json", "train_seed": train_seed,
                           "checkpoint_sha256": sha, **cli(cmd)}  # fmt: skip
                    if sp != 1.0:
                        rec["obstacle_spacing"] = sp
                    print(f"{p} s{train_seed} {v} m/s start {s}: {outcome(rec)}", flush=True)
                rows.append(rec)
                # written after each run so that a stopped session keeps what it made
                rows.sort(key=lambda r: _key(r)[:4])
                path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def met(rec: dict) -> bool:
    return not rec["fell"] and not rec["stuck"] and rec["mean_forward_velocity"] >= FLOOR


def where(rec: dict) -> str:
    """Where a run ended: the first segment it entered and did not pass, else the flat gap
    after the last one it passed."""
    segs = rec["segments"]
    for i, seg in enumerate(segs):
        if seg["t_enter"] is not None and not seg["passed"]:
            return seg["kind"]
        if seg["t_enter"] is None:
            return f"gap after {segs[i - 1]['kind']}" if i else "run-up"
    return "finish stretch"


def outcome(rec: dict) -> str:
    v = f"{rec['mean_forward_velocity']:.2f} m/s"
    if rec["fell"]:
        return f"{v}, fell at {rec['sim_time']:.1f} s ({where(rec)})"
    if rec["stuck"]:
        return f"{v}, stuck ({where(rec)})"
    return f"{v}, no fall"


def table(out: Path = OUT) -> None:
    print(f"| policy | training seed | meets the floor (>= {FLOOR} m/s, no fall) | "
          "ended in (falls and stalls) |")  # fmt: skip
    print("| --- | --- | --- | --- |")
    for p in _names(out):
        rows = _read(out / f"{p}.jsonl")
        seeds = sorted({r["train_seed"] for r in rows})
        if not rows:
            continue
        for s in [*seeds, "both"] if len(seeds) > 1 else seeds:
            sub = [r for r in rows if s == "both" or r["train_seed"] == s]
            ends = Counter(f"{where(r)} ({'fell' if r['fell'] else 'stuck'})"
                           for r in sub if r["fell"] or r["stuck"])  # fmt: skip
            ended = ", ".join(f"{key} {c}" for key, c in ends.most_common())
            print(f"| {LABELS.get(p, p)} | {s} | {rate_text(sum(map(met, sub)), len(sub))} | "
                  f"{ended or '-'} |")  # fmt: skip
    probe_table(out)
    names = [f"{n}.jsonl" for n in _names(out)] + [
        f"obstacles_{n}.jsonl" for n in _names(out, "obstacles_")
    ]
    recs = [r for n in names for r in _read(out / n)]
    cpus = {str(r["versions"].get("cpu")) for r in recs}
    print(f"\nmachines: {', '.join(sorted(cpus))}")


def _names(out: Path, prefix: str = "") -> list[str]:
    """The presets (in their order), then any other policy with a file of runs in ``out`` (other
    JSON lines there, e.g. flat runs, have no ``train_seed``)."""
    files = [
        f for f in out.glob(f"{prefix}*.jsonl") if prefix or not f.stem.startswith("obstacles_")
    ]
    stems = {f.stem[len(prefix) :] for f in files if "train_seed" in (_read(f) or [{}])[0]}
    return [p for p in PRESETS if p in stems] + sorted(stems - set(PRESETS))


def probe_table(out: Path) -> None:
    """How often each policy crosses the bars, per command and spacing."""
    files = {p: out / f"obstacles_{p}.jsonl" for p in _names(out, "obstacles_")}
    files = {p: f for p, f in files.items() if f.is_file()}
    if not files:
        return
    print(
        "\nThe obstacles alone (experiments/courses/obstacles.yaml): crossed (no fall, not stuck, "
        "at the finish) of the starts; the mean velocity of those that crossed\n"
    )
    head = [f"{v} m/s" + ("" if sp == 1.0 else f", {sp} m apart") for v, sp in PROBE]
    print(f"| policy | training seed | {' | '.join(head)} |")
    print(f"| --- | --- |{' --- |' * len(PROBE)}")
    for p, f in files.items():
        rows = _read(f)
        for s in sorted({r["train_seed"] for r in rows}):
            cells = []
            for v, sp in PROBE:
                sub = [r for r in rows if _key(r)[:3] == (s, v, sp)]
                ok = [r for r in sub if r["finished"] and not r["fell"] and not r["stuck"]]
                mean = sum(r["mean_forward_velocity"] for r in ok) / len(ok) if ok else None
                cell = f"{len(ok)}/{len(sub)}" + (f", {mean:.2f} m/s" if ok else "")
                cells.append(cell if sub else "-")
            print(f"| {LABELS.get(p, p)} | {s} | {' | '.join(cells)} |")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    ap_run = sub.add_parser("run")
    ap_run.add_argument("presets", nargs="*", default=None)
    ap_run.add_argument("--starts", default="0-9", help="first-last --seed, e.g. 10-29")
    ap_probe = sub.add_parser("probe")
    ap_probe.add_argument("presets", nargs="*", default=None)
    for a in (ap_run, ap_probe):
        a.add_argument("--policy", action="append", default=[], metavar="NAME=CKPT",
                       help="a checkpoint to run under NAME (instead of the presets)")  # fmt: skip
    sub.add_parser("table")
    ap.add_argument("--out", type=Path, default=OUT, help="the folder of the JSON lines")
    args = ap.parse_args()
    if args.cmd == "table":
        table(args.out)
    else:
        for item in args.policy:
            name, eq, ck = item.partition("=")
            if not eq or not name or not Path(ck).is_file():
                ap.error(f"--policy {item!r}: want NAME=CKPT with an existing checkpoint file")
            EXTRA[name] = Path(ck)
        default = list(PRESETS) if args.cmd == "run" else ["a1_vi_lat20"]
        presets = args.presets or (list(EXTRA) if EXTRA else default)
        a, _, b = getattr(args, "starts", "0-9").partition("-")
        run(presets, args.out, args.cmd == "probe", range(int(a), int(b or a) + 1))
