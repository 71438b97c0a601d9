"""A policy with everything it was trained with: law, latency, reference config, rates.

Evaluation, the CLI and the examples build the deployed controller here, so a checkpoint runs
with the law and latency it was trained for unless the caller overrides them on purpose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hiercontrol.controller import Rates
from hiercontrol.factory import (
    checkpoint_meta,
    make_law,
    make_policy,
    make_reference,
    resolve_policy,
)
from hiercontrol.interfaces import JointLaw, Policy, ReferenceGenerator
from hiercontrol.references import TrotConfig
from hiercontrol.robots import Robot, available_robots, load_robot


@dataclass
class Deployment:
    """The parts of a deployed controller except the estimator (which the caller picks)."""

    robot: Robot
    law_name: str
    law: JointLaw
    policy: Policy
    reference_config: TrotConfig
    rates: Rates
    latency_ms: float
    meta: dict

    def reference(self, kind: str, cmd_vel: float, cmd_vy: float = 0.0) -> ReferenceGenerator:
        self.reference_config.check_command(cmd_vel, cmd_vy)
        return make_reference(self.robot, kind, cmd_vel, self.reference_config)


def load_deployment(
    policy: str = "default",
    robot: str | None = None,
    law: str = "auto",
    latency_ms: float | None = None,
    gravity_feedforward: bool | None = None,
    torque_limits: str = "default",
    kp: float | None = None,
    kd: float | None = None,
) -> Deployment:
    """Build the law, policy and reference config for ``policy`` (a name or a checkpoint).

    ``robot`` defaults to the checkpoint's (else a1); another robot than the checkpoint's is an
    error. ``law="auto"`` takes the checkpoint's law (fixed-pd for the built-in policies); an
    explicit law that contradicts the checkpoint is an error. ``latency_ms`` defaults to the
    checkpoint's (else 20), the reference config to the checkpoint's.
    """
    name = resolve_policy(policy)
    meta = checkpoint_meta(name) if Path(name).is_file() else {}
    law_name = meta.get("law", "fixed-pd") if law == "auto" else law
    if meta and law_name != meta["law"]:
        raise ValueError(f"law {law_name!r}: the checkpoint was trained with {meta['law']!r}")
    gains = {k: v for k, v in (("kp", kp), ("kd", kd)) if v is not None}
    if gains and law_name != "fixed-pd":
        raise ValueError("kp/kd set the fixed-pd law's gains; eq. 3 laws take them from the policy")
    if robot is not None and robot not in available_robots():
        raise ValueError(f"unknown robot {robot!r}; available: {', '.join(available_robots())}")
    if meta and robot is not None and robot != meta.get("robot", robot):
        raise ValueError(f"robot {robot!r}: the checkpoint was trained on {meta['robot']!r}")
    rob = load_robot(robot or meta.get("robot", "a1"), torque_limits)
    joint_law = make_law(law_name, rob.torque_limits, **gains)
    fields = dict(meta.get("reference", {}))
    if gravity_feedforward is not None:
        fields["gravity_feedforward"] = gravity_feedforward
    lat = float(latency_ms if latency_ms is not None else meta.get("latency_ms", 20.0))
    return Deployment(
        robot=rob,
        law_name=law_name,
        law=joint_law,
        policy=make_policy(name, joint_law),
        reference_config=TrotConfig(**fields),
        rates=Rates(latency_s=lat / 1000.0),
        latency_ms=lat,
        meta=meta,
    )
