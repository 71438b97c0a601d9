"""Build the composed controller's parts from plain names (CLI, examples, tests)."""

from __future__ import annotations

from pathlib import Path

from hiercontrol.interfaces import JointLaw, Policy, ReferenceGenerator
from hiercontrol.joint_laws import make_law
from hiercontrol.policies import MLPPolicy, NominalPolicy
from hiercontrol.references import StandReference, TrotConfig, TrotReference
from hiercontrol.robots import Robot

REFERENCES = ("auto", "trot", "stand")


def make_reference(
    robot: Robot, kind: str, cmd_vel: float, config: TrotConfig | None = None
) -> ReferenceGenerator:
    """``auto`` stands still at a zero command and trots otherwise."""
    if kind not in REFERENCES:
        raise ValueError(f"unknown reference {kind!r}; available: {', '.join(REFERENCES)}")
    config = config or TrotConfig()
    if kind == "stand" or (kind == "auto" and cmd_vel == 0.0):
        return StandReference(robot, config)
    return TrotReference(robot, config)


def make_policy(name: str, law: JointLaw) -> Policy:
    """``nominal`` (action 0) or the path of an rsl-rl checkpoint."""
    if name == "nominal":
        return NominalPolicy(law.action_dim)
    path = Path(name)
    if not path.is_file():
        raise ValueError(f"policy must be 'nominal' or an existing checkpoint file, got {name!r}")
    return MLPPolicy.from_checkpoint(path, law.action_dim)


__all__ = ["REFERENCES", "make_law", "make_policy", "make_reference"]
