"""``hiercontrol run``: the composed controller on one simulated robot, by default the shipped
policy across the paper's course at 2.2 m/s (the main job)."""

from __future__ import annotations

import math
import os
import sys

from hiercontrol.cli.common import (
    ESTIMATORS,
    LAWS,
    REFERENCES,
    ROBOTS,
    check_policy,
    choice,
    emit,
    output_file,
)

COURSES = ("paper", "flat", "uneven")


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
        help="default (trained/a1_vi_lat20) | nominal (action 0) | baseline-gains (eq. 3 at "
        "kp 28, kd 0.7) | a checkpoint.pt",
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
    p.add_argument("--push", action="append", default=[], metavar="N@T[:DEG[:DUR]]",
                   help="push the base with N newtons from T s, DEG degrees from +x towards +y "
                   "(default 0: forward), for DUR s (default 0.1); repeatable")  # fmt: skip
    p.add_argument("--fault", action="append", default=[], metavar="KIND[=V][:JOINT]@T[+DUR]",
                   help="torque_limit=F | locked | free | encoder_stuck | encoder_dropout "
                   "(on JOINT, e.g. FR_calf) | imu_dropout, from T s for DUR s (default: to "
                   "the end); repeatable (docs/robustness.md)")  # fmt: skip
    p.add_argument("--perturb", metavar="FIELD=V[,...]",
                   help="model error, e.g. joint_damping=2,motor_strength=0.8 "
                   "(docs/robustness.md)")  # fmt: skip
    p.add_argument(
        "overrides",
        nargs="*",
        metavar="course.KEY=VALUE",
        help="course config overrides, e.g. course.seed=3 course.segments.0.height=0.1",
    )


def _course_config(args):
    cfg = _base_course_config(args)
    overrides = getattr(args, "overrides", None) or []
    if overrides and cfg is None:
        raise ValueError("course.KEY=VALUE overrides need a course (not --course flat)")
    if overrides:
        from hiercontrol.overrides import override_model

        cfg = override_model(cfg, overrides, prefix="course.")
    return cfg


def _base_course_config(args):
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


#: ``stuck``: a run that did not fall but moved less than this share of the commanded distance
STUCK_DISTANCE_SHARE = 0.2
#: ... or whose torso was below this share of the reference torso height ...
STUCK_HEIGHT_SHARE = 0.6
#: ... for more than this share of the run
STUCK_TIME_SHARE = 0.5


class StuckMonitor:
    """Watches the torso height for the ``stuck`` flag (see :func:`stuck`)."""

    def __init__(self, torso_ref: float):
        self.low_h, self.low, self.n = STUCK_HEIGHT_SHARE * torso_ref, 0, 0

    def reset(self, sim, ctrl) -> None:
        self.low = self.n = 0

    def step(self, sim, ctrl) -> bool:
        self.n += 1
        self.low += bool(sim.data.qpos[2] < self.low_h)
        return False

    def summary(self) -> dict:
        return {"low_torso_share": round(self.low / max(self.n, 1), 4)}


def stuck(summary: dict, cmd_vel: float) -> bool:
    """Did not fall, yet made no progress: moved less than 20 % of the commanded distance
    (``cmd_vel`` x time, when the command is > 0), or spent more than half the run with the
    torso below 60 % of the reference torso height (sitting or lying)."""
    if summary.get("fell") or summary.get("diverged"):
        return False
    dist, t = summary.get("distance"), summary.get("sim_time") or 0.0
    slow = cmd_vel > 0 and dist is not None and dist < STUCK_DISTANCE_SHARE * cmd_vel * t
    return bool(slow or summary.get("low_torso_share", 0.0) > STUCK_TIME_SHARE)


def _with_stuck(out: dict, cmd_vel: float) -> dict:
    """``out`` with ``stuck`` placed right after ``fell``."""
    flag = stuck(out, cmd_vel)
    items = [(k, v) for k, v in out.items() if k != "stuck"]
    at = next((i + 1 for i, (k, _) in enumerate(items) if k == "fell"), len(items))
    return dict([*items[:at], ("stuck", flag), *items[at:]])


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


def main(args) -> int:
    """Run ``hiercontrol run``: build the controller, run it, print or plot the result."""
    _check_args(args)
    if args.video:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo's renderer is imported
    from hiercontrol.estimators import make_estimator
    from hiercontrol.evaluation.deploy import load_deployment
    from hiercontrol.sim.runner import run_episode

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
    reference = dep.reference(args.reference, cmd, args.cmd_vy)
    estimator = make_estimator(args.estimator, robot)
    noise = args.sensor_noise or ("default" if args.estimator == "ekf" else "none")
    sensors = None
    if noise != "none":
        from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig

        sensors = SensorModel(SensorNoiseConfig.default())
    monitors = [StuckMonitor(float(reference.gait[2]))]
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

        video = str(output_file(args.video, "run", "run.mp4"))
        monitors.append(VideoRecorder(video, duration, progress=sys.stderr.isatty()))
    if args.viewer:
        from hiercontrol.evaluation.video import LiveViewer

        monitors.append(LiveViewer())

    from hiercontrol.sim.faults import Faults, Pushes, parse_fault, parse_push
    from hiercontrol.sim.perturb import parse_perturbation

    pushes = [parse_push(t) for t in args.push]
    faults = [parse_fault(t) for t in args.fault]
    disturbances = [d for d in (Pushes(pushes), Faults(faults)) if d.summary()]
    perturbation = parse_perturbation(args.perturb) if args.perturb else None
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
            disturbances=disturbances,
            perturbation=perturbation,
            cmd_vy=args.cmd_vy,
            cmd_yaw_rate=args.cmd_yaw_rate,
        )
        res = run.result
    else:
        from hiercontrol.sim.single import Simulation

        sim = Simulation(robot)
        if perturbation is not None:
            perturbation.apply(sim)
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
            sim=sim,
            sensors=sensors,
            monitors=monitors,
            disturbances=disturbances,
            cmd_vy=args.cmd_vy,
            cmd_yaw_rate=args.cmd_yaw_rate,
        )
    out = {
        "robot": robot.name,
        "law": law_name,
        "policy": args.policy,
        **gains,
        "course": "custom" if args.course_config else args.course,
        **({"course_overrides": list(args.overrides)} if getattr(args, "overrides", None) else {}),
        "reference": type(reference).__name__,
        "estimator": args.estimator,
        "sensor_noise": noise,
        "cmd_vel": cmd,
        **({"cmd_vy": args.cmd_vy} if args.cmd_vy else {}),
        **({"cmd_yaw_rate": args.cmd_yaw_rate} if args.cmd_yaw_rate else {}),
        "latency_ms": latency,
        "seed": args.seed,
        **({"perturbation": perturbation.label()} if perturbation is not None else {}),
        **res.summary(),
    }
    out = _with_stuck(out, cmd)
    if on_course and not args.no_plot:
        from hiercontrol.evaluation.course_run import plot_velocity

        path = output_file(args.plot, "run", "course_velocity.png")
        out["plot"] = plot_velocity(run, str(path), cmd)
    if args.json or not on_course:
        return emit(out, args.json)
    from hiercontrol.evaluation.course_run import format_table

    head = {k: v for k, v in out.items() if k != "segments"}
    emit(head, False)
    print()
    print(format_table(out))
    return 0
