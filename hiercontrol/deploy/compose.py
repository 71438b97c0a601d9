"""The composition root: the deployed controller's parts from plain names and checkpoints.

The CLI, evaluation, the examples and the exporter build the deployed controller here, so a
checkpoint runs with the law, latency and reference config it was trained with unless the
caller overrides them on purpose. Nothing here knows a law by name or type: a law describes
itself (``gain_options``, ``encode_gains``, ``metadata``), so a new law is one file plus one
line in :data:`hiercontrol.joint_laws.LAWS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hiercontrol.assets import default_policy
from hiercontrol.checkpoint import deployment_meta, read
from hiercontrol.interfaces import JointLaw, Policy, ReferenceGenerator
from hiercontrol.joint_laws import LAWS, make_law
from hiercontrol.joint_laws.fixed_pd import BASELINE_KD, BASELINE_KP
from hiercontrol.policies import MLPPolicy, NominalPolicy
from hiercontrol.rates import Rates
from hiercontrol.references import StandReference, TrotConfig, TrotReference
from hiercontrol.robots import Robot, available_robots, load_robot
from hiercontrol.robots.model import TorqueLimits

REFERENCES = ("auto", "trot", "stand")
POLICIES = ("nominal", "baseline-gains", "default")
#: the law of the built-in policies (``nominal``, ``baseline-gains``) under ``law="auto"``
DEFAULT_LAW = "fixed-pd"
#: the fixed-PD baseline's gains, as ``JointLaw.encode_gains`` takes them (``baseline-gains``)
BASELINE_GAINS = {f"{phase}_{k}": v for phase in ("stance", "swing")
                  for k, v in (("kp", BASELINE_KP), ("kd", BASELINE_KD))}  # fmt: skip

#: the shipped default policy (variable impedance, 20 ms latency): package data
#: (``hiercontrol/assets``, in the source tree a link to ``trained/default``)
DEFAULT_POLICY = default_policy("checkpoint.pt")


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


def resolve_policy(name: str) -> str:
    """``default`` is :data:`DEFAULT_POLICY`; other names pass through."""
    if name != "default":
        return name
    if not DEFAULT_POLICY.is_file():
        raise ValueError(
            f"the default policy {DEFAULT_POLICY} is missing (package data of hiercontrol.assets)"
        )
    return str(DEFAULT_POLICY)


def policy_sha256(name: str) -> str | None:
    """The SHA-256 of the file a policy name resolves to (a result names what it evaluated by
    it); None for the built-in policies, which are no file."""
    import hashlib

    path = Path(resolve_policy(name))
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def checkpoint_meta(path: str | Path) -> dict:
    """What a training checkpoint was trained with: ``law``, ``latency_ms``, ``robot``,
    ``reference`` (TrotConfig fields) and ``iteration``; empty for a plain rsl-rl checkpoint."""
    if Path(path).suffix == ".onnx":
        from hiercontrol.policies.onnx import read_metadata

        m = read_metadata(path)
        keys = ("law", "latency_ms", "robot", "reference", "iteration")
        return {k: m[k] for k in keys if k in m} if m.get("producer") == "hiercontrol" else {}
    return deployment_meta(read(path))


def load_mlp_policy(path: str | Path, action_dim: int, **kwargs) -> MLPPolicy:
    """The actor of an rsl-rl ``OnPolicyRunner`` checkpoint file (``model_*.pt``,
    ``checkpoint.pt``); ``kwargs`` go to :class:`MLPPolicy` (``hidden_dims``)."""
    ckpt = read(path)  # a truncated or corrupt file is a ValueError naming it
    return MLPPolicy.from_checkpoint_dict(ckpt, action_dim, source=str(path), **kwargs)


def make_policy(name: str, law: JointLaw) -> Policy:
    """``nominal`` (action 0), ``baseline-gains``, ``default`` or the path of a checkpoint
    (``.pt``) or an export (``.onnx``).

    ``baseline-gains`` is the constant action that gives the law the fixed-PD baseline's gains
    (kp 28, kd 0.7) through its ``encode_gains``; for a law whose gains are fixed (fixed PD
    itself) that is the nominal action.
    """
    if name == "nominal":
        return NominalPolicy(law.action_dim)
    if name == "baseline-gains":
        return NominalPolicy(law.action_dim, action=law.encode_gains(BASELINE_GAINS))
    path = Path(resolve_policy(name))
    if path.suffix == ".onnx" and path.is_file():
        from hiercontrol.policies.onnx import OnnxPolicy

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
    return load_mlp_policy(path, law.action_dim)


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


def _check_gains(law_name: str, gains: dict) -> None:
    """``kp``/``kd`` only for a law that takes them (its ``gain_options``)."""
    law_cls = LAWS.get(law_name)
    options = getattr(law_cls, "gain_options", ())
    if gains and not set(gains) <= set(options):
        owners = [n for n, c in LAWS.items() if set(gains) <= set(getattr(c, "gain_options", ()))]
        raise ValueError(
            f"kp/kd set the {' / '.join(owners) or 'no'} law's gains; the {law_name} law takes "
            "them from the policy"
        )


def load_deployment(
    policy: str = "default",
    robot: str | None = None,
    law: str = "auto",
    latency_ms: float | None = None,
    gravity_feedforward: bool | None = None,
    torque_limits: TorqueLimits = "default",
    kp: float | None = None,
    kd: float | None = None,
) -> Deployment:
    """Build the law, policy and reference config for ``policy`` (a name or a checkpoint).

    ``robot`` defaults to the checkpoint's (else a1); another robot than the checkpoint's is an
    error. ``law="auto"`` takes the checkpoint's law (:data:`DEFAULT_LAW` for the built-in
    policies); an explicit law that contradicts the checkpoint is an error. ``kp``/``kd`` set
    the gains of a law that takes them (``JointLaw.gain_options``). ``latency_ms`` defaults to
    the checkpoint's (else 20), the reference config to the checkpoint's.
    """
    name = resolve_policy(policy)
    meta = checkpoint_meta(name) if Path(name).is_file() else {}
    law_name = meta.get("law", DEFAULT_LAW) if law == "auto" else law
    if meta and law_name != meta["law"]:
        raise ValueError(f"law {law_name!r}: the checkpoint was trained with {meta['law']!r}")
    gains = {k: v for k, v in (("kp", kp), ("kd", kd)) if v is not None}
    _check_gains(law_name, gains)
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
