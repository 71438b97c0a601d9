"""Deployment: the composition root and the exporters.

* :mod:`~hiercontrol.deploy.compose` — the deployed controller's parts from plain names and
  checkpoints (:func:`load_deployment`, :func:`make_policy`, :func:`make_reference`);
* :mod:`~hiercontrol.deploy.export` — the ONNX exporter (the runtime side is
  :class:`hiercontrol.policies.onnx.OnnxPolicy`);
* :mod:`~hiercontrol.deploy.bundle` — the standalone deployment bundle, whose script
  ``deploy_mujoco.py`` (numpy, mujoco, onnxruntime only) lives beside it.

The exporters load onnx and mujoco when called; importing this package loads neither.
"""

from hiercontrol.deploy.compose import (
    BASELINE_GAINS,
    DEFAULT_LAW,
    DEFAULT_POLICY,
    POLICIES,
    REFERENCES,
    Deployment,
    checkpoint_meta,
    load_deployment,
    load_mlp_policy,
    make_policy,
    make_reference,
    resolve_policy,
)
from hiercontrol.joint_laws import make_law

__all__ = [
    "BASELINE_GAINS",
    "DEFAULT_LAW",
    "DEFAULT_POLICY",
    "POLICIES",
    "REFERENCES",
    "Deployment",
    "checkpoint_meta",
    "load_deployment",
    "load_mlp_policy",
    "make_law",
    "make_policy",
    "make_reference",
    "resolve_policy",
]
