"""``hiercontrol run``: the composed controller on one simulated robot, by default the shipped
policy across the paper's course at 2.2 m/s (the main job)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from hiercontrol.cli.common import emit

COURSES = ("paper", "flat", "uneven")


def add(sub) -> None:
    """Register ``hiercontrol run``."""
    p = sub.add_parser("run", help="run a controller: by default the shipped policy on the course")
    p.add_argument("--robot", help="a1 | go1 (default: the checkpoint's, else a1)")
    p.add_argument(
        "--policy",
        default="default",
        help="default (trained/a1_vi_lat20) | nominal (action 0) | baseline-gains (eq. 3 at "
        "kp 28, kd 0.7) | a checkpoint.pt",
    )
    p.add_argument(
        "--law",
        default="auto",
        help="auto (the checkpoint's; fixed-pd otherwise) | fixed-pd | variable-impedance | "
        "cubic-spring",
    )
    p.add_argument("--kp", type=float, help="fixed-pd stiffness, Nm/rad (default 28)")
    p.add_argument("--kd", type=float, help="fixed-pd damping, Nms/rad (default 0.7)")
    p.add_argument("--reference", default="auto", help="auto (stand at 0 m/s) | trot | stand")
    p.add_argument(
        "--course",
        default="paper",
        choices=COURSES,
        help="paper: Sec. 3.2's course; uneven: 10 m of random ground; flat",
    )
    p.add_argument(
        "--course-config",
        metavar="FILE.yaml",
        help="a CourseConfig (segment list, heights, order) instead of --course",
    )
    p.add_argument("--height", type=float, default=0.06, help="--course uneven: max height, m")
    p.add_argument("--cmd-vel", type=float, help="forward command, m/s (default 2.2; flat: 0)")
    p.add_argument(
        "--duration",
        type=float,
        help="simulated seconds (default: the course's time limit; flat: 10)",
    )
    p.add_argument("--seed", type=int, default=0,
                   help="initial joint perturbation and the course's random ground")  # fmt: skip
    p.add_argument("--latency-ms", type=float, help="default: the checkpoint's, else 20")
    p.add_argument("--torque-limits", default="default", choices=["default", "paper", "urdf"])
    p.add_argument(
        "--no-gravity-ff",
        action="store_true",
        help="the paper's law exactly: no model feed-forward along the reference",
    )
    p.add_argument("--estimator", default="ground-truth", help="ground-truth | ekf")
    p.add_argument(
        "--sensor-noise",
        choices=["none", "default"],
        help="sensor model (default: 'default' with the EKF, 'none' otherwise)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="Fig. 7 velocity plot (course runs; default runs/course_velocity.png)",
    )
    p.add_argument("--no-plot", action="store_true")
    p.add_argument("--video", metavar="FILE.mp4", help="record the run offscreen (EGL)")
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _course_config(args):
    from hiercontrol.sim.course import CourseConfig, Segment

    if args.course_config:
        import yaml

        with open(args.course_config) as f:
            return CourseConfig.model_validate(yaml.safe_load(f) or {})
    if args.course == "paper":
        return CourseConfig()
    if args.course == "uneven":
        return CourseConfig(
            segments=(Segment(kind="uneven", length=10.0, height=args.height),), seed=args.seed
        )
    return None


def main(args) -> int:
    """Run ``hiercontrol run``: build the controller, run it, print or plot the result."""
    if args.video:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo's renderer is imported
    from hiercontrol.estimators import make_estimator
    from hiercontrol.evaluation.deploy import load_deployment
    from hiercontrol.sim.runner import run_episode

    if args.duration is not None and args.duration <= 0:
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    course_cfg = _course_config(args)
    on_course = course_cfg is not None
    cmd = args.cmd_vel if args.cmd_vel is not None else (2.2 if on_course else 0.0)
    dep = load_deployment(
        args.policy,
        robot=args.robot,
        law=args.law,
        latency_ms=args.latency_ms,
        gravity_feedforward=False if args.no_gravity_ff else None,
        torque_limits=args.torque_limits,
        kp=args.kp,
        kd=args.kd,
    )
    robot, law, policy, rates, latency = dep.robot, dep.law, dep.policy, dep.rates, dep.latency_ms
    law_name = dep.law_name
    gains = {k: v for k, v in (("kp", args.kp), ("kd", args.kd)) if v is not None}
    reference = dep.reference(args.reference, cmd)
    estimator = make_estimator(args.estimator, robot)
    noise = args.sensor_noise or ("default" if args.estimator == "ekf" else "none")
    sensors = None
    if noise != "none":
        from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig

        sensors = SensorModel(SensorNoiseConfig.default())
    monitors = []
    if args.estimator != "ground-truth" or sensors is not None:
        from hiercontrol.estimators.metrics import EstimatorErrorMonitor

        monitors.append(EstimatorErrorMonitor())
    if on_course:
        from hiercontrol.evaluation.course_run import time_limit

        duration = args.duration or time_limit(course_cfg, cmd)
    else:
        duration = args.duration or 10.0
    if args.video:
        from hiercontrol.evaluation.video import VideoRecorder

        monitors.append(VideoRecorder(args.video, duration, progress=sys.stderr.isatty()))
    if args.viewer:
        from hiercontrol.evaluation.video import LiveViewer

        monitors.append(LiveViewer())

    run = None
    if on_course:
        from hiercontrol.evaluation.course_run import run_course

        run = run_course(
            robot,
            estimator,
            reference,
            law,
            policy,
            cmd,
            course_cfg,
            duration,
            seed=args.seed,
            rates=rates,
            sensors=sensors,
            monitors=monitors,
        )
        res = run.result
    else:
        res = run_episode(
            robot,
            estimator,
            reference,
            law,
            policy,
            cmd,
            duration,
            seed=args.seed,
            rates=rates,
            sensors=sensors,
            monitors=monitors,
        )
    out = {
        "robot": robot.name,
        "law": law_name,
        "policy": args.policy,
        **gains,
        "course": "custom" if args.course_config else args.course,
        "reference": type(reference).__name__,
        "estimator": args.estimator,
        "sensor_noise": noise,
        "cmd_vel": cmd,
        "latency_ms": latency,
        "seed": args.seed,
        **res.summary(),
    }
    if on_course and not args.no_plot:
        from hiercontrol.evaluation.course_run import plot_velocity

        path = Path(args.plot or "runs/course_velocity.png")
        path.parent.mkdir(parents=True, exist_ok=True)
        out["plot"] = plot_velocity(run, str(path), cmd)
    if args.json or not on_course:
        return emit(out, args.json)
    from hiercontrol.evaluation.course_run import format_table

    head = {k: v for k, v in out.items() if k != "segments"}
    emit(head, False)
    print()
    print(format_table(out))
    return 0
