"""``hiercontrol run``: the composed controller on one simulated robot, by default the shipped
policy across the paper's course at 2.2 m/s (the main job). This file parses the flags; the
run itself is :func:`hiercontrol.evaluation.run_setup.run`."""

from __future__ import annotations

import math
import os
import sys

from hiercontrol.cli.common import (
    ESTIMATORS,
    LAWS,
    REFERENCES,
    ROBOTS,
    SUPERVISORS,
    check_policy,
    choice,
    emit,
    output_file,
)
from hiercontrol.evaluation.run_setup import COURSES, RunSetup


def add(sub) -> None:
    """Register ``hiercontrol run``."""
    p = sub.add_parser("run", help="run a controller: by default the shipped policy on the course")
    p.add_argument(
        "--robot",
        type=choice("robot", ROBOTS),
        choices=ROBOTS,
        help="default: the checkpoint's, else a1",
    )
    p.add_argument(
        "--policy",
        default="default",
        help="default (trained/default) | nominal (action 0) | baseline-gains "
        "(eq. 3 at kp 28, kd 0.7) | a checkpoint.pt | an exported policy.onnx",
    )
    p.add_argument(
        "--law",
        default="auto",
        type=choice("law", ("auto", *LAWS)),
        choices=("auto", *LAWS),
        help="auto: the checkpoint's; fixed-pd otherwise",
    )
    p.add_argument("--kp", type=float, help="fixed-pd stiffness, Nm/rad (default 28)")
    p.add_argument("--kd", type=float, help="fixed-pd damping, Nms/rad (default 0.7)")
    p.add_argument(
        "--reference",
        default="auto",
        type=choice("reference", REFERENCES),
        choices=REFERENCES,
        help="auto: stand at 0 m/s",
    )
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
        "--cmd-vy", type=float, default=0.0, help="sideways command, m/s (within reference.vy_max)"
    )
    p.add_argument(
        "--cmd-yaw-rate",
        type=float,
        default=0.0,
        help="yaw-rate command, rad/s (heading integrated)",
    )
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
    p.add_argument(
        "--estimator",
        default="ground-truth",
        type=choice("estimator", ESTIMATORS),
        choices=ESTIMATORS,
    )
    p.add_argument(
        "--sensor-noise",
        choices=["none", "default"],
        help="sensor model (default: 'default' with the EKF, 'none' otherwise)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="Fig. 7 velocity plot (course runs; default runs/run/<YYYYmmdd-HHMMSS>/"
        "course_velocity.png)",
    )
    p.add_argument("--no-plot", action="store_true")
    p.add_argument("--video", metavar="FILE.mp4", help="record the run offscreen (EGL)")
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when the robot falls or the run diverges (default: exit 0, "
                   "the outcome is in the result)")  # fmt: skip
    p.add_argument("--push", action="append", default=[], metavar="N@T[:DEG[:DUR]]",
                   help="push the base with N newtons from T s, DEG degrees from +x towards +y "
                   "(default 0: forward), for DUR s (default 0.1); repeatable")  # fmt: skip
    p.add_argument("--fault", action="append", default=[], metavar="KIND[=V][:JOINT]@T[+DUR]",
                   help="torque_limit=F (F: a factor 0-1 of the joint's limit) | locked | free "
                   "| encoder_stuck | encoder_dropout "
                   "(on JOINT, e.g. FR_calf) | imu_dropout, from T s for DUR s (default: to "
                   "the end); repeatable (docs/robustness.md)")  # fmt: skip
    p.add_argument(
        "--supervisor",
        default="none",
        type=choice("supervisor", SUPERVISORS),
        choices=SUPERVISORS,
        help="default: watch every tick for sensor, estimator, policy and torque faults and "
        "falls, and stop the robot safely (docs/robustness.md)",
    )
    p.add_argument("--supervisor-config", metavar="FIELD=V[,...]",
                   help="SupervisorConfig fields (safe_mode.FIELD for the safe mode's), e.g. "
                   "tracking_error=0.5,safe_mode.kd=5")  # fmt: skip
    p.add_argument("--realtime-config", metavar="FIELD=V[,...]",
                   help="RealtimeConfig fields for --realtime, e.g. nice=-20,spin_us=200 "
                   "(docs/evaluation.md)")  # fmt: skip
    p.add_argument(
        "--realtime",
        action="store_true",
        help="hold the 1 kHz loop to the wall clock, the policy in its own thread; reports "
        "tick lateness, overruns, late actions (docs/evaluation.md)",
    )
    p.add_argument("--perturb", metavar="FIELD=V[,...]",
                   help="model error, e.g. joint_damping=2,motor_strength=0.8 "
                   "(docs/robustness.md)")  # fmt: skip
    p.add_argument(
        "--ekf",
        metavar="FIELD=V[,...]",
        help="EKFConfig fields, e.g. gyro_calibration_s=1 (docs/estimation.md)",
    )
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="course.KEY=VALUE",
        help="course config overrides, e.g. course.seed=3 course.segments.0.height=0.1",
    )


