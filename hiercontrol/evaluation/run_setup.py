"""What ``hiercontrol run`` does, as a library call: :func:`run` of a :class:`RunSetup`.

The setup names the parts (policy, law, reference, estimator, sensor noise, course or flat
ground, disturbances, model error, video); :func:`run` builds the deployment
(:func:`hiercontrol.deploy.load_deployment`), the estimator, the sensors and the monitors,
runs the course (:func:`~hiercontrol.evaluation.course_run.run_course`) or a flat episode
(:func:`~hiercontrol.evaluation.episode.run_episode`) and returns the command's summary.
Heavy modules load inside :func:`run`, so importing this one stays cheap for the CLI.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the CLI imports this module before it needs the robots
    from hiercontrol.evaluation.realtime import RealtimeConfig
    from hiercontrol.robots.model import TorqueLimits

COURSES = ("paper", "flat", "uneven")

#: ``stuck``: a run that did not fall but moved less than this share of the commanded distance
STUCK_DISTANCE_SHARE = 0.2
#: ... or whose torso was below this share of the reference torso height ...
STUCK_HEIGHT_SHARE = 0.6
#: ... for more than this share of the run
STUCK_TIME_SHARE = 0.5


@dataclass(frozen=True)
class RunSetup:
    """One run of ``hiercontrol run``; the fields are its flags (see ``hiercontrol run -h``).

    ``course``: ``paper`` (Sec. 3.2), ``uneven`` (10 m of random ground ``height`` high) or
    ``flat`` (no course); ``course_config`` (a YAML file) replaces it, ``course_overrides``
    (``course.KEY=VALUE``) edit it. ``cmd_vel`` defaults to 2.2 m/s on a course and 0 on flat
    ground, ``duration`` to the course's time limit (flat: 10 s), ``sensor_noise`` to
    ``default`` with the EKF and ``none`` otherwise. ``pushes``, ``faults`` and ``perturb``
    are the texts of ``--push``, ``--fault`` and ``--perturb``, ``ekf`` that of ``--ekf``
    (EKFConfig fields); ``supervisor`` names the
    safety supervisor (``default`` or ``none``), whose record the summary then holds, and
    ``supervisor_config`` is the text of ``--supervisor-config`` (SupervisorConfig fields).
    ``realtime`` holds the loop to the wall clock with the policy in its own thread
    (:mod:`hiercontrol.evaluation.realtime`, tuned by ``realtime_config``) and adds its
    ``realtime`` record; the fall cause and the estimator's error are left out then, unless
    ``realtime_config.diagnostics``.
    """

    policy: str = "default"
    robot: str | None = None
    law: str = "auto"
    kp: float | None = None
    kd: float | None = None
    reference: str = "auto"
    course: str = "paper"
    course_config: str | None = None
    course_overrides: tuple[str, ...] = ()
    height: float = 0.06
    cmd_vel: float | None = None
    cmd_vy: float = 0.0
    cmd_yaw_rate: float = 0.0
    duration: float | None = None
    seed: int = 0
    latency_ms: float | None = None
    torque_limits: TorqueLimits = "default"
    gravity_feedforward: bool | None = None
    estimator: str = "ground-truth"
    sensor_noise: str | None = None
    pushes: tuple[str, ...] = ()
    faults: tuple[str, ...] = ()
    perturb: str | None = None
    ekf: str | None = None
    supervisor: str = "none"
    supervisor_config: str | None = None
    #: record the run to this file (``.mp4``/``.gif``), with a progress bar or not
    video: str | None = None
    video_progress: bool = False
    #: open MuJoCo's viewer (needs a display)
    viewer: bool = False
    realtime: bool = False
    realtime_config: RealtimeConfig | None = None


@dataclass
class RunOutcome:
    """``summary``: the command's JSON object (without ``versions`` and ``plot``);
    ``course_run``: the :class:`~hiercontrol.evaluation.course_run.CourseRun` on a course
    (for :func:`~hiercontrol.evaluation.course_run.plot_velocity`), else None."""

    summary: dict
    course_run: Any = None

    @property
    def on_course(self) -> bool:
        return self.course_run is not None


def course_config(setup: RunSetup):
    """The setup's :class:`~hiercontrol.terrains.course.CourseConfig`, None on flat ground."""
    cfg = _base_course_config(setup)
    if setup.course_overrides and cfg is None:
        raise ValueError("course.KEY=VALUE overrides need a course (not --course flat)")
    if setup.course_overrides:
        from hiercontrol.overrides import override_model

        cfg = override_model(cfg, list(setup.course_overrides), prefix="course.")
    return cfg


def _base_course_config(setup: RunSetup):
    from hiercontrol.terrains.course import CourseConfig, Segment

    if setup.course_config:
        import yaml

        with open(setup.course_config) as f:
            return CourseConfig.model_validate(yaml.safe_load(f) or {})
    if setup.course == "paper":
        return CourseConfig()
    if setup.course == "uneven":
        return CourseConfig(
            segments=(Segment(kind="uneven", length=10.0, height=setup.height),), seed=setup.seed
        )
    if setup.course != "flat":
        raise ValueError(f"unknown course {setup.course!r}; available: {', '.join(COURSES)}")
    return None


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


def with_stuck(out: dict, cmd_vel: float) -> dict:
    """``out`` with ``stuck`` placed right after ``fell``."""
    flag = stuck(out, cmd_vel)
    items = [(k, v) for k, v in out.items() if k != "stuck"]
    at = next((i + 1 for i, (k, _) in enumerate(items) if k == "fell"), len(items))
    return dict([*items[:at], ("stuck", flag), *items[at:]])


