"""Run the composed controller on one simulated robot and summarise the run."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.interfaces import JointLaw, Policy, ReferenceGenerator, StateEstimator
from hiercontrol.robots import Robot
from hiercontrol.sim.single import Simulation, SimulationDiverged
from hiercontrol.types import Command


@dataclass
class RunResult:
    """Summary of one run; ``mean_forward_velocity`` is the x displacement over the run time."""

    mean_forward_velocity: float
    distance: float
    fell: bool
    min_torso_height: float
    sim_time: float
    wall_time: float
    real_time_factor: float
    diverged: bool = False
    #: (time, forward velocity) samples at the policy rate, for plots
    trace: list[tuple[float, float]] = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "trace"}
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in d.items()}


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
) -> RunResult:
    """Stand the robot on the reference pose at t=0 and run the controller for ``duration`` s.

    ``seed`` draws the initial joint perturbation (U[-init_joint_noise, init_joint_noise] rad),
    so the same seed gives the same run. The run stops early when the robot falls.
    """
    if duration <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    rates = rates or Rates()
    if rates.physics_hz != 1000:
        raise ValueError(f"the simulator steps at 1000 Hz; rates.physics_hz={rates.physics_hz}")
    rng = np.random.default_rng(seed)
    sim = sim or Simulation(robot)
    command = Command.forward(cmd_vel)
    ref0 = reference.query(np.zeros(1), command)
    q0 = ref0.q[0] + rng.uniform(-init_joint_noise, init_joint_noise, 12)
    meas = sim.reset(q0, np.array([0.0, 0.0, reference.gait[2]]))
    ctrl = MultiRateController(estimator, reference, law, policy, rates)
    ctrl.reset(meas)

    steps = round(duration * rates.physics_hz)
    x0 = float(sim.data.qpos[0])
    min_h, fell, diverged = float(sim.data.qpos[2]), False, False
    trace: list[tuple[float, float]] = []
    dec = rates.policy_decimation
    wall0 = time.perf_counter()
    for i in range(steps):
        tau = ctrl.step(meas, command)
        sim.step(tau)
        meas = sim.measure()
        h = float(sim.data.qpos[2])
        min_h = min(min_h, h)
        if sim.fell():  # every step: a short trunk contact still ends the run
            fell = True
        if (i + 1) % dec == 0:
            trace.append((sim.time, float(sim.data.qvel[0])))
            try:
                sim.check_diverged()
            except SimulationDiverged:
                diverged = fell = True
        if fell:
            break
    wall = time.perf_counter() - wall0
    t = sim.time
    dist = float(sim.data.qpos[0]) - x0 if not diverged else float("nan")
    return RunResult(
        mean_forward_velocity=dist / t if t > 0 else 0.0,
        distance=dist,
        fell=fell,
        min_torso_height=min_h,
        sim_time=t,
        wall_time=wall,
        real_time_factor=t / wall if wall > 0 else float("inf"),
        diverged=diverged,
        trace=trace,
    )
