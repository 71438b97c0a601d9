"""A policy exported to ONNX (:mod:`hiercontrol.deploy.export`), run by onnxruntime.

The file's metadata (``metadata_props``, JSON values) say what the policy was trained with —
law, latency, robot, reference config, observation layout; :func:`read_metadata` decodes them
and refuses what a deployment would misread. No torch needed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hiercontrol.interfaces import Policy
from hiercontrol.policies.observation import OBS_LAYOUT
from hiercontrol.types import JOINT_KINDS, LEG_NAMES


def read_metadata(path: str | Path) -> dict:
    """The metadata of an exported file, JSON-decoded."""
    return _metadata(path, _load(path))


def _load(path: str | Path):
    import onnx

    try:
        return onnx.load(str(path))
    except OSError:
        raise
    except Exception as e:  # protobuf's DecodeError and the like: a truncated or foreign file
        raise ValueError(f"{path}: not an ONNX file ({e})") from e


def _metadata(path: str | Path, model) -> dict:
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
_META_TYPES: dict[str, type | tuple[type, ...]] = {
    "robot": str, "law": str, "obs_dim": int, "action_dim": int, "latency_ms": (int, float),
    "reference": dict, "joint_names": list, "iteration": (int, type(None)),
    "torque_form": (dict, type(None)), "law_outputs": list,
}  # fmt: skip


def _check_metadata(path, meta: dict) -> None:
    """Refuse metadata a deployment would misread: wrong types, a negative or non-finite
    latency, sizes < 1, joint names other than hiercontrol's order."""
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
    """A policy exported by :func:`hiercontrol.deploy.export.export_onnx`, run by onnxruntime
    (no torch needed). It reads the raw ``action``, which hiercontrol's law decodes; the graph's
    law outputs (files from before them have none) are for deployments without hiercontrol."""

    def __init__(self, path: str | Path):
        import onnx.utils
        import onnxruntime as ort

        model = _load(path)
        meta = _metadata(path, model)
        if meta.get("producer") != "hiercontrol":
            raise ValueError(f"{path}: not exported by hiercontrol (no producer metadata)")
        if [tuple(x) for x in meta.get("obs_layout", [])] != [tuple(x) for x in OBS_LAYOUT]:
            raise ValueError(f"{path}: its observation layout differs from this hiercontrol's")
        self.meta = meta
        self.obs_dim, self.action_dim = int(meta["obs_dim"]), int(meta["action_dim"])
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # batch-1 inference: threads cost more than they give
        if [o.name for o in model.graph.output] != ["action"]:
            # onnxruntime computes every output: the law outputs would add a third to each call
            model = onnx.utils.Extractor(model).extract_model(["obs"], ["action"])
        self._sess = ort.InferenceSession(
            model.SerializeToString(), opts, providers=["CPUExecutionProvider"]
        )

    def act(self, obs: np.ndarray) -> np.ndarray:
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim:
            raise ValueError(
                f"OnnxPolicy.act: obs must have shape (N, {self.obs_dim}), got {obs.shape}"
            )
        (out,) = self._sess.run(["action"], {"obs": obs.astype(np.float32, copy=False)})
        return out.astype(np.float64)
