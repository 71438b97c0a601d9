"""``hiercontrol eval grid | velocity`` (Fig. 11, 12) and ``hiercontrol export`` (ONNX)."""

from __future__ import annotations

import sys
from pathlib import Path

from hiercontrol.cli.common import emit


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as e:
        raise ValueError(f"expected comma-separated numbers, got {text!r}") from e


def _common(p, velocities: str, heights: str) -> None:
    p.add_argument("--policy", default="default", help="default | a checkpoint.pt | a .onnx")
    p.add_argument("--law", default="auto", help="auto: the checkpoint's")
    p.add_argument("--latency-ms", type=float, help="default: the checkpoint's")
    p.add_argument("--kp", type=float, help="fixed-pd stiffness (built-in policies)")
    p.add_argument("--kd", type=float, help="fixed-pd damping (built-in policies)")
    p.add_argument("--velocities", default=velocities, help="m/s, comma-separated")
    p.add_argument("--heights", default=heights, help="m, comma-separated")
    p.add_argument("--episodes", type=int, default=10, help="per cell")
    p.add_argument("--length", type=float, default=10.0, help="uneven ground per episode, m")
    p.add_argument("--seed0", type=int, default=10_000, help="first evaluation seed")
    p.add_argument("--workers", type=int, default=1, help="processes")
    p.add_argument("--csv", metavar="FILE.csv", help="write the cells")
    p.add_argument("--plot", metavar="FILE.png", help="draw the figure")
    p.add_argument("--label", help="plot title (default: the policy)")
    p.add_argument("--episodes-json", action="store_true", help="include every episode")
    p.add_argument("--json", action="store_true")


def add(sub) -> None:
    """Register ``hiercontrol eval``."""
    p = sub.add_parser("eval", help="ablations on random uneven ground (Fig. 11, Fig. 12)")
    es = p.add_subparsers(dest="eval", required=True)
    g = es.add_parser("grid", help="Fig. 11: success rate over command velocity x height")
    _common(g, "1.0,1.6,2.2,2.8", "0.02,0.04,0.06,0.08,0.10")
    v = es.add_parser("velocity", help="Fig. 12: achieved vs command velocity at one height")
    _common(v, "1.0,1.5,2.0,2.5,3.0", "0.06")


def main(args) -> int:
    """Run ``hiercontrol eval grid|velocity``."""
    from hiercontrol.evaluation.grid import GridSpec, run_grid, write_csv
    from hiercontrol.evaluation.plots import plot_success, plot_tracking

    spec = GridSpec(
        policy=args.policy,
        law=args.law,
        latency_ms=args.latency_ms,
        velocities=_floats(args.velocities),
        heights=_floats(args.heights),
        episodes=args.episodes,
        length=args.length,
        seed0=args.seed0,
        kp=args.kp,
        kd=args.kd,
    )
    if args.eval == "velocity" and len(spec.heights) != 1:
        raise ValueError(f"eval velocity takes one --heights value, got {spec.heights}")
    res = run_grid(spec, workers=args.workers, progress=sys.stderr.isatty() and not args.json)
    label = args.label or args.policy
    if args.csv:
        res["csv"] = write_csv(res, args.csv)
    if args.plot:
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        if args.eval == "grid":
            res["plot"] = plot_success({label: res["cells"]}, args.plot)
        else:
            res["plot"] = plot_tracking({label: res["cells"]}, args.plot, spec.heights[0])
    if not args.episodes_json:
        res.pop("episode_results")
    if args.json:
        return emit(res, True)
    head = (("cmd_vel", 8), ("height", 7), ("success", 8), ("no fall", 8), ("velocity", 16))
    print(" ".join(f"{k:>{w}}" for k, w in head) + f" {'episodes':>8}")
    for c in res["cells"]:
        vel = f"{c['mean_velocity']:.2f} +- {c['std_velocity']:.2f}"
        print(
            f"{c['cmd_vel']:>8.2f} {c['height']:>7.3f} {c['success_rate']:>8.0%} "
            f"{c['no_fall_rate']:>8.0%} {vel:>16} {c['episodes']:>8}"
        )
    for k in ("csv", "plot"):
        if k in res:
            print(f"{k}: {res[k]}")
    return 0


def add_export(sub) -> None:
    """Register ``hiercontrol export``."""
    p = sub.add_parser("export", help="export a trained policy to ONNX (with metadata)")
    p.add_argument("checkpoint", nargs="?", default="default", help="default | a checkpoint.pt")
    p.add_argument("--out", default="policy.onnx", help="the .onnx file to write")
    p.add_argument("--no-check", action="store_true", help="skip the onnxruntime comparison")
    p.add_argument("--json", action="store_true")


def export(args) -> int:
    """Run ``hiercontrol export``."""
    from hiercontrol.factory import resolve_policy
    from hiercontrol.policies.export import export_onnx

    if not args.out.endswith(".onnx"):
        raise ValueError(f"--out must end in .onnx, got {args.out!r}")
    ckpt = resolve_policy(args.checkpoint)
    if not Path(ckpt).is_file():
        raise ValueError(f"checkpoint {ckpt!r} does not exist")
    return emit(export_onnx(ckpt, args.out, check=not args.no_check), args.json)
