"""Safety supervision of the controller: detectors that trip an env and a safe mode that stops
it (:class:`DefaultSupervisor`); the contract is :class:`hiercontrol.interfaces.Supervisor`."""

from __future__ import annotations

from hiercontrol.interfaces import Supervisor
from hiercontrol.robots.model import Robot
from hiercontrol.supervisor.config import SafeModeConfig, SupervisorConfig
from hiercontrol.supervisor.default import DefaultSupervisor

#: names :func:`make_supervisor` accepts
SUPERVISORS = ("default", "none")


def make_supervisor(
    name: str, robot: Robot, config: SupervisorConfig | None = None
) -> Supervisor | None:
    """The supervisor named ``name`` (the CLI's ``--supervisor``): ``default`` or ``none``."""
    if name == "none":
        return None
    if name == "default":
        return DefaultSupervisor(robot, config)
    raise ValueError(f"unknown supervisor {name!r}; available: {', '.join(SUPERVISORS)}")


__all__ = ["SUPERVISORS", "DefaultSupervisor", "SafeModeConfig", "SupervisorConfig",
           "make_supervisor"]  # fmt: skip
