"""``hiercontrol eval grid | velocity | course`` (Fig. 11, 12, the course floor as a rate) and
``hiercontrol export`` (ONNX)."""

from __future__ import annotations

from pathlib import Path

from hiercontrol.cli.common import ESTIMATORS, LAWS, SUPERVISORS, choice, emit, strict_json


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as e:
        raise ValueError(f"expected comma-separated numbers, got {text!r}") from e


def _common(p, velocities: str, heights: str) -> None:
    p.add_argument("--policy", default="default", help="default | a checkpoint.pt | a .onnx")
    p.add_argument("--law", default="auto", type=choice("law", ("auto", *LAWS)),
                   choices=("auto", *LAWS), help="auto: the checkpoint's")  # fmt: skip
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
    r = p.add_argument_group("robustness (docs/robustness.md)")
    r.add_argument(
        "--push",
        action="append",
        default=[],
        metavar="N@T[:DEG[:DUR]]",
        help="a push on the base in every episode (repeatable), as in `run --push`",
    )
    r.add_argument("--push-force", type=float, help="shortcut for one push: N")
    r.add_argument(
        "--push-direction",
        type=float,
        default=0.0,
        help="deg, horizontal: 0 forward (+x), 90 left (+y), 180 backward",
    )
    r.add_argument("--push-time", type=float, default=2.0, help="push onset, s")
    r.add_argument("--push-duration", type=float, default=0.1, help="push duration, s")
    r.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND[=V][:JOINT]@T[+DUR]",
        help="an actuator/sensor fault in every episode (repeatable), as in `run`",
    )
    r.add_argument("--perturb", metavar="FIELD=V[,...]",
                   help="model error: joint_damping, frictionloss, armature, motor_strength, "
                   "solref_timeconst, solref_dampratio, cone, impratio, mass_scale")  # fmt: skip
    _supervisor_args(r, "episode; cells add its trips, false alarms and detection latency")


def _supervisor_args(p, what: str) -> None:
    p.add_argument("--supervisor", default="none", type=choice("supervisor", SUPERVISORS),
                   choices=SUPERVISORS, help=f"the safety supervisor in every {what} (as in "
                   "`run`)")  # fmt: skip
    p.add_argument(
        "--supervisor-config",
        metavar="FIELD=V[,...]",
        help="SupervisorConfig fields, as in `run --supervisor-config`",
    )


def add(sub) -> None:
    """Register ``hiercontrol eval``."""
    p = sub.add_parser("eval", help="ablations on random uneven ground (Fig. 11, Fig. 12)")
    es = p.add_subparsers(dest="eval", required=True)
    g = es.add_parser("grid", help="Fig. 11: success rate over command velocity x height")
    _common(g, "1.0,1.6,2.2,2.8", "0.02,0.04,0.06,0.08,0.10")
    v = es.add_parser("velocity", help="Fig. 12: achieved vs command velocity at one height")
    _common(v, "1.0,1.5,2.0,2.5,3.0", "0.06")
    c = es.add_parser("course", help="the course floor as a rate over many starts")
    c.add_argument("--policy", default="default", help="default | a checkpoint.pt | a .onnx")
    c.add_argument("--starts", default="100-149",
                   help="start seeds (`run --seed`), A-B or N,N,... (default 100-149)")  # fmt: skip
    c.add_argument("--estimator", default="ground-truth", type=choice("estimator", ESTIMATORS),
                   choices=ESTIMATORS)  # fmt: skip
    c.add_argument("--cmd-vel", type=float, default=2.2, help="forward command, m/s")
    c.add_argument("--floor", type=float, default=None, help="m/s (default 1.8)")
    c.add_argument("--per-segment", action="store_true", help="the floor holds in every segment")
    c.add_argument("--lateral-bound", type=float, metavar="M",
                   help="m from the centre line (default: half the course width)")  # fmt: skip
    c.add_argument(
        "--course-config", metavar="FILE.yaml", help="a CourseConfig instead of Sec. 3.2"
    )
    c.add_argument("--perturb", metavar="FIELD=V[,...]", help="model error, as in `run --perturb`")
    c.add_argument("--ekf", metavar="FIELD=V[,...]", help="EKFConfig fields, as in `run --ekf`")
    _supervisor_args(c, "run; the result counts its trips and their reasons")
    c.add_argument("--workers", type=int, default=1, help="processes")
    c.add_argument("--out", metavar="FILE.json", help="also write the result here")
    c.add_argument("--json", action="store_true")


def course(args) -> int:
    """Run ``hiercontrol eval course``."""
    import json

    from hiercontrol.evaluation.course_eval import (
        FLOOR,
        CourseEval,
        evaluate_course,
        parse_starts,
        report,
    )
    from hiercontrol.evaluation.run_setup import RunSetup
    from hiercontrol.versions import versions

    setup = RunSetup(policy=args.policy, estimator=args.estimator, cmd_vel=args.cmd_vel,
                     course_config=args.course_config, perturb=args.perturb,
                     ekf=args.ekf, supervisor=args.supervisor,
                     supervisor_config=args.supervisor_config)  # fmt: skip
    spec = CourseEval(setup, parse_starts(args.starts), args.floor or FLOOR,
                      args.lateral_bound, args.per_segment)  # fmt: skip
    res = evaluate_course(spec, args.workers, progress=True)  # on stderr
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(strict_json({**res, "versions": versions()})) + "\n")
    if args.json:
        return emit(res, True)
    print(report(res))
    return 0


