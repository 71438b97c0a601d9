"""The base of the default supervisor's detectors.

Each keeps its own per-env history; :meth:`Detector.check` runs every physics tick and returns
the (N,) mask of envs it finds at fault, or None when none is (the common case, no allocation);
:meth:`Detector.describe` says why for one env, once, when it trips.

The detectors, the safe mode and :class:`~hiercontrol.supervisor.core.SupervisorCore` run on
numpy and the standard library alone (hiercontrol's types are annotations only, and the modules
import one another relatively): ``hiercontrol export --bundle`` copies these files as they are
into the bundle (:data:`PORTABLE`), whose script runs them without hiercontrol installed. What
they read of the robot is :class:`SupervisedRobot`, of the config its attributes, of a tick
the fields of :class:`~hiercontrol.interfaces.SupervisorInput`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from hiercontrol.interfaces import SupervisorInput
    from hiercontrol.rates import Rates
    from hiercontrol.supervisor.config import SupervisorConfig
    from hiercontrol.types import Measurement

#: the supervisor's modules a bundle carries (numpy and the standard library only)
PORTABLE = ("schema.py", "detector.py", "sensors.py", "detectors.py", "safe_mode.py", "core.py")


class SupervisedRobot(Protocol):
    """What the supervisor reads of the robot (:class:`hiercontrol.robots.Robot` is one; a
    bundle's script builds another from its ``deploy.yaml`` and MuJoCo model)."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def q_lower(self) -> np.ndarray: ...

    @property
    def q_upper(self) -> np.ndarray: ...

    @property
    def torque_limits(self) -> np.ndarray: ...

    @property
    def foot_radius(self) -> float: ...

    def foot_kinematics(self) -> Callable[[np.ndarray], Sequence[np.ndarray]]:
        """A function of the canonical joint angles (12,) to the four foot centres (3,) in the
        base frame, with its own workspace (one per caller)."""
        ...


class Detector:
    """Base: ``name`` is the reason a trip reports."""

    name = "detector"

    def __init__(self, robot: SupervisedRobot, config: SupervisorConfig):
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


#: rad: a faulty joint that stays this close to where its fault showed is held (locked), not
#: loose (a joint locked by its limits rattles at up to 0.7 rad/s within 3 mrad): the safe
#: mode's collapse onto a locked leg strikes the hip where the policy walks on, so the motor
#: and tracking detectors leave it to the policy
STILL = 0.02


def joint_label(robot: SupervisedRobot, j: int) -> str:
    """``FR_calf`` for canonical joint ``j``."""
    return robot.joint_names[j].removesuffix("_joint")
