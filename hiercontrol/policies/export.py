"""Export a trained policy to ONNX, with what a deployer needs as metadata.

The graph is the deterministic actor: observation normalisation, MLP, clip to [-1, 1]
(input ``obs`` (N, 67), output ``action`` (N, A)). Metadata (``metadata_props``, JSON values):
joint names in the action's order, the law and its constants (eq. 3 scaling or PD gains),
the observation layout, rates and latency, torque limits, the nominal stand pose and the
reference config — so a robot computer needs only onnxruntime and this file.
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

from hiercontrol.controller import Rates
from hiercontrol.interfaces import Policy
from hiercontrol.policies.mlp import MLPPolicy
from hiercontrol.policies.observation import OBS_DIM, OBS_LAYOUT


def _law_meta(law) -> dict:
    from hiercontrol.joint_laws import FixedPD, VariableImpedance

    if isinstance(law, VariableImpedance):
        return {
            "action_layout": "stance(kp^,kd^,tau^ x12), swing(same)",
            **law.scaling.model_dump(),
        }
    if isinstance(law, FixedPD):
        return {"action_layout": "q_offset x12", "kp": law.kp, "kd": law.kd,
                "offset_scale": law.offset_scale}  # fmt: skip
    return {}


def export_onnx(checkpoint: str | Path, out: str | Path, check: bool = True) -> dict:
    """Write ``out`` (atomically) from a ``hiercontrol train`` checkpoint; returns a report.

    With ``check``, onnxruntime runs the file on random observations and the largest
    difference from the torch policy is reported (``max_abs_diff``); above 1e-4 is an error.
    """
    import onnx

    from hiercontrol.evaluation.deploy import load_deployment
    from hiercontrol.references import StandReference

    dep = load_deployment(str(checkpoint))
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
        rates = Rates(latency_s=dep.latency_ms / 1000.0)
        stand = StandReference(dep.robot, dep.reference_config)
        q_stand = stand.query(np.zeros(1), _zero_command()).q[0]
        meta = {
            "producer": "hiercontrol",
            "checkpoint": portable_path(checkpoint),
            "checkpoint_sha256": _sha256(checkpoint),
            "iteration": dep.meta.get("iteration"),
            "robot": dep.meta.get("robot", "a1"),
            "law": dep.law_name,
            "law_params": _law_meta(dep.law),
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
    from hiercontrol.assets import default_policy

    p = Path(path).resolve()
    for kind in ("checkpoint.pt", "policy.onnx"):
        if p == default_policy(kind):
            return f"hiercontrol.assets:{default_policy(kind).parent.name}/{kind}"
    try:
        return p.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _zero_command():
    from hiercontrol.types import Command

    return Command.forward(0.0)


def _check(path: str, policy: MLPPolicy) -> float:
    import onnxruntime as ort

    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    obs = np.random.default_rng(0).normal(size=(64, OBS_DIM)).astype(np.float32)
    (got,) = sess.run(["action"], {"obs": obs})
    want = policy.act(obs.astype(np.float64))
    return float(np.abs(got - want).max())


def read_metadata(path: str | Path) -> dict:
    """The metadata of an exported file, JSON-decoded."""
    import onnx

    try:
        model = onnx.load(str(path))
    except OSError:
        raise
    except Exception as e:  # protobuf's DecodeError and the like: a truncated or foreign file
        raise ValueError(f"{path}: not an ONNX file ({e})") from e
    meta = {}
    for p in model.metadata_props:
        try:
            meta[p.key] = json.loads(p.value)
        except ValueError as e:
            raise ValueError(f"{path}: metadata {p.key!r} is not JSON ({e})") from e
    if meta.get("producer") == "hiercontrol":
        _check_metadata(path, meta)
    return meta


#: metadata fields a deployment reads, and the JSON types they must have
_META_TYPES = {"robot": str, "law": str, "obs_dim": int, "action_dim": int,
               "latency_ms": (int, float), "reference": dict, "joint_names": list,
               "iteration": (int, type(None))}  # fmt: skip


def _check_metadata(path, meta: dict) -> None:
    """Refuse metadata a deployment would misread: wrong types, a negative or non-finite
    latency, sizes < 1, joint names other than hiercontrol's order."""
    from hiercontrol.types import JOINT_KINDS, LEG_NAMES

    for key, kind in _META_TYPES.items():
        v = meta.get(key)
        if key in meta and (not isinstance(v, kind) or (kind is int and isinstance(v, bool))):
            raise ValueError(f"{path}: metadata {key!r} has the wrong type (got {v!r})")
    for key in ("obs_dim", "action_dim"):
        if key in meta and meta[key] < 1:
            raise ValueError(f"{path}: metadata {key!r} must be >= 1 (got {meta[key]!r})")
    lat = meta.get("latency_ms", 0.0)
    if not (np.isfinite(lat) and lat >= 0):
        raise ValueError(f"{path}: metadata 'latency_ms' must be finite and >= 0 (got {lat!r})")
    joints = [f"{g}_{k}_joint" for g in LEG_NAMES for k in JOINT_KINDS]
    if "joint_names" in meta and meta["joint_names"] != joints:
        raise ValueError(
            f"{path}: metadata 'joint_names' {meta['joint_names']} differ from the robot's "
            "joint order"
        )


class OnnxPolicy(Policy):
    """A policy exported by :func:`export_onnx`, run by onnxruntime (no torch needed)."""

    def __init__(self, path: str | Path):
        import onnxruntime as ort

        meta = read_metadata(path)
        if meta.get("producer") != "hiercontrol":
            raise ValueError(f"{path}: not exported by hiercontrol (no producer metadata)")
        if [tuple(x) for x in meta.get("obs_layout", [])] != [tuple(x) for x in OBS_LAYOUT]:
            raise ValueError(f"{path}: its observation layout differs from this hiercontrol's")
        self.meta = meta
        self.obs_dim, self.action_dim = int(meta["obs_dim"]), int(meta["action_dim"])
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # batch-1 inference: threads cost more than they give
        self._sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])

    def act(self, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(
                f"OnnxPolicy.act: obs must have shape (N, {self.obs_dim}), got {obs.shape}"
            )
        (out,) = self._sess.run(["action"], {"obs": obs.astype(np.float32, copy=False)})
        return out.astype(np.float64)