def _check_args(args) -> None:
    """Bad values and missing files, before anything heavy loads."""
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration must be a finite number > 0 s, got {args.duration}")
    if args.latency_ms is not None and not (
        math.isfinite(args.latency_ms) and args.latency_ms >= 0
    ):
        raise ValueError(f"--latency-ms must be a finite number >= 0, got {args.latency_ms}")
    for flag, v in (("--cmd-vel", args.cmd_vel), ("--cmd-vy", args.cmd_vy),
                    ("--cmd-yaw-rate", args.cmd_yaw_rate)):  # fmt: skip
        if v is not None and not math.isfinite(v):
            raise ValueError(f"{flag} must be a finite number, got {v}")
    check_policy(args.policy)
    if args.course_config and not os.path.isfile(args.course_config):
        raise ValueError(f"--course-config {args.course_config!r}: no such file")
    if args.plot and not args.plot.endswith((".png", ".pdf", ".svg")):
        raise ValueError(f"--plot must end in .png, .pdf or .svg, got {args.plot!r}")
    if args.video and not args.video.endswith((".mp4", ".gif")):
        raise ValueError(f"--video must end in .mp4 or .gif, got {args.video!r}")
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if args.viewer and sys.platform.startswith("linux") and headless:
        raise ValueError(
            "--viewer needs a display (DISPLAY is not set); record the run offscreen with "
            "--video FILE.mp4 instead"
        )


def realtime_config(text: str | None, realtime: bool):
    """``--realtime-config`` as a RealtimeConfig (None without the flag)."""
    if not text:
        return None
    if not realtime:
        raise ValueError("--realtime-config tunes the real-time loop: it needs --realtime")
    from hiercontrol.evaluation.realtime import RealtimeConfig
    from hiercontrol.overrides import override_fields

    return override_fields(RealtimeConfig(), text, "--realtime-config")


def setup_from_args(args) -> RunSetup:
    """The :class:`RunSetup` the parsed flags describe."""
    return RunSetup(
        policy=args.policy,
        robot=args.robot,
        law=args.law,
        kp=args.kp,
        kd=args.kd,
        reference=args.reference,
        course=args.course,
        course_config=args.course_config,
        course_overrides=tuple(getattr(args, "overrides", None) or ()),
        height=args.height,
        cmd_vel=args.cmd_vel,
        cmd_vy=args.cmd_vy,
        cmd_yaw_rate=args.cmd_yaw_rate,
        duration=args.duration,
        seed=args.seed,
        latency_ms=args.latency_ms,
        torque_limits=args.torque_limits,
        gravity_feedforward=False if args.no_gravity_ff else None,
        estimator=args.estimator,
        sensor_noise=args.sensor_noise,
        pushes=tuple(args.push),
        faults=tuple(args.fault),
        perturb=args.perturb,
        ekf=args.ekf,
        supervisor=args.supervisor,
        supervisor_config=args.supervisor_config,
        video=str(output_file(args.video, "run", "run.mp4")) if args.video else None,
        video_progress=sys.stderr.isatty(),
        viewer=args.viewer,
        realtime=args.realtime,
        realtime_config=realtime_config(args.realtime_config, args.realtime),
    )


def main(args) -> int:
    """Run ``hiercontrol run``: build the controller, run it, print or plot the result."""
    _check_args(args)
    if args.video:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo's renderer is imported
    from hiercontrol.evaluation.run_setup import run

    outcome = run(setup_from_args(args))
    out = outcome.summary
    if outcome.on_course and not args.no_plot:
        from hiercontrol.evaluation.course_run import plot_velocity

        path = output_file(args.plot, "run", "course_velocity.png")
        out["plot"] = plot_velocity(outcome.course_run, str(path), out["cmd_vel"])
    failed = args.strict and bool(out.get("fell") or out.get("diverged"))
    if args.json:
        emit(out, True)
        return 1 if failed else 0
    head = {k: v for k, v in out.items() if k not in ("segments", "realtime")}
    emit(head, False)
    if "realtime" in out:
        from hiercontrol.evaluation.realtime import format_summary

        print()
        print(format_summary(out["realtime"]))
    if outcome.on_course:
        from hiercontrol.evaluation.course_run import format_table

        print()
        print(format_table(out))
    return 1 if failed else 0
