"""Export a trained policy to ONNX, with what a deployer needs as metadata.

The graph is the deterministic actor: observation normalisation, MLP, clip to [-1, 1]
(input ``obs`` (N, 67), output ``action`` (N, A)). Metadata (``metadata_props``, JSON values):
joint names in the action's order, the law and its constants (``JointLaw.metadata()``),
the observation layout, rates and latency, torque limits, the nominal stand pose and the
reference config — so a robot computer needs only onnxruntime and this file
(:class:`hiercontrol.policies.onnx.OnnxPolicy` runs it).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

from hiercontrol.deploy.compose import Deployment, load_deployment
from hiercontrol.policies.mlp import MLPPolicy
from hiercontrol.policies.observation import OBS_DIM, OBS_LAYOUT
from hiercontrol.references import StandReference
from hiercontrol.types import Command


def export_onnx(
    checkpoint: str | Path, out: str | Path, check: bool = True, dep: Deployment | None = None
) -> dict:
    """Write ``out`` (atomically) from a ``hiercontrol train`` checkpoint; returns a report.

    With ``check``, onnxruntime runs the file on random observations and the largest
    difference from the torch policy is reported (``max_abs_diff``); above 1e-4 is an error.
    ``dep`` is the checkpoint's deployment when the caller has loaded it already.
    """
    import onnx

    dep = dep or load_deployment(str(checkpoint))
    if not isinstance(dep.policy, MLPPolicy):
        raise ValueError(f"{checkpoint}: only checkpoints export to ONNX")
    policy = dep.policy.eval()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with _quiet_exporter():
            torch.onnx.export(
                policy,
                (torch.zeros(1, OBS_DIM),),
                tmp,
                input_names=["obs"],
                output_names=["action"],
                dynamic_shapes=({0: torch.export.Dim("batch", min=1, max=65536)},),
                dynamo=True,
                external_data=False,
                verbose=False,
            )
        model = onnx.load(tmp)
        meta = _metadata(checkpoint, dep)
        for k, v in meta.items():
            entry = model.metadata_props.add()
            entry.key, entry.value = k, json.dumps(v)
        onnx.save(model, tmp)
        report = {"onnx": str(out), "bytes": os.path.getsize(tmp), "action_dim": meta["action_dim"]}
        if check:
            report["max_abs_diff"] = _check(tmp, policy)
            if report["max_abs_diff"] > 1e-4:
                raise ValueError(f"ONNX output differs from torch by {report['max_abs_diff']}")
        os.chmod(tmp, 0o644)  # mkstemp made it private; the export is a plain file
        os.replace(tmp, out)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return report


def _metadata(checkpoint: str | Path, dep: Deployment) -> dict:
    rates = dep.rates
    stand = StandReference(dep.robot, dep.reference_config)
    q_stand = stand.query(np.zeros(1), Command.forward(0.0)).q[0]
    return {
        "producer": "hiercontrol",
        "checkpoint": portable_path(checkpoint),
        "checkpoint_sha256": _sha256(checkpoint),
        "iteration": dep.meta.get("iteration"),
        "robot": dep.meta.get("robot", "a1"),
        "law": dep.law_name,
        "law_params": dep.law.metadata(),
        "joint_names": list(dep.robot.joint_names),
        "obs_dim": OBS_DIM,
        "action_dim": dep.law.action_dim,
        "obs_layout": [list(x) for x in OBS_LAYOUT],
        "policy_hz": rates.policy_hz,
        "control_hz": rates.control_hz,
        "latency_ms": dep.latency_ms,
        "torque_limits": [float(x) for x in dep.robot.torque_limits],
        "default_joint_pos": [round(float(x), 6) for x in q_stand],
        "reference": dep.reference_config.model_dump(),
    }


@contextlib.contextmanager
def _quiet_exporter():
    """Silence the exporter's third-party noise (torchvision ops it skips, torch's own
    deprecation warnings); errors still raise."""
    names = ("torch.onnx._internal.exporter._registration", "torch.onnx", "torch.export")
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    try:
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", UserWarning)
            yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def portable_path(path: str | Path) -> str:
    """How the metadata names a file: never an absolute path of this machine. The packaged
    default policy is ``hiercontrol.assets:<file>``; a file under the working directory is
    relative to it; any other file is its name alone (the SHA-256 identifies it)."""
    from hiercontrol.assets import POLICY_DIR, default_policy

    p = Path(path).resolve()
    for kind in ("checkpoint.pt", "policy.onnx"):
        if p == default_policy(kind):
            # the package's name for it: in the checkout the folder is a link to another name
            return f"hiercontrol.assets:{POLICY_DIR}/{kind}"
    try:
        return p.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _check(path: str, policy: MLPPolicy) -> float:
    import onnxruntime as ort

    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    obs = np.random.default_rng(0).normal(size=(64, OBS_DIM)).astype(np.float32)
    (got,) = sess.run(["action"], {"obs": obs})
    want = policy.act(obs.astype(np.float64))
    return float(np.abs(got - want).max())


__all__ = ["export_onnx", "portable_path"]
