"""The safe mode a supervisor switches an env to: a damped stop, then a crouch to lying.

It reads the encoders alone (the measurement, not the estimate: the estimator may be what
failed) and leaves a joint whose encoder is faulty unpowered: no torque beats one computed
from a wrong reading. Torque per joint: ``kp s (q_target - q) - kd qd`` with

* damping (``damping_s``): ``s = 0``, damping only, as a real quadruped's damping mode;
* crouch (``crouch_s``): ``q_target`` moves from where the joints are to ``lying_pose``
  (smoothstep) while ``s`` ramps from 0 to 1 over ``ramp_s``, so the torque grows from the
  damping's without a step;
* hold (``hold_s``) at the lying pose, then release: ``s`` ramps back to 0 over ``ramp_s`` and
  the robot settles onto its trunk under damping alone (rest).

Lying down touches the ground with more than the feet: :func:`lying_down` is where such a
contact is the safe mode's and not a fall. numpy only: a bundle carries this file (see
:mod:`hiercontrol.supervisor.detector`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .detector import SupervisedRobot
from .schema import ramp_fits

if TYPE_CHECKING:
    from hiercontrol.supervisor.config import SafeModeConfig

PHASES = ("damping", "crouch", "hold", "release", "rest")

#: After the safe mode took over, a body contact is the lying-down it commands, not a fall,
#: while the trunk touches down slower than this (a free fall from standing: 2.4 m/s) ...
LYING_TOUCHDOWN_SPEED = 0.5  # m/s
#: ... and the base is less tilted than this
LYING_TILT_DEG = 30.0


def lying_down(cos_tilt: float, down_speed: float, trunk_touches: bool) -> bool:
    """A tripped robot's body contact is lying down, not a fall: the base is level (``cos_tilt``
    of its z axis from the world's over ``cos(LYING_TILT_DEG)``) and the trunk, if it touches,
    comes down (``down_speed``, m/s) slower than :data:`LYING_TOUCHDOWN_SPEED` (legs and hips
    touching are how a robot lies)."""
    if cos_tilt <= math.cos(math.radians(LYING_TILT_DEG)):
        return False
    return down_speed < LYING_TOUCHDOWN_SPEED or not trunk_touches


class SafeMode:
    """Safe-mode torques for the envs a supervisor has taken over (batched)."""

    def __init__(self, robot: SupervisedRobot, config: SafeModeConfig):
        why = ramp_fits(config.ramp_s, config.crouch_s)  # SafeModeConfig checks it too
        if why is not None:
            raise ValueError(f"safe_mode: {why}")
        pose = np.tile(np.asarray(config.lying_pose, dtype=float), 4)
        outside = (pose < robot.q_lower) | (pose > robot.q_upper)
        if outside.any():
            j = int(np.flatnonzero(outside)[0])
            raise ValueError(
                f"safe_mode.lying_pose: {pose[j]:g} rad is outside {robot.joint_names[j]}'s "
                f"range [{robot.q_lower[j]:.3f}, {robot.q_upper[j]:.3f}]"
            )
        self.config, self.pose, self.limits = config, pose, robot.torque_limits
        c = config
        self._crouch_end = c.damping_s + c.crouch_s
        self._release = self._crouch_end + c.hold_s
        self._ends = np.cumsum([c.damping_s, c.crouch_s, c.hold_s, c.ramp_s])

    def reset(self, num_envs: int) -> None:
        self._q0 = np.zeros((num_envs, 12))  # where the crouch starts

    def phase(self, elapsed: float) -> str:
        """The phase ``elapsed`` s after the take-over."""
        return PHASES[int(np.searchsorted(self._ends, elapsed, side="right"))]

    def stiffness_share(self, elapsed: np.ndarray) -> np.ndarray:
        """(N,) share ``s`` of ``crouch_kp`` at ``elapsed`` s after the take-over."""
        c = self.config
        up = np.clip((elapsed - c.damping_s) / c.ramp_s, 0.0, 1.0)
        down = np.clip((elapsed - self._release) / c.ramp_s, 0.0, 1.0)
        return up * (1.0 - down)

    def torque(
        self, elapsed: np.ndarray, q: np.ndarray, qd: np.ndarray, faulty: np.ndarray
    ) -> np.ndarray:
        """(N, 12) torques ``elapsed`` (N,) s after each env's take-over, from the encoders
        ``q``, ``qd`` (N, 12); ``faulty`` (N, 12) joints get none."""
        c = self.config
        before = elapsed <= c.damping_s  # inclusive: with no damping phase, the trip's tick
        self._q0 = np.where(before[:, None], q, self._q0)
        u = np.clip((elapsed - c.damping_s) / c.crouch_s, 0.0, 1.0)
        u = (u * u * (3.0 - 2.0 * u))[:, None]
        target = self._q0 + u * (self.pose - self._q0)
        kp = c.crouch_kp * self.stiffness_share(elapsed)[:, None]
        tau = kp * (target - q) - c.kd * qd
        tau = np.where(faulty | ~np.isfinite(tau), 0.0, tau)
        return np.minimum(np.maximum(tau, -self.limits), self.limits)
