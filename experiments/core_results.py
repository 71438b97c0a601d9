"""Reproduce the numbers of docs/results.md (core library): standing, open-loop trot, reference,
speed. Each row is the `hiercontrol` command shown beside it.

    .venv/bin/python experiments/core_results.py [--no-bench] > /tmp/core_results.md
"""

from __future__ import annotations

from _common import cli as call

RUNS = [
    "run --course flat --policy nominal --law fixed-pd --cmd-vel 0 --duration 10",
    "run --course flat --law variable-impedance --policy baseline-gains --cmd-vel 0 --duration 10",
    "run --course flat --policy nominal --law variable-impedance --cmd-vel 0 --duration 10",
    "run --course flat --policy nominal --law fixed-pd --cmd-vel 0 --duration 10 --no-gravity-ff",
    "run --course flat --policy nominal --law fixed-pd --cmd-vel 0.5 --duration 10",
    "run --course flat --policy nominal --law fixed-pd --cmd-vel 1.0 --duration 10",
    "run --course flat --policy nominal --law fixed-pd --kp 100 --kd 3 --cmd-vel 0.5 --duration 5 "
    "--latency-ms 0",
    "run --course flat --policy nominal --law variable-impedance --cmd-vel 0.5 --duration 10",
    "run --course flat --policy nominal --law variable-impedance --cmd-vel 1.0 --duration 10",
    "run --course flat --policy nominal --robot go1 --law fixed-pd --cmd-vel 0 --duration 10",
]
REFS = [f"reference --cmd-vel {v}" for v in (0.5, 1.0, 2.0, 3.0)]
BENCH = ["bench control --law variable-impedance", "bench control --law fixed-pd"]


def table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def main_(bench: bool = True) -> None:
    rows = []
    for cmd in RUNS:
        r = call(cmd)
        rows.append(
            [
                f"`hiercontrol {cmd}`",
                r["fell"],
                f"{r['sim_time']:.2f}",
                f"{r['distance']:.3f}",
                f"{r['mean_forward_velocity']:.3f}",
                f"{r['min_torso_height']:.3f}",
                f"{r['real_time_factor']:.1f}",
            ]
        )
    print(
        table(
            [
                "command",
                "fell",
                "sim time s",
                "distance m",
                "mean v m/s",
                "min height m",
                "real-time factor",
            ],
            rows,
        )
    )
    print()
    rows = []
    for cmd in REFS:
        r = call(cmd)
        rows.append(
            [
                f"`hiercontrol {cmd}`",
                f"{r['max_joint_velocity']:.2f}",
                f"{r['max_foot_raise']:.4f}",
                f"{r['ik_max_error']:.1e}",
            ]
        )
    print(table(["command", "max joint velocity rad/s", "max foot raise m", "IK error m"], rows))
    print()
    if not bench:
        return
    rows = []
    keys = [
        "tick_median_us",
        "tick_p99_us",
        "policy_inference_median_us",
        "policy_inference_p99_us",
        "physics_step_median_us",
        "tick_to_physics_step_ratio",
        "measure_median_us",
        "controller_step_median_us",
        "controller_policy_step_median_us",
    ]
    for cmd in BENCH:
        r = call(cmd)
        rows.append([f"`hiercontrol {cmd}`"] + [r[k] for k in keys])
    print(table(["command"] + keys, rows))


if __name__ == "__main__":
    import sys

    main_(bench="--no-bench" not in sys.argv)
