"""The default safety supervisor: :class:`~hiercontrol.supervisor.core.SupervisorCore` (the
detectors and the safe mode, numpy only, the code a bundle runs) under hiercontrol's
:class:`~hiercontrol.interfaces.Supervisor` contract."""

from __future__ import annotations

from hiercontrol.interfaces import Supervisor
from hiercontrol.robots.model import Robot
from hiercontrol.supervisor.config import SupervisorConfig
from hiercontrol.supervisor.core import SupervisorCore
from hiercontrol.types import Command


class DefaultSupervisor(SupervisorCore, Supervisor):
    """Trips an env on the first detector that fires (in
    :data:`~hiercontrol.supervisor.detectors.DETECTORS` order), logs the reason with its tick
    and runs the safe mode on it until :meth:`reset`.

    The law's torques pass through untouched (the same array) while no env is tripped.
    """

    def __init__(self, robot: Robot, config: SupervisorConfig | None = None):
        super().__init__(robot, config or SupervisorConfig())

    def command(self, command: Command) -> Command:
        scale = self.command_scale()
        if scale is None:
            return command
        return Command(v_xy=command.v_xy * scale[:, None], yaw_rate=command.yaw_rate * scale,
                       yaw=command.yaw)  # fmt: skip
