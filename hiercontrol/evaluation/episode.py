"""The closed episode loop: the composed controller on one simulated robot, summarised.

Its hooks keep the loop small: a :class:`SensorHook` (noise, bias, delay between the simulator
and the controller, e.g. :class:`hiercontrol.sim.sensors.SensorModel`), :class:`Disturbance` objects
(pushes, faults: :mod:`hiercontrol.sim.faults`) and :class:`Monitor` objects (the course's finish
line, the video recorder, the estimator-error tracker).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.interfaces import (
    JointLaw,
    Policy,
    ReferenceGenerator,
    StateEstimator,
    Supervisor,
)
from hiercontrol.robots import Robot
from hiercontrol.sim.single import Simulation, SimulationDiverged
from hiercontrol.supervisor.safe_mode import LYING_TILT_DEG as LYING_TILT_DEG  # re-exported
from hiercontrol.supervisor.safe_mode import LYING_TOUCHDOWN_SPEED as LYING_TOUCHDOWN_SPEED
from hiercontrol.supervisor.safe_mode import lying_down as _lying
from hiercontrol.types import Command, Measurement


class SensorHook(Protocol):
    """Turns the simulator's measurement into what the robot's sensors report (noise, bias,
    delay). The privileged truth fields pass through unchanged, for ground truth and metrics."""

    def reset(self, seed: int) -> None: ...

    def __call__(self, meas: Measurement) -> Measurement: ...

    # and, for an estimator that calibrates standing (``StateEstimator.calibration_s``):
    # ``standing_gyro(meas, n) -> (N, n, 3)``, n ticks of gyro readings at rest in ``meas``


class Disturbance(Protocol):
    """Acts on the simulated robot (pushes, actuator and sensor faults, see
    :mod:`hiercontrol.sim.faults`): ``apply`` runs before every physics step and returns the
    torques actually applied (it may also set ``sim.data.xfrc_applied`` or the model);
    ``sense`` turns the measurement into what the faulty sensors report."""

    def reset(self, sim: Simulation) -> None: ...

    def apply(self, sim: Simulation, tau: np.ndarray) -> np.ndarray: ...

    def sense(self, sim: Simulation, meas: Measurement) -> Measurement: ...

    def summary(self) -> dict: ...


class Monitor(Protocol):
    """Watches a run: ``step`` is called after every physics step and returns True to end the
    run early (e.g. the course's finish line); ``summary`` adds its entries to the result."""

    def reset(self, sim: Simulation, ctrl: MultiRateController) -> None: ...

    def step(self, sim: Simulation, ctrl: MultiRateController) -> bool: ...

    def summary(self) -> dict: ...


class Pacer(Protocol):
    """Holds the loop to a clock (:class:`hiercontrol.evaluation.realtime.RealtimeRun`):
    ``wait`` before each physics step, ``done`` after the step's work (controller, simulator,
    sensors, monitors); ``reset`` and ``summary`` as a :class:`Monitor`'s."""

    def reset(self, sim: Simulation, ctrl: MultiRateController) -> None: ...

    def wait(self, tick: int) -> None: ...

    def done(self, tick: int) -> None: ...

    def summary(self) -> dict: ...


def _advance(
    sim: Simulation,
    ctrl: MultiRateController,
    meas: Measurement,
    command: Command,
    disturbances: Sequence[Disturbance],
    sensors: SensorHook | None,
) -> Measurement:
    """One physics step of the closed loop; the next measurement the controller sees. Raises
    :class:`SimulationDiverged` before anything reads a state that is not physics."""
    tau = ctrl.step(meas, command)
    for dist_ in disturbances:
        tau = dist_.apply(sim, tau)
    sim.step(tau)
    sim.check_diverged()
    meas = sim.measure()
    if sensors is not None:
        meas = sensors(meas)
    for dist_ in disturbances:
        meas = dist_.sense(sim, meas)
    return meas


@dataclass
class RunResult:
    """Summary of one run; ``mean_forward_velocity`` is the x displacement over the run time.

    A diverged run (``diverged``: the physics blew up, see ``Simulation.divergence``) is an
    outcome, not a number: its ``diverged_step`` (physics steps from the start) and
    ``diverged_reason`` are set, ``fell`` too (it is a termination), and its distance and
    velocity are NaN here and null in :meth:`summary`.
    """

    mean_forward_velocity: float
    distance: float
    fell: bool
    min_torso_height: float
    sim_time: float
    wall_time: float
    real_time_factor: float
    diverged: bool = False
    diverged_step: int | None = None
    diverged_reason: str | None = None
    #: (time, forward velocity) samples at the policy rate, for plots
    trace: list[tuple[float, float]] = field(default_factory=list, repr=False)
    #: entries added by the monitors
    extra: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("trace", "extra")}
        d = {
            k: (None if not np.isfinite(v) else round(v, 6)) if isinstance(v, float) else v
            for k, v in d.items()
        }
        return {**d, **self.extra}


