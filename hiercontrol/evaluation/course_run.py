"""Run a composed controller across a course (Sec. 3.2) and score it segment by segment."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.evaluation.episode import (
    Disturbance,
    Monitor,
    Pacer,
    RunResult,
    SensorHook,
    run_episode,
)
from hiercontrol.interfaces import (
    JointLaw,
    Policy,
    ReferenceGenerator,
    StateEstimator,
    Supervisor,
)
from hiercontrol.robots import Robot
from hiercontrol.sim.single import Simulation
from hiercontrol.terrains.course import Course, CourseConfig, build_course


class CourseMonitor:
    """Times the base crossing each segment's start and end; ends the run at the finish line.

    A segment's ``mean_forward_velocity`` is its length over the time between the base
    crossing its start and its end; for a segment the run stopped in (a fall or the time
    limit), the x progress over the time spent in it; null when the run stopped on the very
    step the base entered it (no time inside: the progress over 0 s is no velocity, and over
    the old 1e-9 s floor it read 383837.8 m/s for grid seed 10011). ``passed``: its end was
    crossed and the base stayed on the course meanwhile: its ``max_lateral_offset`` (the
    largest |y| of the base from entering the segment to leaving it, null before entering) at
    most half the course's width.
    """

    def __init__(self, course: Course):
        self.course = course
        self.half_width = course.width / 2

    def reset(self, sim: Simulation, ctrl: MultiRateController) -> None:
        n = len(self.course.spans)
        self.enter: list[float | None] = [None] * n
        self.exit: list[float | None] = [None] * n
        self.seg_abs_y: list[float | None] = [None] * n  # max |y| while in the segment
        self.x = float(sim.data.qpos[0])
        self.t = sim.time
        self.max_abs_y = abs(float(sim.data.qpos[1]))
        self.finished = False

    def step(self, sim: Simulation, ctrl: MultiRateController) -> bool:
        x, t = float(sim.data.qpos[0]), sim.time
        self.x, self.t = x, t
        abs_y = abs(float(sim.data.qpos[1]))
        self.max_abs_y = max(self.max_abs_y, abs_y)
        for i, span in enumerate(self.course.spans):
            if self.enter[i] is None and x >= span.x0:
                self.enter[i] = t
            if self.enter[i] is not None and self.exit[i] is None:  # the leaving step counts
                prev = self.seg_abs_y[i]
                self.seg_abs_y[i] = abs_y if prev is None else max(prev, abs_y)
            if self.exit[i] is None and x >= span.x1:
                self.exit[i] = t
        self.finished = x >= self.course.finish_x
        return self.finished

    def segments(self) -> list[dict]:
        out = []
        for i, span in enumerate(self.course.spans):
            t0, t1, y = self.enter[i], self.exit[i], self.seg_abs_y[i]
            if t0 is None:
                v = None
            elif t1 is not None:
                v = (span.x1 - span.x0) / max(t1 - t0, 1e-9)  # t1 > t0 unless x jumped a span
            elif self.t > t0:
                v = (self.x - span.x0) / (self.t - t0)
            else:  # stopped on the step it entered: nothing measured
                v = None
            out.append(
                {
                    "name": span.name,
                    "kind": span.kind,
                    "x0": round(span.x0, 3),
                    "x1": round(span.x1, 3),
                    "mean_forward_velocity": None if v is None else round(v, 4),
                    # off the course sideways is not through it, though its end was crossed
                    "passed": t1 is not None and y is not None and y <= self.half_width,
                    "t_enter": None if t0 is None else round(t0, 3),
                    "t_exit": None if t1 is None else round(t1, 3),
                    "max_lateral_offset": None if y is None else round(y, 4),
                }
            )
        return out

    def summary(self) -> dict:
        return {
            "finished": self.finished,
            "max_lateral_offset": round(self.max_abs_y, 4),
            "segments": self.segments(),
        }


@dataclass
class CourseRun:
    """A course run's result and the course it ran on."""

    result: RunResult
    course: Course
    config: CourseConfig

    def summary(self) -> dict:
        return self.result.summary()


def time_limit(cfg: CourseConfig, cmd_vel: float) -> float:
    """Default time limit: twice what the command needs to reach the finish, plus 2 s."""
    finish = cfg.total_length - cfg.finish / 2
    return 2.0 + 2.0 * finish / max(cmd_vel, 0.1)


