"""A deployment bundle: what a robot computer needs to run a policy without hiercontrol.

``hiercontrol export [CKPT] --bundle DIR`` writes

* ``policy.onnx`` — the actor (:func:`hiercontrol.deploy.export.export_onnx`, with metadata);
* ``deploy.yaml`` — joint order, the law and its constants, its torque form and the graph's law
  outputs, rates, latency, torque limits, the stand pose, gait constants, the observation
  layout and the MuJoCo names the script reads (written as JSON, which is YAML too, so the
  script parses it with the standard library);
* ``reference.npz`` — the reference per control tick over one gait period for each forward
  command of the reference grid (``trot_*``), and the stand pose (``stand_*``);
* ``robot.mjb`` — the compiled MuJoCo model the evaluation runs (free base, floor, sensors,
  motors; MuJoCo's binary format, for the MuJoCo version in ``deploy.yaml``);
* ``deploy_mujoco.py`` — a standalone loop (numpy, mujoco, onnxruntime only): the 1 kHz torque
  form and the 50 Hz policy with the latency, on ``robot.mjb``
  (``hiercontrol/deploy/deploy_mujoco.py``, copied as it is);
* ``hiercontrol_supervisor/`` — the safety supervisor the script runs (unless exported with
  ``supervisor="none"``): hiercontrol's own detectors, safe mode and their logic, the files of
  ``hiercontrol/supervisor/`` named in :data:`~hiercontrol.supervisor.detector.PORTABLE` copied
  as they are (numpy only, relative imports), with ``config.schema.json``
  (``SupervisorConfig.model_json_schema()``, the ranges the script checks the config against).
  ``deploy.yaml``'s ``supervisor`` holds the config (``SupervisorConfig``, every field, with
  its ``schema_version``), the code's folder and each file's SHA-256.

The law's decode is in the ONNX graph, so a law deploys when its torque form is one the script
runs (``TORQUE_FORMS``); any other law is refused before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hiercontrol.supervisor import SupervisorConfig

SCRIPT = "deploy_mujoco.py"


def _tables(dep, control_hz: int) -> dict[str, np.ndarray]:
    """The reference the deployed controller queries, tick by tick over one period."""
    from hiercontrol.references import StandReference, TrotReference
    from hiercontrol.types import Command

    cfg = dep.reference_config
    period = cfg.gait[0]
    ticks = round(period * control_hz)
    if abs(ticks - period * control_hz) > 1e-9:
        raise ValueError(f"gait period {period} s is not a whole number of control ticks")
    trot = TrotReference(dep.robot, cfg)
    vx = np.asarray(trot.vx_grid, float)
    q, qd = np.zeros((vx.size, ticks, 12)), np.zeros((vx.size, ticks, 12))
    tau, stance = np.zeros((vx.size, ticks, 12)), np.zeros((vx.size, ticks, 4), bool)
    for m, v in enumerate(vx):
        cmd = Command.forward(float(v))
        for k in range(ticks):
            r = trot.query(np.array([k / control_hz]), cmd)
            q[m, k], qd[m, k], stance[m, k] = r.q[0], r.qd[0], r.stance[0]
            if r.tau_ff is not None:
                tau[m, k] = r.tau_ff[0]
    stand = StandReference(dep.robot, cfg).query(np.zeros(1), Command.forward(0.0))
    return {
        "trot_vx": vx,
        "trot_q": q,
        "trot_qd": qd,
        "trot_tau_ff": tau,
        "trot_stance": stance,
        "stand_q": stand.q[0],
        "stand_tau_ff": np.zeros(12) if stand.tau_ff is None else stand.tau_ff[0],
    }


def _write_supervisor(out: Path, config: SupervisorConfig) -> dict:
    """Copy the supervisor's portable modules into ``out/hiercontrol_supervisor``; ``deploy.yaml``'s
    ``supervisor`` entry."""
    from hiercontrol.deploy.deploy_mujoco import SUPERVISOR_PACKAGE
    from hiercontrol.supervisor.config import SCHEMA_VERSION, SupervisorConfig
    from hiercontrol.supervisor.detector import PORTABLE
    from hiercontrol.versions import versions

    folder = out / SUPERVISOR_PACKAGE
    folder.mkdir()
    files = {}
    for name in PORTABLE:
        src = resources.files("hiercontrol.supervisor").joinpath(name)
        with resources.as_file(src) as path:
            shutil.copyfile(path, folder / name)
        files[name] = hashlib.sha256((folder / name).read_bytes()).hexdigest()
    v = versions()
    doc = (f"hiercontrol's safety supervisor (hiercontrol {v.get('hiercontrol')}, commit "
           f"{v.get('commit')}): the files\nof hiercontrol/supervisor/ that run on numpy alone, "
           "copied as they are by `hiercontrol export\n--bundle`. Configure it in deploy.yaml's "
           "supervisor.config, never here: export again for\nanother version.")  # fmt: skip
    (folder / "__init__.py").write_text(f'"""{doc}"""\n')
    schema = SupervisorConfig.model_json_schema()
    (folder / "config.schema.json").write_text(json.dumps(schema, indent=2) + "\n")
    return {
        "supervisor": "default",
        "schema_version": SCHEMA_VERSION,
        "config": config.model_dump(mode="json"),
        "code": SUPERVISOR_PACKAGE,
        "files": files,
    }


def write_bundle(
    checkpoint: str | Path,
    out_dir: str | Path,
    check: bool = True,
    supervisor: str = "default",
    supervisor_config: SupervisorConfig | None = None,
) -> dict:
    """Write the bundle of ``checkpoint`` (a ``hiercontrol train`` checkpoint) into
    ``out_dir``; returns a report with the files written.

    ``supervisor``: ``default`` (the script runs hiercontrol's default supervisor on
    ``supervisor_config``, default :class:`~hiercontrol.supervisor.SupervisorConfig`) or
    ``none``; a config the robot cannot run (a lying pose outside its joint ranges) is refused
    before anything is written.
    """
    import mujoco

    from hiercontrol.deploy.compose import load_deployment
    from hiercontrol.deploy.deploy_mujoco import SUPERVISOR_PACKAGE, TORQUE_FORMS
    from hiercontrol.deploy.export import export_onnx, law_outputs, portable_path, torque_form
    from hiercontrol.policies.observation import OBS_LAYOUT
    from hiercontrol.sim import Simulation
    from hiercontrol.supervisor import SUPERVISORS, SupervisorConfig, make_supervisor
    from hiercontrol.versions import versions

    if supervisor not in SUPERVISORS:
        raise ValueError(f"unknown supervisor {supervisor!r}; available: {', '.join(SUPERVISORS)}")
    if supervisor == "none" and supervisor_config is not None:
        raise ValueError("supervisor_config needs supervisor='default'")
    sup_config = supervisor_config or SupervisorConfig()
    dep = load_deployment(str(checkpoint))
    form = torque_form(dep.law)
    if form["form"] not in TORQUE_FORMS:
        raise ValueError(f"{type(dep.law).__name__}'s torque form {form['form']!r} is not one "
                         f"{SCRIPT} runs ({', '.join(TORQUE_FORMS)})")  # fmt: skip
    make_supervisor(supervisor, dep.robot, sup_config)  # its checks against the robot
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out / SUPERVISOR_PACKAGE, ignore_errors=True)  # a bundle written before
    report = export_onnx(checkpoint, out / "policy.onnx", check=check, dep=dep)
    rates = dep.rates
    sim = Simulation(dep.robot)
    mujoco.mj_saveModel(sim.model, str(out / "robot.mjb"), None)
    tables: dict[str, Any] = _tables(dep, rates.control_hz)
    np.savez_compressed(out / "reference.npz", **tables)
    names = list(dep.robot.joint_names)
    period, mu, h = dep.reference_config.gait
    deploy = {
        "producer": "hiercontrol",
        "checkpoint": portable_path(checkpoint),
        "versions": {k: versions().get(k) for k in ("hiercontrol", "commit", "mujoco")},
        "robot": dep.meta.get("robot", dep.robot.name),
        "joint_names": names,
        "law": dep.law_name,
        "law_params": dep.law.metadata(),
        "torque_form": form,
        "law_outputs": law_outputs(dep.law),
        "torque_limits": [float(x) for x in dep.robot.torque_limits],
        "joint_range": {
            "lower": [float(x) for x in dep.robot.q_lower],
            "upper": [float(x) for x in dep.robot.q_upper],
        },
        "foot_radius": float(dep.robot.foot_radius),
        "rates": {
            "physics_hz": rates.physics_hz,
            "control_hz": rates.control_hz,
            "policy_hz": rates.policy_hz,
            "latency_ms": dep.latency_ms,
            "latency_steps": rates.latency_steps,
        },
        "gait": {"period": period, "stance_ratio": mu, "h_torso_ref": h},
        "stand_pose": [round(float(x), 9) for x in tables["stand_q"]],
        "init_joint_noise": 0.02,
        "obs_layout": [list(x) for x in OBS_LAYOUT],
        "reference": {
            "file": "reference.npz",
            "ticks_per_period": int(tables["trot_q"].shape[1]),
            "commands": "trot_* rows: forward commands trot_vx (linear in between); 0 m/s: stand",
        },
        "mujoco": {
            "model": "robot.mjb",
            "ctrl": "ctrl[0:12] = joint torques in joint_names order (motor_<joint>)",
            "joint_pos_sensors": [f"q_{j}" for j in names],
            "joint_vel_sensors": [f"qd_{j}" for j in names],
            "joint_torque_sensors": [f"tau_{j}" for j in names],
            "base_lin_vel_sensor": "true_lin_vel",
            "gravity_sensor": "true_gravity",
            "imu_sensors": {"quat": "imu_quat", "gyro": "gyro", "accel": "accel"},
            "foot_bodies": list(dep.robot.foot_names),
            "step": "mj_step2 then mj_step1 (sensors describe the state after the step)",
        },
        "supervisor": None if supervisor == "none" else _write_supervisor(out, sup_config),
    }
    (out / "deploy.yaml").write_text(json.dumps(deploy, indent=2) + "\n")
    src = resources.files("hiercontrol.deploy").joinpath(SCRIPT)
    with resources.as_file(src) as path:
        shutil.copyfile(path, out / SCRIPT)
    files = sorted(p.name for p in out.iterdir())
    return {"bundle": str(out), "files": files, **report}


__all__ = ["SCRIPT", "write_bundle"]
