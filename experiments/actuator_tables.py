"""The actuator A/B's tables (docs/training.md) from ``experiments/actuator_ab.sh eval``.

    .venv/bin/python experiments/actuator_tables.py [docs/results/actuator_ab]

Arms: ``base`` (the shipped default, iteration 750), ``off`` (350 iterations more on the
nominal model), ``on`` (350 more with joint damping, friction loss, armature, motor strength
and contact softness randomised), ``ent0`` (``off`` without the entropy bonus) and
``narrow_ent0`` (``on`` with the contact's time constant narrowed, without the entropy bonus),
``low_ent0`` (``narrow_ent0`` with damping and friction loss at half their range);
an arm without results is left out. Everything through the 1 kHz controller. Prints the targets
(course rates with Wilson intervals, flat ground, the 6 cm cell, 2.5 m/s), the model-error
table at 2.0 m/s, and the course falls (ground truth, damped, EKF) by segment, the state before
them and the first body down. A missing result prints as "-".
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "actuator_ab"
ARMS = (
    "base",
    "off",
    "on",
    "ent0",
    "narrow_ent0",
    "low_ent0",
    "low_ent0_long",
    "lowfric_ent0",
    "noise_ent0",
    "push_low_ent0",
    "push2_low_ent0",
    "focus_ent0",
    "focus_low_ent0",
    "replay_ent0",
)


def arms(out: Path) -> tuple[str, ...]:
    """The arms with results under ``out``."""
    return tuple(a for a in ARMS if (out / a).is_dir())


#: the model-error rows at 2.0 m/s (file suffix, label)
MODEL_ROWS = (
    ("nominal", "nominal"),
    ("joint_damping_1", "damping 1 Nms/rad"),
    ("joint_damping_2", "damping 2"),
    ("frictionloss_0.2", "friction loss 0.2 Nm"),
    ("joint_damping_2_frictionloss_0.2", "damping 2 + friction loss 0.2"),
    ("armature_0.03", "armature 0.03 kg m²"),
    ("solref_timeconst_0.03", "solref time constant 0.03 s"),
    ("solref_timeconst_0.05", "solref time constant 0.05 s"),
)


def _load(path: Path) -> dict | list | None:
    if not path.is_file() or path.stat().st_size == 0:  # not run, or running
        return None
    if path.suffix == ".jsonl":
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return json.loads(path.read_text())


def course_rate(res: dict | None) -> str:
    """ "k/n = r % [lo, hi]" of an ``eval course`` result."""
    if res is None:
        return "-"
    lo, hi = res["interval"]
    return (f"{res['meets_floor']}/{res['n']} = {100 * res['rate']:.0f} % "
            f"[{100 * lo:.0f}, {100 * hi:.0f}]")  # fmt: skip


def grid_cell(res: dict | None) -> dict | None:
    return None if res is None else res["cells"][0]


def flat_text(runs: list | None) -> str:
    if not runs:
        return "-"
    return " / ".join(
        f"{r['mean_forward_velocity']:.2f}" + (" (fell)" if r["fell"] else "") for r in runs
    )


def fast_text(res: dict | None) -> str:
    """The 2.5 m/s course: starts with a mean >= the floor (2.2) and no fall, and the means."""
    if res is None:
        return "-"
    ok = sum(1 for r in res["runs"] if not r["fell"] and r["mean_forward_velocity"] >= res["floor"])
    means = ", ".join(
        f"{r['mean_forward_velocity']:.2f}" + ("f" if r["fell"] else "") for r in res["runs"]
    )
    return f"{ok}/{res['n']} ({means})"


def targets_table(out: Path) -> str:
    rows = [
        "| arm | course, ground truth (50 starts) | course, damping 1 + friction loss 0.1 (20) "
        "| course, EKF (20; >= 1.6 every segment, <= 1.0 m sideways) | flat 1.0 / 2.0 / 2.2 m/s "
        "| 6 cm cell at 2.2 m/s (50) | 2.5 m/s course: mean >= 2.2 (means; f: fell) |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm in arms(out):
        d = out / arm
        cell = grid_cell(_load(d / "cell_2.2_0.06.json"))
        cell_text = "-" if cell is None else (
            f"{round(cell['success_rate'] * cell['episodes'])}/{cell['episodes']}")  # fmt: skip
        rows.append(
            f"| {arm} | {course_rate(_load(d / 'course_gt_100-149.json'))} "
            f"| {course_rate(_load(d / 'course_damped_100-119.json'))} "
            f"| {course_rate(_load(d / 'course_ekf_100-119.json'))} "
            f"| {flat_text(_load(d / 'flat.jsonl'))} | {cell_text} "
            f"| {fast_text(_load(d / 'course_2.5_100-103.json'))} |"
        )
    return "\n".join(rows)


def model_table(out: Path) -> str:
    """Mean velocity over the row's 10 flat episodes at 2.0 m/s (falls of 10)."""
    rows = ["| model (flat, 2.0 m/s, 10 episodes) | " + " | ".join(arms(out)) + " |",
            "|---|" + "---|" * len(arms(out))]  # fmt: skip
    for suffix, label in MODEL_ROWS:
        cells = []
        for arm in arms(out):
            c = grid_cell(_load(out / arm / f"model_2.0_{suffix}.json"))
            if c is None:
                cells.append("-")
                continue
            falls = round((1.0 - c["no_fall_rate"]) * c["episodes"])
            v = "all diverged" if c.get("mean_velocity") is None else f"{c['mean_velocity']:.2f}"
            cells.append(f"{v}" + (f" ({falls} fell)" if falls else ""))
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def falls_table(out: Path, name: str = "course_gt_100-149.json") -> str:
    """Course falls per arm: by segment, and by the state before them (the longest in the
    last 0.3 s) and the first body down."""
    rows = ["| arm | falls | by segment | state before the fall | first body down |",
            "|---|---|---|---|---|"]  # fmt: skip
    for arm in arms(out):
        res = _load(out / arm / name)
        if res is None:
            rows.append(f"| {arm} | - | - | - | - |")
            continue
        falls = [r for r in res["runs"] if r["fell"]]
        seg = Counter(r.get("ended_in") or "?" for r in falls)
        cause = Counter((r.get("fall") or {}).get("cause") or "?" for r in falls)
        body = Counter(_part((r.get("fall") or {}).get("body")) for r in falls)
        rows.append(f"| {arm} | {len(falls)}/{res['n']} | {_counts(seg)} | {_counts(cause)} "
                    f"| {_counts(body)} |")  # fmt: skip
    return "\n".join(rows)


def _part(body: str | None) -> str:
    if not body:
        return "?"
    return body.split("_")[-1] if "_" in body else body  # FL_hip -> hip


def _counts(c: Counter) -> str:
    return ", ".join(f"{k} {v}" for k, v in c.most_common())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=OUT)
    args = ap.parse_args(argv)
    print(targets_table(args.out), end="\n\n")
    print(model_table(args.out), end="\n\n")
    for name, what in (("course_gt_100-149.json", "ground truth, nominal model"),
                       ("course_damped_100-119.json", "damping 1 + friction loss 0.1"),
                       ("course_ekf_100-119.json", "EKF")):  # fmt: skip
        print(f"Course falls ({what}):\n\n{falls_table(args.out, name)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