def course_simulation(
    robot: Robot, cfg: CourseConfig, perturbation=None
) -> tuple[Simulation, Course]:
    """A :class:`Simulation` of ``robot`` on the course ``cfg``; ``perturbation`` (a
    :class:`~hiercontrol.sim.perturb.ModelPerturbation`) changes the compiled model."""
    spec = robot.mj_spec()
    course = build_course(spec, cfg)
    sim = Simulation(robot, spec)
    course.write(sim.model)
    if perturbation is not None:
        perturbation.apply(sim)
    return sim, course


def run_course(
    robot: Robot,
    estimator: StateEstimator,
    reference: ReferenceGenerator,
    law: JointLaw,
    policy: Policy,
    cmd_vel: float,
    cfg: CourseConfig | None = None,
    duration: float | None = None,
    seed: int = 0,
    rates: Rates | None = None,
    sensors: SensorHook | None = None,
    monitors: Sequence[Monitor] = (),
    disturbances: Sequence[Disturbance] = (),
    perturbation=None,
    cmd_vy: float = 0.0,
    cmd_yaw_rate: float = 0.0,
    supervisor: Supervisor | None = None,
    pacer: Pacer | None = None,
    after_fall_s: float = 0.0,
) -> CourseRun:
    """Spawn at x = 0 and run until the finish line, a fall or ``duration`` (default:
    :func:`time_limit`). ``monitors`` run beside the course's own (video, estimator error);
    ``disturbances`` (pushes, faults) and ``perturbation`` (model error) act on the robot;
    ``supervisor`` watches the controller, ``pacer`` holds it to a clock and ``after_fall_s``
    follows a fall for some monitors (see :func:`~hiercontrol.evaluation.episode.run_episode`)."""
    cfg = cfg or CourseConfig()
    sim, course = course_simulation(robot, cfg, perturbation)
    mon = CourseMonitor(course)
    res = run_episode(
        robot,
        estimator,
        reference,
        law,
        policy,
        cmd_vel,
        duration if duration is not None else time_limit(cfg, cmd_vel),
        seed=seed,
        rates=rates,
        sim=sim,
        sensors=sensors,
        monitors=[mon, *monitors],
        disturbances=disturbances,
        cmd_vy=cmd_vy,
        cmd_yaw_rate=cmd_yaw_rate,
        supervisor=supervisor,
        pacer=pacer,
        after_fall_s=after_fall_s,
    )
    return CourseRun(res, course, cfg)


def format_table(summary: dict) -> str:
    """The per-segment table and the overall line, for people."""
    rows = [("segment", "mean forward velocity (m/s)", "passed")]
    for s in summary["segments"]:
        v = s["mean_forward_velocity"]
        rows.append((s["name"], "-" if v is None else f"{v:.2f}", "yes" if s["passed"] else "no"))
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = [f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:>{w[2]}}" for r in rows]
    lines.insert(1, "-" * (sum(w) + 4))
    lines.append("-" * (sum(w) + 4))
    if summary.get("diverged"):
        lines.append(
            f"overall: diverged at step {summary['diverged_step']} "
            f"({summary['diverged_reason']}) after {summary['sim_time']:.3f} s: no velocity"
        )
        return "\n".join(lines)
    lines.append(
        f"overall: {summary['mean_forward_velocity']:.2f} m/s over {summary['distance']:.1f} m "
        f"in {summary['sim_time']:.1f} s; fell: {'yes' if summary['fell'] else 'no'}; "
        f"finished: {'yes' if summary['finished'] else 'no'}"
    )
    return "\n".join(lines)


def plot_velocity(run: CourseRun, path: str, cmd_vel: float | None = None) -> str:
    """Fig. 7: forward velocity over time, each segment's time span shaded and labelled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = np.asarray(run.result.trace) if run.result.trace else np.zeros((0, 2))
    fig, ax = plt.subplots(figsize=(9, 3.2))
    colors = [plt.cm.tab10(i) for i in range(10)]
    for i, s in enumerate(run.result.extra.get("segments", [])):
        if s["t_enter"] is None:
            continue
        t1 = s["t_exit"] if s["t_exit"] is not None else run.result.sim_time
        ax.axvspan(s["t_enter"], t1, color=colors[i % 10], alpha=0.15, lw=0)
        ax.text((s["t_enter"] + t1) / 2, 0.02, s["name"], rotation=90, fontsize=7,
                ha="center", va="bottom", transform=ax.get_xaxis_transform())  # fmt: skip
    if len(tr):
        ax.plot(tr[:, 0], tr[:, 1], lw=1.0, color="k", label="forward velocity")
    if cmd_vel is not None:
        ax.axhline(cmd_vel, ls="--", lw=0.8, color="tab:red", label=f"command {cmd_vel} m/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("forward velocity (m/s)")
    ax.set_title(f"course run: mean {run.result.mean_forward_velocity:.2f} m/s")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
