"""A non-editable install carries the default policy and the presets as package data and runs
from outside the checkout."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hiercontrol import assets, deploy

ROOT = Path(__file__).resolve().parents[1]


def test_assets_resolve_through_importlib_resources():
    assert deploy.DEFAULT_POLICY == assets.default_policy() and deploy.DEFAULT_POLICY.is_file()
    assert assets.default_policy("policy.onnx").is_file()
    assert set(assets.presets()) >= {"a1_vi_lat20", "a1_vi_lat0", "a1_pd_lat20", "a1_pd_lat0"}
    assert assets.resolve_config(None) == assets.preset("a1_vi_lat20")
    assert assets.resolve_config("a1_pd_lat0") == assets.preset("a1_pd_lat0.yaml")
    with pytest.raises(ValueError, match="no such file.*a1_vi_lat20"):
        assets.resolve_config("configs/nosuch.yaml")
    with pytest.raises(ValueError, match="unknown preset"):
        assets.preset("nosuch")


#: the shipped default policy's folder in the checkout (the recipe's training seed 1)
DEFAULT = Path("trained/default")


def test_in_the_checkout_the_assets_are_the_repo_files():
    # one copy: hiercontrol/assets links to the default's folder and to configs
    assert assets.default_policy() == (ROOT / DEFAULT / "checkpoint.pt").resolve()
    assert assets.preset("a1_vi_lat20") == (ROOT / "configs/a1_vi_lat20.yaml").resolve()


def _source_copy(dst: Path) -> Path:
    """What a wheel build reads: pyproject, README, the package (links kept), and the folders
    the links point to."""
    src = dst / "src"
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / f, src / f)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "hiercontrol", src / "hiercontrol", symlinks=True, ignore=ignore)
    shutil.copytree(ROOT / "configs", src / "configs")
    shutil.copytree(ROOT / DEFAULT, src / DEFAULT)
    return src


def test_pip_install_runs_the_default_policy_outside_the_checkout(tmp_path):
    src = _source_copy(tmp_path)
    site = tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
           "--target", str(site), str(src)]  # fmt: skip
    subprocess.run(pip, check=True, cwd=tmp_path, capture_output=True, timeout=300)
    shipped = site / "hiercontrol" / "assets"
    for rel in ("default/checkpoint.pt", "default/policy.onnx", "configs/a1_vi_lat20.yaml"):
        path = shipped / rel
        assert path.is_file() and not path.is_symlink(), rel  # copied at build time
    want = (ROOT / DEFAULT / "checkpoint.pt").read_bytes()
    assert (shipped / "default/checkpoint.pt").read_bytes() == want
    assert (site / "hiercontrol" / "py.typed").is_file()  # PEP 561: the annotations ship

    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "GIT_PYTHON_REFRESH": "quiet",
           "MPLBACKEND": "Agg"}  # fmt: skip
    probe = "import hiercontrol.deploy as f; print(f.__file__); print(f.DEFAULT_POLICY)"
    where = subprocess.run([sys.executable, "-c", probe], cwd=away, env=env, check=True,
                           capture_output=True, text=True).stdout.split()  # fmt: skip
    assert all(Path(p).is_relative_to(site) for p in where), where
    cli = [str(site / "bin" / "hiercontrol")]
    argv = [*cli, "run", "--course", "flat", "--duration", "2", "--json"]
    run = subprocess.run(argv, cwd=away, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["policy"] == "default" and out["law"] == "variable-impedance"
    assert out["sim_time"] == pytest.approx(2.0) and out["fell"] is False
    dry = subprocess.run([*cli, "train", "--dry-run", "env.num_envs=8"], cwd=away, env=env,
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert dry.returncode == 0, dry.stderr
    assert str(shipped / "configs" / "a1_vi_lat20.yaml") in dry.stdout
    assert "num_envs: 8" in dry.stdout
    assert sorted(p.name for p in away.iterdir()) == []  # nothing written where it ran


BLOCK = """
import runpy, sys
for name in ("hiercontrol", "torch", "pinocchio", "yaml", "pydantic", "rsl_rl"):
    sys.modules[name] = None  # importing any of them raises ImportError
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


#: a committed checkpoint per law; a law without one (cubic-spring, or one registered later)
#: is trained for 2 iterations, so the parity below covers every law the bundle deploys
COMMITTED = {"variable-impedance": "default", "fixed-pd": "trained/a1_pd_lat20_s1/checkpoint.pt"}


def _checkpoint(law: str, tmp_path: Path) -> str:
    if law in COMMITTED:
        return COMMITTED[law] if law == "variable-impedance" else str(ROOT / COMMITTED[law])
    from hiercontrol.training.config import TrainConfig
    from hiercontrol.training.train import train

    cfg = TrainConfig.model_validate({
        "name": "tiny", "env": {"num_envs": 8, "nthread": 2, "law": law},
        "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
        "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1},
    })  # fmt: skip
    train(cfg, tmp_path / "run", progress=False)
    return str(tmp_path / "run" / "checkpoint.pt")


