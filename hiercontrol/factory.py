"""Build the composed controller's parts from plain names (CLI, examples, tests)."""

from __future__ import annotations

from pathlib import Path

from hiercontrol.assets import default_policy
from hiercontrol.interfaces import JointLaw, Policy, ReferenceGenerator
from hiercontrol.joint_laws import FixedPD, VariableImpedance, make_law
from hiercontrol.policies import MLPPolicy, NominalPolicy
from hiercontrol.policies.nominal import gains_action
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


POLICIES = ("nominal", "baseline-gains", "default")

#: the shipped default policy (variable impedance, 20 ms latency): package data
#: (``hiercontrol/assets``, in the source tree a link to ``trained/a1_vi_lat20``)
DEFAULT_POLICY = default_policy("checkpoint.pt")


def resolve_policy(name: str) -> str:
    """``default`` is :data:`DEFAULT_POLICY`; other names pass through."""
    if name != "default":
        return name
    if not DEFAULT_POLICY.is_file():
        raise ValueError(
            f"the default policy {DEFAULT_POLICY} is missing (package data of hiercontrol.assets)"
        )
    return str(DEFAULT_POLICY)


def checkpoint_meta(path: str | Path) -> dict:
    """What a training checkpoint was trained with: ``law``, ``latency_ms``, ``robot``,
    ``reference`` (TrotConfig fields) and ``iteration``; empty for a plain rsl-rl checkpoint."""
    if Path(path).suffix == ".onnx":
        from hiercontrol.policies.export import read_metadata

        m = read_metadata(path)
        keys = ("law", "latency_ms", "robot", "reference", "iteration")
        return {k: m[k] for k in keys if k in m} if m.get("producer") == "hiercontrol" else {}
    from hiercontrol.training.checkpoint import read

    ckpt = read(path)
    config = ckpt.get("config")
    env = config.get("env") if isinstance(config, dict) else None
    if not env:
        return {}
    return {
        "law": env["law"],
        "latency_ms": env["latency_ms"],
        "robot": env["robot"],
        "reference": env.get("reference", {}),
        "iteration": ckpt.get("iter"),
        "name": ckpt["config"].get("name"),
    }


def make_policy(name: str, law: JointLaw) -> Policy:
    """``nominal`` (action 0), ``baseline-gains``, ``default`` or the path of a checkpoint.

    ``baseline-gains`` is the constant action that gives an eq. 3 law the fixed-PD baseline's
    gains (kp 28, kd 0.7); for the fixed-PD law itself it is the nominal policy.
    """
    if name == "nominal":
        return NominalPolicy(law.action_dim)
    if name == "baseline-gains":
        if isinstance(law, FixedPD):
            return NominalPolicy(law.action_dim)
        if not isinstance(law, VariableImpedance):
            raise ValueError(f"baseline-gains needs an eq. 3 law, not {type(law).__name__}")
        pd = FixedPD(law.torque_limits)
        return NominalPolicy(law.action_dim, action=gains_action(law.scaling, pd.kp, pd.kd))
    path = Path(resolve_policy(name))
    if path.suffix == ".onnx" and path.is_file():
        from hiercontrol.policies.export import OnnxPolicy

        policy = OnnxPolicy(path)
        if policy.action_dim != law.action_dim:
            raise ValueError(
                f"{path}: action_dim {policy.action_dim} does not fit the law's {law.action_dim}"
            )
        return policy
    if not path.is_file():
        raise ValueError(
            f"policy must be one of {', '.join(POLICIES)} or a checkpoint file, got {name!r}"
        )
    return MLPPolicy.from_checkpoint(path, law.action_dim)


__all__ = [
    "DEFAULT_POLICY",
    "POLICIES",
    "REFERENCES",
    "checkpoint_meta",
    "make_law",
    "make_policy",
    "make_reference",
    "resolve_policy",
]
