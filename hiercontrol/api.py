"""The public Python API: load, run, evaluate, train and export in one call each.

    import hiercontrol as hc
    dep = hc.load_policy("default")                     # law, latency, reference of the checkpoint
    out = hc.run("default", course="paper")             # the course at 2.2 m/s: a summary dict
    rate = hc.evaluate("default", "course", starts="0-9")
    row = hc.train("a1_vi_lat20", overrides=["env.num_envs=16"], iterations=2, run_dir="runs/x")
    hc.export("default", "policy.onnx")

Each is the library call behind a ``hiercontrol`` command (``run``, ``eval course|grid``,
``train``, ``export``) and returns what that command prints with ``--json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hiercontrol.deploy.compose import Deployment


def load_policy(policy: str = "default", **kwargs: Any) -> Deployment:
    """The deployed controller's parts for ``policy`` (``default``, ``nominal``,
    ``baseline-gains``, a ``checkpoint.pt`` or a ``.onnx``): robot, law, policy, reference
    config and rates, as it was trained; ``kwargs`` go to
    :func:`hiercontrol.deploy.load_deployment` (``law``, ``latency_ms``, ``kp``, ...)."""
    from hiercontrol.deploy.compose import load_deployment

    return load_deployment(policy, **kwargs)


def run(policy: str = "default", **setup: Any) -> dict:
    """``hiercontrol run``: ``setup`` are the fields of
    :class:`hiercontrol.evaluation.run_setup.RunSetup` (``course``, ``cmd_vel``, ``estimator``,
    ``seed``, ``duration``, ``faults``, ``perturb``, ...). Returns the run's summary: mean
    velocity, fall, per-segment table on a course."""
    from hiercontrol.evaluation.run_setup import RunSetup
    from hiercontrol.evaluation.run_setup import run as _run

    known = {f.name for f in fields(RunSetup)}
    bad = sorted(set(setup) - known)
    if bad:
        raise TypeError(f"run(): unknown setting(s) {bad}; known: {', '.join(sorted(known))}")
    return _run(RunSetup(policy=policy, **setup)).summary


def evaluate(policy: str = "default", kind: str = "course", workers: int = 1, **spec: Any) -> dict:
    """``hiercontrol eval course`` (``starts="100-149"``, ``estimator``, ``cmd_vel``,
    ``perturb``, ``floor``) or ``eval grid`` (``velocities``, ``heights``, ``episodes``, ...:
    the fields of :class:`hiercontrol.evaluation.grid.GridSpec`)."""
    if kind == "course":
        from hiercontrol.evaluation.course_eval import (
            FLOOR,
            CourseEval,
            evaluate_course,
            parse_starts,
        )

        starts = spec.pop("starts", "100-149")
        rule = {k: spec.pop(k) for k in ("floor", "lateral_bound", "per_segment") if k in spec}
        setup = {"cmd_vel": 2.2, **spec}
        from hiercontrol.evaluation.run_setup import RunSetup

        cfg = CourseEval(RunSetup(policy=policy, **setup), parse_starts(str(starts)),
                         rule.pop("floor", FLOOR), **rule)  # fmt: skip
        return evaluate_course(cfg, workers)
    if kind == "grid":
        from hiercontrol.evaluation.grid import GridSpec, run_grid

        for key in ("velocities", "heights"):
            if key in spec:
                spec[key] = tuple(float(v) for v in spec[key])
        return run_grid(GridSpec(policy=policy, **spec), workers=workers)
    raise ValueError(f"evaluate(kind={kind!r}): course or grid")


def train(
    config: str | Path = "a1_vi_lat20",
    overrides: Sequence[str] = (),
    run_dir: str | Path | None = None,
    iterations: int | None = None,
    resume: str | Path | None = None,
    progress: bool = False,
) -> dict:
    """``hiercontrol train``: a preset name or YAML file, ``KEY=VALUE`` overrides, into
    ``run_dir`` (default ``runs/<name>/<time>``); returns the last metrics row (``iteration``,
    ``episode_return``, ``curriculum_v_cmd``, ...) with ``run_dir``."""
    from hiercontrol.assets import resolve_config
    from hiercontrol.overrides import override_model
    from hiercontrol.training.config import TrainConfig
    from hiercontrol.training.train import train as _train

    cfg = TrainConfig.from_yaml(resolve_config(str(config)))
    extra = [f"runner.iterations={iterations}"] if iterations is not None else []
    cfg = override_model(cfg, [*overrides, *extra])
    if run_dir is None:
        from hiercontrol.cli.common import new_run_dir

        run_dir = new_run_dir("runs", cfg.name, create=True)
    row = _train(cfg, run_dir, resume=resume, progress=progress)
    return {"run_dir": str(run_dir), **row}


def export(
    policy: str = "default",
    out: str | Path = "policy.onnx",
    bundle: bool = False,
    supervisor: str = "default",
) -> dict:
    """``hiercontrol export``: the ONNX file (with deployment metadata, checked against torch),
    or with ``bundle`` a deployment folder ``out`` (ONNX, deploy.yaml, reference tables,
    MuJoCo model, the standalone ``deploy_mujoco.py`` and, unless ``supervisor="none"``, the
    safety supervisor it runs)."""
    from hiercontrol.deploy.compose import resolve_policy

    ckpt = resolve_policy(policy)
    if bundle:
        from hiercontrol.deploy.bundle import write_bundle

        return write_bundle(ckpt, out, supervisor=supervisor)
    from hiercontrol.deploy.export import export_onnx

    return export_onnx(ckpt, out)


__all__ = ["evaluate", "export", "load_policy", "run", "train"]