def _deploy_script(bundle: Path, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """The bundle's script with hiercontrol, torch, pinocchio and the like unimportable."""
    argv = [str(bundle / "deploy_mujoco.py"), *args]
    proc = subprocess.run([sys.executable, "-c", BLOCK, *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return proc


def _matches_hiercontrol_run(bundle, tmp_path, capsys, recorder, cmd: float, exact_until: int):
    """The script's trajectory against ``run_episode`` with the same ONNX file, and its summary
    against ``hiercontrol run --policy bundle/policy.onnx``."""

    from hiercontrol.cli import main
    from hiercontrol.deploy import load_deployment
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.episode import run_episode

    dep = load_deployment(str(bundle / "policy.onnx"))
    out = tmp_path / f"traj_{cmd}.npz"
    # the law's parity, without the supervisor (an untrained law may stumble; tests/
    # test_bundle_supervisor.py holds the supervised runs)
    proc = _deploy_script(bundle, tmp_path, "--cmd-vel", str(cmd), "--duration", "2",
                          "--out", str(out), "--no-supervisor")  # fmt: skip
    got = np.load(out)
    rec = recorder()
    run_episode(dep.robot, GroundTruthEstimator(), dep.reference("auto", cmd), dep.law,
                dep.policy, cmd, 2.0, rates=dep.rates, monitors=[rec])  # fmt: skip
    base, q = np.array(rec.base), np.array(rec.q)
    assert base.shape == got["base"].shape == (100, 7)
    # identical (1e-9) while the reference is the same to the bit: the whole stand run,
    # the first 0.4 s of the trot (then the tables' 1e-15 phase rounding grows through
    # the contacts: stated tolerance 1 cm base position, 0.05 rad joints over 2 s)
    np.testing.assert_allclose(got["base"][:exact_until], base[:exact_until], atol=1e-9)
    np.testing.assert_allclose(got["q"][:exact_until], q[:exact_until], atol=1e-9)
    np.testing.assert_allclose(got["base"][:, :3], base[:, :3], atol=0.01)
    np.testing.assert_allclose(got["q"], q, atol=0.05)
    summary = json.loads(proc.stdout)
    argv = ["run", "--policy", str(bundle / "policy.onnx"), "--course", "flat",
            "--cmd-vel", str(cmd), "--duration", "2", "--json"]  # fmt: skip
    assert main(argv) == 0
    run = json.loads(capsys.readouterr().out)
    assert summary["distance"] == pytest.approx(run["distance"], abs=0.01)
    assert summary["min_torso_height"] == pytest.approx(run["min_torso_height"], abs=0.01)


def _laws() -> list[str]:
    from hiercontrol.joint_laws import LAWS

    return list(LAWS)


@pytest.mark.parametrize("law", _laws())
def test_bundle_runs_standalone_and_matches_hiercontrol_run(
    law, tmp_path, capsys, trajectory_recorder
):
    from hiercontrol.cli import main
    from hiercontrol.deploy.deploy_mujoco import TORQUE_FORMS

    bundle, ckpt = tmp_path / "bundle", _checkpoint(law, tmp_path)
    capsys.readouterr()  # training's output
    assert main(["export", ckpt, "--bundle", str(bundle), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    want = ["deploy.yaml", "deploy_mujoco.py", "hiercontrol_supervisor", "policy.onnx",
            "reference.npz", "robot.mjb"]  # fmt: skip
    assert rep["files"] == want and rep["law_max_rel_diff"] < 1e-12
    deploy = json.loads((bundle / "deploy.yaml").read_text())  # JSON: YAML too
    assert deploy["law"] == law and deploy["torque_form"]["form"] in TORQUE_FORMS
    assert deploy["law_outputs"][:3] == ["kp", "kd", "tau_ff"]
    assert deploy["rates"]["latency_steps"] == 20 and len(deploy["joint_names"]) == 12
    assert len(deploy["torque_limits"]) == 12 and len(deploy["stand_pose"]) == 12
    # the trot exercises both parameter sets; the default law also stands, and runs paced
    _matches_hiercontrol_run(bundle, tmp_path, capsys, trajectory_recorder, 0.5, exact_until=20)
    if law != "variable-impedance":
        return
    assert deploy["law_params"]["kp0"] == 12.0
    assert main(["export", "--bundle", str(bundle)]) == 2  # no silent replacement
    assert "--force" in capsys.readouterr().err
    _matches_hiercontrol_run(bundle, tmp_path, capsys, trajectory_recorder, 0.0, exact_until=100)

    # real time: wall-clock paced, the policy in its own thread; jitter reported
    traj = tmp_path / "rt.npz"
    proc = _deploy_script(bundle, tmp_path, "--cmd-vel", "0.5", "--duration", "1", "--realtime",
                          "--out", str(traj))  # fmt: skip
    rt = json.loads(proc.stdout)
    assert rt["out"] == str(traj) and len(np.load(traj)["t"]) == 50  # --out is honoured
    assert rt["fell"] is False and rt["mean_forward_velocity"] > 0.2
    assert rt["sim_time"] == pytest.approx(1.0, abs=2e-3) and rt["actions"] == 50
    assert rt["wall_time"] >= 0.99  # paced by the clock, not as fast as possible
    assert rt["tick_lateness_median_us"] >= 0 and rt["tick_lateness_p99_us"] >= 0
    assert rt["min_torso_height"] > 0.15  # it still walks with a thread-delivered policy
    assert {"overruns", "late_actions", "policy_compute_p99_us"} <= set(rt)
    assert rt["tick_lateness_max_us"] >= rt["tick_lateness_p99_us"]
    assert 0 < rt["tick_work_median_us"] <= rt["tick_work_p99_us"] and rt["overruns"] <= 1000
    assert 0 < rt["supervisor_median_us"] <= rt["supervisor_p99_us"] <= rt["supervisor_max_us"]
    assert rt["supervisor"]["fired"] is False  # watched in the paced loop too, quiet
