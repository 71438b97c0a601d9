"""Standing still: every leg in stance at the trot's nominal foot positions."""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import ReferenceGenerator
from hiercontrol.references.config import TrotConfig
from hiercontrol.references.feedforward import balanced_forces, support_torque
from hiercontrol.references.gait import nominal_feet
from hiercontrol.references.ik import LegKinematics
from hiercontrol.robots.model import Robot
from hiercontrol.types import Command, Reference


class StandReference(ReferenceGenerator):
    """Constant pose: feet under the hips at (x_foot0, ±y_foot0), torso at h_torso_ref.

    Ignores the command (a zero-velocity trot of the paper's JTG is a running trot in place
    with 40 % flight; this is the stand). With ``gravity_feedforward`` the legs carry the
    weight in static balance about the centre of mass.
    """

    def __init__(self, robot: Robot, config: TrotConfig | None = None):
        self.config = config or TrotConfig()
        kin = LegKinematics(robot)
        feet = nominal_feet(kin, self.config, robot.foot_radius)[None]
        self.q = kin.ik(feet)
        stance = np.ones((1, 4), bool)
        self.tau_ff: np.ndarray | None = None
        if self.config.gravity_feedforward:
            self.tau_ff = support_torque(kin, self.q, stance, balanced_forces(robot, kin, self.q))

    @property
    def gait(self) -> tuple[float, float, float]:
        """(T, mu, h_torso_ref) of the config (observed by the policy even while standing)."""
        return self.config.gait

    def query(self, t: np.ndarray, command: Command) -> Reference:
        n = t.shape[0]
        if t.shape != (command.num_envs,):
            raise ValueError(
                f"t must have shape ({command.num_envs},) like the command, got {t.shape}"
            )
        return Reference(
            q=np.repeat(self.q, n, axis=0),
            qd=np.zeros((n, 12)),
            stance=np.ones((n, 4), bool),
            phase=np.zeros((n, 4)),
            tau_ff=None if self.tau_ff is None else np.repeat(self.tau_ff, n, axis=0),
        )