def lying_down(sim: Simulation, supervisor: Supervisor | None) -> bool:
    """The supervisor has taken over, the base is level and the trunk, if it touches, comes
    down slowly (the safe mode's rule, :func:`hiercontrol.supervisor.safe_mode.lying_down`,
    which a bundle's script runs too)."""
    if supervisor is None or not supervisor.tripped[0]:
        return False
    x, y = sim.data.qpos[4:6]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # the body z axis's world z component
    return _lying(cos_tilt, -float(sim.data.qvel[2]), sim.trunk_touches())


def run_episode(
    robot: Robot,
    estimator: StateEstimator,
    reference: ReferenceGenerator,
    law: JointLaw,
    policy: Policy,
    cmd_vel: float,
    duration: float,
    seed: int = 0,
    rates: Rates | None = None,
    sim: Simulation | None = None,
    init_joint_noise: float = 0.02,
    sensors: SensorHook | None = None,
    monitors: Sequence[Monitor] = (),
    base_pos: Sequence[float] | None = None,
    disturbances: Sequence[Disturbance] = (),
    cmd_vy: float = 0.0,
    cmd_yaw_rate: float = 0.0,
    supervisor: Supervisor | None = None,
    pacer: Pacer | None = None,
    after_fall_s: float = 0.0,
) -> RunResult:
    """Stand the robot on the reference pose at t=0 and run the controller for ``duration`` s.

    The command is ``cmd_vel`` forward and ``cmd_vy`` sideways (m/s, heading frame) and
    ``cmd_yaw_rate`` rad/s, whose heading target (``Command.yaw``) is integrated here.

    ``seed`` draws the initial joint perturbation (U[-init_joint_noise, init_joint_noise] rad)
    and seeds ``sensors``, so the same seed gives the same run. The controller sees
    ``sensors(measurement)`` when a sensor model is given. The run stops early when the robot
    falls or a monitor says so. ``base_pos`` (x, y, z) defaults to the origin at the reference
    torso height. ``disturbances`` act on the robot (pushes, faults) between the controller
    and the simulator. Every physics step is checked for divergence before anything reads the
    state (see :class:`RunResult`). A ``supervisor`` watches the controller; once it has
    taken over, a body contact is no fall while the base is level and the trunk touches down
    slowly (:func:`lying_down`): the robot lies down as commanded. A ``pacer`` holds every
    step to its clock (a real-time run) and adds its summary.

    ``after_fall_s``: after a fall (not a divergence) the loop goes on for this long, the
    controller still in charge, for the monitors whose ``after_fall`` is True alone (how the
    robot hits the ground after its first forbidden contact); their summaries are taken at its
    end, the result and every other summary at the fall.
    """
    if duration <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    rates = rates or Rates()
    if rates.physics_hz != 1000:
        raise ValueError(f"the simulator steps at 1000 Hz; rates.physics_hz={rates.physics_hz}")
    rng = np.random.default_rng(seed)
    sim = sim or Simulation(robot)
    command = Command(
        v_xy=np.array([[cmd_vel, cmd_vy]], dtype=float),
        yaw_rate=np.array([cmd_yaw_rate], dtype=float),
        yaw=np.zeros(1),
    )
    ref0 = reference.query(np.zeros(1), command)
    q0 = ref0.q[0] + rng.uniform(-init_joint_noise, init_joint_noise, 12)
    pos0 = np.array([0.0, 0.0, reference.gait[2]] if base_pos is None else base_pos, float)
    meas = sim.reset(q0, pos0)
    if sensors is not None:
        sensors.reset(seed)
        if estimator.calibration_s > 0:
            # the robot at rest stands for the estimator's calibration (the physics is not
            # stepped: it would not move); faults and pushes are timed from the start after it
            standing = getattr(sensors, "standing_gyro", None)
            if standing is None:
                raise ValueError(
                    "the estimator calibrates its gyro standing still (calibration_s "
                    f"{estimator.calibration_s}): the sensor hook needs standing_gyro(meas, n), "
                    "or set the EKF's gyro_calibration_s=0"
                )
            estimator.calibrate(standing(meas, round(estimator.calibration_s * rates.physics_hz)))
        meas = sensors(meas)
    for dist_ in disturbances:
        dist_.reset(sim)
        meas = dist_.sense(sim, meas)
    ctrl = MultiRateController(estimator, reference, law, policy, rates, supervisor)
    ctrl.reset(meas)
    for mon in monitors:
        mon.reset(sim, ctrl)
    if pacer is not None:
        pacer.reset(sim, ctrl)

    steps = round(duration * rates.physics_hz)
    x0 = float(sim.data.qpos[0])
    min_h, fell, diverged = float(sim.data.qpos[2]), False, False
    div_step, div_reason = None, None
    trace: list[tuple[float, float]] = []
    dec = rates.policy_decimation
    wall0 = time.perf_counter()
    t_last = sim.time
    try:
        for i in range(steps):
            if pacer is not None:
                pacer.wait(i)
            if cmd_yaw_rate:
                command.yaw[0] = cmd_yaw_rate * i / rates.physics_hz
            try:  # every step, before anyone reads the state: MuJoCo may have reset it
                meas = _advance(sim, ctrl, meas, command, disturbances, sensors)
            except SimulationDiverged as e:
                diverged = fell = True
                div_step, div_reason = i + 1, e.reason
                break
            t_last = sim.time
            done = False
            for mon in monitors:
                done |= bool(mon.step(sim, ctrl))
            min_h = min(min_h, float(sim.data.qpos[2]))
            if sim.fell() and not lying_down(sim, supervisor):  # a short contact ends it too
                fell = True
            if (i + 1) % dec == 0:
                trace.append((sim.time, float(sim.data.qvel[0])))
            if pacer is not None:
                pacer.done(i)
            if fell or done:
                break
    except BaseException:
        for mon in monitors:  # e.g. a video writer: leave a playable file
            close = getattr(mon, "close", None)
            if close is not None:
                close()
        raise
    wall = time.perf_counter() - wall0
    t = t_last
    dist = float(sim.data.qpos[0]) - x0 if not diverged else float("nan")
    reporters: list[Monitor | Disturbance | Pacer] = [*monitors, *disturbances]
    if pacer is not None:
        reporters.append(pacer)
    extra = {k: v for obj in reporters for k, v in obj.summary().items()}
    followers = [m for m in monitors if getattr(m, "after_fall", False)]
    if fell and not diverged and after_fall_s > 0 and followers:
        for _ in range(round(after_fall_s * rates.physics_hz)):
            if cmd_yaw_rate:
                command.yaw[0] = cmd_yaw_rate * sim.time
            try:
                meas = _advance(sim, ctrl, meas, command, disturbances, sensors)
            except SimulationDiverged:
                break  # the fall is the outcome; what was seen until here stands
            for mon in followers:
                mon.step(sim, ctrl)
        for mon in followers:
            extra.update(mon.summary())
    return RunResult(
        mean_forward_velocity=float("nan") if diverged else (dist / t if t > 0 else 0.0),
        distance=dist,
        fell=fell,
        min_torso_height=min_h,
        sim_time=t,
        wall_time=wall,
        real_time_factor=t / wall if wall > 0 else float("inf"),
        diverged=diverged,
        diverged_step=div_step,
        diverged_reason=div_reason,
        trace=trace,
        extra=extra,
    )
