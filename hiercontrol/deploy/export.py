"""Export a trained policy to ONNX, with what a deployer needs as metadata.

The graph is the deterministic actor: observation normalisation, MLP, clip to [-1, 1]
(input ``obs`` (N, 67), output ``action`` (N, A), float32), then the law's own decode of that
action in float64 (``JointLaw.decode`` and ``JointLaw.form_params`` traced, the one decode of
the library): one more output per parameter its torque form reads (``law_outputs``, each
(N, 2, 12), index 0 stance, 1 swing). Metadata (``metadata_props``, JSON values): joint names in
the action's order, the law and its constants (``JointLaw.metadata()``), its torque form
(``JointLaw.torque_form()``, null where a deployment without hiercontrol cannot run it), the
observation layout, rates and latency, torque limits, the nominal stand pose and the reference
config — so a robot computer needs only onnxruntime and this file
(:class:`hiercontrol.policies.onnx.OnnxPolicy` runs it and reads ``action``; files written
before the law outputs existed have ``action`` alone and run the same).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

from hiercontrol.deploy.compose import Deployment, load_deployment
from hiercontrol.interfaces import JointLaw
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
    _check_torch_decode(dep.law_name, dep.law)
    graph = _PolicyAndLaw(policy, dep.law)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    os.close(fd)
    try:
        try:
            with _quiet_exporter():
                torch.onnx.export(
                    graph,
                    (torch.zeros(1, OBS_DIM),),
                    tmp,
                    input_names=["obs"],
                    output_names=["action", *graph.outputs],
                    dynamic_shapes=({0: torch.export.Dim("batch", min=1, max=65536)},),
                    dynamo=True,
                    external_data=False,
                    verbose=False,
                    custom_translation_table={torch.ops.aten.scalar_tensor.default: _scalar},
                )
        except torch.onnx.errors.OnnxExporterError as e:
            raise ValueError(
                f"{checkpoint}: the policy with the {dep.law_name} law's decode does not "
                f"export to ONNX ({_first_lines(e)})"
            ) from e
        model = onnx.load(tmp)
        meta = _metadata(checkpoint, dep)
        for k, v in meta.items():
            entry = model.metadata_props.add()
            entry.key, entry.value = k, json.dumps(v)
        onnx.save(model, tmp)
        report = {"onnx": str(out), "bytes": os.path.getsize(tmp), "action_dim": meta["action_dim"]}
        if check:
            report["max_abs_diff"], report["law_max_rel_diff"] = _check(tmp, policy, dep.law)
            if report["max_abs_diff"] > 1e-4:
                raise ValueError(f"ONNX output differs from torch by {report['max_abs_diff']}")
            if report["law_max_rel_diff"] > 1e-12:
                raise ValueError(
                    f"the graph's law outputs differ from {type(dep.law).__name__}.decode by "
                    f"{report['law_max_rel_diff']} (relative)"
                )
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
        "torque_form": _form_or_none(dep.law),
        "law_outputs": law_outputs(dep.law),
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


class _PolicyAndLaw(torch.nn.Module):
    """obs -> (action, the law's form parameters): the actor, then the law's decode."""

    def __init__(self, policy: MLPPolicy, law: JointLaw):
        super().__init__()
        self.policy, self.law, self.outputs = policy, law, law_outputs(law)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        action = self.policy(obs)
        # float64, as hiercontrol decodes the float32 action at run time: the same numbers
        params = self.law.form_params(self.law.decode(action.to(torch.float64)))
        return (action, *(params[k] for k in self.outputs))


def _check_torch_decode(name: str, law: JointLaw) -> None:
    """Refuse in one line a law whose decode is not written against the array namespace: the
    exporter would trace numpy calls into constants, or fail pages deep."""
    action = torch.zeros(1, law.action_dim, dtype=torch.float64)
    try:
        out = law.form_params(law.decode(action))
    except Exception as e:  # whatever numpy-only code raises on a tensor
        raise ValueError(f"law {name!r}: its decode does not run on torch tensors, so it cannot "
                         f"be exported ({type(e).__name__}: {_first_lines(e)})") from e  # fmt: skip
    bad = [k for k, v in out.items() if not (torch.is_tensor(v) and v.shape == (1, 2, 12))]
    if bad:
        raise ValueError(f"law {name!r}: decode and form_params of a torch action must give torch "
                         f"tensors (1, 2, 12); {', '.join(bad)} did not")  # fmt: skip


def _first_lines(e: BaseException) -> str:
    """The first line of ``e`` and of its innermost cause (the exporter's messages are pages
    long, their root at the bottom of the chain)."""
    root = e
    while root.__cause__ is not None:
        root = root.__cause__
    lines = [(str(x).strip().splitlines() or [type(x).__name__])[0].rstrip(":")
             for x in ([e] if root is e else [e, root])]  # fmt: skip
    return re.sub(r"\x1b\[[0-9;]*m", "", ": ".join(lines))


def law_outputs(law: JointLaw) -> list[str]:
    """Names of the graph's law outputs, after ``action``: the keys of ``law.form_params``."""
    return list(law.form_params(law.nominal(1)))


def _scalar(s: float, dtype: int = 1, layout: str = "", device: str = "", pin_memory: bool = False):
    """``aten.scalar_tensor`` at its own dtype: onnxscript's makes a float32 constant and casts
    it, so a float64 law constant lost its last digits (FixedPD's kd 0.7 became 0.699999988)."""
    import onnx
    from onnxscript import opset18 as op

    value = np.asarray(s, dtype=onnx.helper.tensor_dtype_to_np_dtype(dtype))
    return op.Constant(value=onnx.numpy_helper.from_array(value))


def torque_form(law: JointLaw) -> dict:
    """The law's torque form (``JointLaw.torque_form``); a ``ValueError`` in one line where a
    deployment without hiercontrol cannot run the law."""
    name, form = type(law).__name__, law.torque_form()
    if form is None:
        raise ValueError(f"{name} has no torque form a deployment without hiercontrol runs "
                         "(JointLaw.torque_form)")  # fmt: skip

    def owner(attr: str) -> type:
        return next(c for c in type(law).__mro__ if attr in vars(c))

    if not issubclass(owner("torque_form"), owner("torque")):
        raise ValueError(f"{name} overrides torque() but not torque_form(): a deployment would "
                         f"run {owner('torque_form').__name__}'s torque law")  # fmt: skip
    return form


def _form_or_none(law: JointLaw) -> dict | None:
    try:
        return torque_form(law)
    except ValueError:
        return None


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


def _check(path: str, policy: MLPPolicy, law: JointLaw) -> tuple[float, float]:
    """(largest difference of the action from torch's, largest relative difference of the law
    outputs from ``law``'s numpy decode of the graph's own action)."""
    import onnxruntime as ort

    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    obs = np.random.default_rng(0).normal(size=(64, OBS_DIM)).astype(np.float32)
    names = law_outputs(law)
    got, *outs = sess.run(["action", *names], {"obs": obs})
    want = policy.act(obs.astype(np.float64))
    params = law.form_params(law.decode(got.astype(np.float64)))
    rel = max(float(np.max(np.abs(o - params[k]) / np.maximum(1.0, np.abs(params[k]))))
              for k, o in zip(names, outs, strict=True))  # fmt: skip
    return float(np.abs(got - want).max()), rel


__all__ = ["export_onnx", "law_outputs", "portable_path", "torque_form"]