def run(setup: RunSetup) -> RunOutcome:
    """Build the controller of ``setup``, run it on the course or on flat ground, summarise."""
    from hiercontrol.deploy import load_deployment
    from hiercontrol.deploy.compose import policy_sha256
    from hiercontrol.estimators import make_estimator
    from hiercontrol.evaluation.episode import Monitor, run_episode

    course_cfg = course_config(setup)
    on_course = course_cfg is not None
    cmd = setup.cmd_vel if setup.cmd_vel is not None else (2.2 if on_course else 0.0)
    dep = load_deployment(
        setup.policy,
        robot=setup.robot,
        law=setup.law,
        latency_ms=setup.latency_ms,
        gravity_feedforward=setup.gravity_feedforward,
        torque_limits=setup.torque_limits,
        kp=setup.kp,
        kd=setup.kd,
    )
    robot, law, policy, rates = dep.robot, dep.law, dep.policy, dep.rates
    gains = {k: v for k, v in (("kp", setup.kp), ("kd", setup.kd)) if v is not None}
    reference = dep.reference(setup.reference, cmd, setup.cmd_vy)
    ekf = {}
    if setup.ekf:
        if setup.estimator != "ekf":
            raise ValueError("--ekf tunes the EKF: it needs --estimator ekf")
        from hiercontrol.estimators.ekf_config import parse_ekf

        ekf = {"config": parse_ekf(setup.ekf)}
    estimator = make_estimator(setup.estimator, robot, **ekf)
    ekf_config = getattr(estimator, "config", None) if setup.estimator == "ekf" else None
    noise = setup.sensor_noise or ("default" if setup.estimator == "ekf" else "none")
    sensors = None
    if noise != "none":
        from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig

        sensors = SensorModel(SensorNoiseConfig.default())
    from hiercontrol.evaluation.fall_cause import FallCause

    rt_config = None
    if setup.realtime:
        from hiercontrol.evaluation.realtime import RealtimeConfig

        rt_config = setup.realtime_config or RealtimeConfig()
    offline = rt_config is None or rt_config.diagnostics  # the lab's instruments, not a robot's
    monitors: list[Monitor] = [StuckMonitor(float(reference.gait[2]))]
    if offline:
        monitors.append(FallCause())
    if offline and (setup.estimator != "ground-truth" or sensors is not None):
        from hiercontrol.estimators.metrics import EstimatorErrorMonitor

        monitors.append(EstimatorErrorMonitor())
    if on_course:
        from hiercontrol.evaluation.course_run import time_limit

        duration = setup.duration or time_limit(course_cfg, cmd)
    else:
        duration = setup.duration or 10.0
    if setup.video:
        from hiercontrol.evaluation.video import VideoRecorder

        monitors.append(VideoRecorder(setup.video, duration, progress=setup.video_progress))
    if setup.viewer:
        from hiercontrol.evaluation.video import LiveViewer

        monitors.append(LiveViewer())
    from hiercontrol.evaluation.supervision import supervision

    supervisor, watch = supervision(setup.supervisor, robot, setup.supervisor_config)
    monitors += watch

    pacer = None
    if rt_config is not None:
        from hiercontrol.evaluation.realtime import RealtimeRun

        pacer = RealtimeRun(policy, supervisor, duration, rates, rt_config)
        policy, supervisor = pacer.policy, pacer.supervisor  # the monitor keeps the original
    from hiercontrol.sim.faults import Faults, Pushes, parse_fault, parse_push
    from hiercontrol.sim.perturb import parse_perturbation

    pushes = [parse_push(t) for t in setup.pushes]
    faults = [parse_fault(t) for t in setup.faults]
    disturbances = [d for d in (Pushes(pushes), Faults(faults)) if d.summary()]
    perturbation = parse_perturbation(setup.perturb) if setup.perturb else None
    common: dict[str, Any] = dict(seed=setup.seed, rates=rates, sensors=sensors, monitors=monitors,
                  disturbances=disturbances, cmd_vy=setup.cmd_vy,
                  cmd_yaw_rate=setup.cmd_yaw_rate, supervisor=supervisor,
                  pacer=pacer)  # fmt: skip
    course_run = None
    with pacer if pacer is not None else contextlib.nullcontext():
        if on_course:
            from hiercontrol.evaluation.course_run import run_course

            course_run = run_course(robot, estimator, reference, law, policy, cmd, course_cfg,
                                    duration, perturbation=perturbation, **common)  # fmt: skip
            res = course_run.result
        else:
            from hiercontrol.sim.single import Simulation

            sim = Simulation(robot)
            if perturbation is not None:
                perturbation.apply(sim)
            res = run_episode(robot, estimator, reference, law, policy, cmd, duration, sim=sim,
                              **common)  # fmt: skip
    out = {
        "robot": robot.name,
        "law": dep.law_name,
        "policy": setup.policy,
        "policy_sha256": policy_sha256(setup.policy),
        **gains,
        "course": "custom" if setup.course_config else setup.course,
        **({"course_overrides": list(setup.course_overrides)} if setup.course_overrides else {}),
        "reference": type(reference).__name__,
        "estimator": setup.estimator,
        **({"ekf": ekf_config.model_dump()} if ekf_config is not None else {}),
        "sensor_noise": noise,
        "cmd_vel": cmd,
        **({"cmd_vy": setup.cmd_vy} if setup.cmd_vy else {}),
        **({"cmd_yaw_rate": setup.cmd_yaw_rate} if setup.cmd_yaw_rate else {}),
        "latency_ms": dep.latency_ms,
        "seed": setup.seed,
        **({"perturbation": perturbation.label()} if perturbation is not None else {}),
        **({"supervisor_config": setup.supervisor_config} if setup.supervisor_config else {}),
        **res.summary(),
    }
    return RunOutcome(summary=with_stuck(out, cmd), course_run=course_run)