def main(args) -> int:
    """Run ``hiercontrol eval grid|velocity|course``."""
    from hiercontrol.cli.common import check_policy

    check_policy(args.policy)  # a missing file is refused before anything loads
    if args.eval == "course":
        return course(args)
    from hiercontrol.evaluation.grid import GridSpec, run_grid, write_csv
    from hiercontrol.evaluation.plots import plot_success, plot_tracking
    from hiercontrol.sim.faults import Push, parse_fault, parse_push
    from hiercontrol.sim.perturb import parse_perturbation

    pushes = [parse_push(t) for t in args.push]
    if args.push_force is not None:
        pushes.append(
            Push(
                force=args.push_force,
                time=args.push_time,
                direction_deg=args.push_direction,
                duration=args.push_duration,
            )
        )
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
        pushes=tuple(pushes),
        faults=tuple(parse_fault(t) for t in args.fault),
        perturbation=parse_perturbation(args.perturb) if args.perturb else None,
        supervisor=args.supervisor,
        supervisor_config=args.supervisor_config,
    )
    if args.eval == "velocity" and len(spec.heights) != 1:
        raise ValueError(f"eval velocity takes one --heights value, got {spec.heights}")
    res = run_grid(spec, workers=args.workers, progress=True)  # on stderr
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
    head = (("cmd_vel", 8), ("height", 7), ("success", 8), ("no fall", 8), ("diverged", 8),
            ("velocity", 16))  # fmt: skip
    surv = spec.disturbance_window() is not None
    sup = spec.supervisor != "none"
    extra = f" {'up@onset':>8} {'survived':>8}" if surv else ""
    extra += f" {'stopped':>8} {'fell':>8} {'fired':>6} {'false':>6}" if sup else ""
    print(" ".join(f"{k:>{w}}" for k, w in head) + f" {'episodes':>8}" + extra)

    def pct(x):
        return "-" if x is None else f"{x:.0%}"

    for c in res["cells"]:
        vel = "-" if c["mean_velocity"] is None else (
            f"{c['mean_velocity']:.2f} +- {c['std_velocity']:.2f}")  # fmt: skip
        tail = f" {pct(c['up_at_onset_rate']):>8} {pct(c['survival_rate']):>8}" if surv else ""
        if sup:  # the controlled stops, the uncontrolled falls, the trips and false alarms
            o, sv = c["outcomes"], c["supervisor"]
            tail += (f" {pct(o['controlled stop']):>8} {pct(o['uncontrolled fall']):>8}"
                     f" {sv['fired']:>6} {sv['false_alarms']:>6}")  # fmt: skip
        print(
            f"{c['cmd_vel']:>8.2f} {c['height']:>7.3f} {c['success_rate']:>8.0%} "
            f"{c['no_fall_rate']:>8.0%} {c['diverged_rate']:>8.0%} {vel:>16} {c['episodes']:>8}"
            + tail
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
    p.add_argument(
        "--bundle",
        metavar="DIR",
        help="write a deployment bundle instead: policy.onnx, deploy.yaml, reference.npz, "
        "robot.mjb and the standalone deploy_mujoco.py (numpy, mujoco, onnxruntime)",
    )
    p.add_argument("--supervisor", default="default", type=choice("supervisor", SUPERVISORS),
                   choices=SUPERVISORS, help="--bundle: the safety supervisor its script runs "
                   "(default: hiercontrol's, config in deploy.yaml; none: without)")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file or a bundle in DIR")  # fmt: skip
    p.add_argument("--no-check", action="store_true", help="skip the onnxruntime comparison")
    p.add_argument("--json", action="store_true")


def export(args) -> int:
    """Run ``hiercontrol export``."""
    if not args.out.endswith(".onnx"):
        raise ValueError(f"--out must end in .onnx, got {args.out!r}")
    if args.checkpoint != "default" and not Path(args.checkpoint).is_file():
        raise ValueError(f"checkpoint {args.checkpoint!r}: no such file")
    from hiercontrol.deploy import resolve_policy
    from hiercontrol.deploy.export import export_onnx

    ckpt = resolve_policy(args.checkpoint)
    if args.bundle:
        from hiercontrol.deploy.bundle import write_bundle

        if (Path(args.bundle) / "deploy.yaml").exists() and not args.force:
            raise ValueError(f"{args.bundle!r} already holds a bundle; pass --force to replace it")
        rep = write_bundle(ckpt, args.bundle, check=not args.no_check, supervisor=args.supervisor)
        return emit(rep, args.json)
    if Path(args.out).exists() and not args.force:  # one rule for both outputs
        raise ValueError(f"{args.out!r} exists; pass --force to replace it")
    return emit(export_onnx(ckpt, args.out, check=not args.no_check), args.json)
