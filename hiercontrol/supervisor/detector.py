"""The base of the default supervisor's detectors.

Each keeps its own per-env history; :meth:`Detector.check` runs every physics tick and returns
the (N,) mask of envs it finds at fault, or None when none is (the common case, no allocation);
:meth:`Detector.describe` says why for one env, once, when it trips.
"""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import SupervisorInput
from hiercontrol.rates import Rates
from hiercontrol.robots.model import Robot
from hiercontrol.supervisor.config import SupervisorConfig
from hiercontrol.types import Measurement


class Detector:
    """Base: ``name`` is the reason a trip reports."""

    name = "detector"

    def __init__(self, robot: Robot, config: SupervisorConfig):
        self.robot, self.config = robot, config

    def reset(self, meas: Measurement, rates: Rates) -> None:
        """Forget every env's history (episode start)."""
        self.n, self.dt = meas.num_envs, rates.physics_dt
        self.why = [""] * self.n

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        """(N,) bool of the envs at fault this tick, None when none is."""
        raise NotImplementedError

    def describe(self, env: int) -> str:
        """Why ``env`` was last found at fault."""
        return self.why[env]

    def _ticks(self, seconds: float) -> int:
        return max(1, round(seconds / self.dt))


def joint_label(robot: Robot, j: int) -> str:
    """``FR_calf`` for canonical joint ``j``."""
    return robot.joint_names[j].removesuffix("_joint")
