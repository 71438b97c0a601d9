"""The deployment bundle carries the supervisor: its config in deploy.yaml, hiercontrol's own
detector and safe-mode files, and a script that runs them without hiercontrol installed, to the
same trip and the same torques as ``hiercontrol run --supervisor default``."""

from __future__ import annotations

import ast
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.supervisor import SafeModeConfig, SupervisorConfig
from hiercontrol.supervisor.config import SCHEMA_VERSION
from hiercontrol.supervisor.detector import PORTABLE
from hiercontrol.supervisor.schema import check

PACKAGE = Path(__file__).resolve().parents[1] / "hiercontrol" / "supervisor"
#: the drill: FR_calf's encoder reads 0 from 0.5 s, the robot standing (the stand's reference
#: is the same to the bit in the bundle's tables, so the runs agree to rounding, see below)
FAULT = "encoder_dropout:FR_calf@0.5"

BLOCK = """
import runpy, sys
for name in ("hiercontrol", "torch", "pinocchio", "yaml", "pydantic", "rsl_rl"):
    sys.modules[name] = None  # importing any of them raises ImportError
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def script(bundle: Path, *args: str, ok: bool = True) -> subprocess.CompletedProcess:
    """The bundle's script with hiercontrol, torch, pinocchio, pydantic and yaml unimportable."""
    argv = [sys.executable, "-c", BLOCK, str(bundle / "deploy_mujoco.py"), *args]
    proc = subprocess.run(argv, cwd=bundle.parent, capture_output=True, text=True, timeout=120)
    assert (proc.returncode == 0) == ok, proc.stderr
    return proc


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    from hiercontrol.cli import main

    out = tmp_path_factory.mktemp("b") / "bundle"
    assert main(["export", "--bundle", str(out)]) == 0  # the supervisor is on by default
    return out


def test_the_bundle_carries_the_config_and_the_package_own_files(bundle):
    deploy = json.loads((bundle / "deploy.yaml").read_text())
    sup = deploy["supervisor"]
    assert sup["supervisor"] == "default" and sup["schema_version"] == SCHEMA_VERSION
    assert SupervisorConfig.model_validate(sup["config"]) == SupervisorConfig()
    assert set(sup["config"]) == set(SupervisorConfig.model_fields)  # every field written
    code = bundle / sup["code"]
    for name in PORTABLE:  # copied, not rewritten: one source
        assert (code / name).read_bytes() == (PACKAGE / name).read_bytes(), name
        assert sup["files"][name] == hashlib.sha256((PACKAGE / name).read_bytes()).hexdigest()
    schema = json.loads((code / "config.schema.json").read_text())
    assert schema == SupervisorConfig.model_json_schema()
    assert deploy["joint_range"]["lower"][2] == pytest.approx(-2.6965, abs=1e-4)


def test_the_portable_modules_import_numpy_and_each_other_only():
    """What lets the bundle run them: hiercontrol's types only under ``if TYPE_CHECKING``."""
    allowed = {"__future__", "collections", "logging", "math", "numpy", "types", "typing"}
    for name in PORTABLE:
        tree = ast.parse((PACKAGE / name).read_text())
        typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                       and getattr(node.test, "id", None) == "TYPE_CHECKING"
                       for n in ast.walk(node)}  # fmt: skip
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [] if node.level else [node.module or ""]  # relative: a sibling
            else:
                continue
            bad = [m for m in mods if m.split(".")[0] not in allowed]
            assert not bad, f"{name} imports {bad} at run time"


def test_a_fault_trips_the_bundle_as_it_trips_hiercontrol_run(
    bundle, tmp_path, capsys, trajectory_recorder
):
    from hiercontrol.cli import main
    from hiercontrol.deploy import load_deployment
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.episode import run_episode
    from hiercontrol.evaluation.supervision import SupervisorMonitor
    from hiercontrol.sim.faults import Faults, parse_fault
    from hiercontrol.supervisor import DefaultSupervisor

    traj = tmp_path / "traj.npz"
    proc = script(bundle, "--cmd-vel", "0", "--duration", "2", "--fault", FAULT, "--out", str(traj))
    got, rec = json.loads(proc.stdout)["supervisor"], np.load(traj)
    # what it prints: the trip with its reason and tick, then each phase of the safe mode
    lines = proc.stderr.splitlines()
    assert lines[0].startswith(
        "supervisor: env 0 tripped at tick 500 (t=0.500 s): encoder: FR_calf"
    )
    assert [ln.split()[3] for ln in lines[1:]] == ["damping", "crouch", "hold"]

    # hiercontrol run, the same policy file, fault and supervisor
    argv = ["run", "--policy", str(bundle / "policy.onnx"), "--course", "flat", "--cmd-vel", "0",
            "--duration", "2", "--fault", FAULT, "--supervisor", "default", "--json"]  # fmt: skip
    assert main(argv) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["fell"] is False and json.loads(proc.stdout)["fell"] is False
    for k in ("fired", "reason", "detail", "tick", "time", "phase"):
        assert got[k] == run["supervisor"][k], k
    assert got["fired"] and got["reason"] == "encoder" and got["tick"] == 500
    assert got["phase"] == "hold" and got["phases"] == {"damping": 500, "crouch": 800, "hold": 1800}

    # torques and trajectory, tick by tick, against the same episode in-process
    dep = load_deployment(str(bundle / "policy.onnx"))
    config = SupervisorConfig.model_validate(
        json.loads((bundle / "deploy.yaml").read_text())["supervisor"]["config"]
    )
    sup, mine = DefaultSupervisor(dep.robot, config), trajectory_recorder()
    run_episode(dep.robot, GroundTruthEstimator(), dep.reference("auto", 0.0), dep.law, dep.policy,
                0.0, 2.0, rates=dep.rates, monitors=[mine, SupervisorMonitor(sup)],
                disturbances=[Faults([parse_fault(FAULT)])], supervisor=sup)  # fmt: skip
    tau = np.array(mine.tau)
    assert tau.shape == rec["tau"].shape == (2000, 12)
    # not to the bit: hiercontrol decodes the ONNX action in numpy, the bundle takes the graph's
    # float64 decode (1e-16 relative, tests/test_install.py); measured 2e-13 Nm on the torques
    # and 3e-15 on the pose over these 2 s, the safe mode's included: stated 1e-9
    np.testing.assert_allclose(rec["tau"], tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec["base"], np.array(mine.base), rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec["q"], np.array(mine.q), rtol=0, atol=1e-9)
    # the safe mode took over at the trip: the faulty joint (FR_calf) unpowered
    assert rec["tau"][499, 2] != 0.0 and not rec["tau"][500:, 2].any()


def test_a_locked_joint_has_the_bundle_policy_stop_as_hiercontrol_run(bundle, capsys):
    from hiercontrol.cli import main

    locked = "locked:FR_calf@0.5"
    proc = script(bundle, "--cmd-vel", "1.0", "--duration", "2", "--fault", locked)
    got = json.loads(proc.stdout)
    argv = ["run", "--policy", str(bundle / "policy.onnx"), "--course", "flat", "--cmd-vel", "1.0",
            "--duration", "2", "--fault", locked, "--supervisor", "default", "--json"]  # fmt: skip
    assert main(argv) == 0
    run = json.loads(capsys.readouterr().out)
    rec = got["supervisor"]
    for k in ("fired", "reason", "tick", "phase", "policy_stop", "escalation"):
        assert rec[k] == run["supervisor"][k], k
    assert rec["reason"] == "motor" and "held still (locked)" in rec["detail"]
    # 0.5 s of the command ramping to zero, then the stand (1 s: the safe mode comes after 2 s)
    assert rec["phases"] == {"policy_stop": rec["tick"], "stand": rec["tick"] + 500}
    assert not got["fell"] and not run["fell"]
    # the policy slowed the robot down: under half the distance of 1 m/s
    assert got["distance"] < 1.0 and run["distance"] < 1.0


def test_a_clean_run_never_fires_and_changes_nothing(bundle, tmp_path):
    on, off = tmp_path / "on.npz", tmp_path / "off.npz"
    watched = json.loads(script(bundle, "--duration", "2", "--out", str(on)).stdout)
    plain = json.loads(
        script(bundle, "--duration", "2", "--no-supervisor", "--out", str(off)).stdout
    )
    assert watched["supervisor"] == {"fired": False, "reason": None, "tick": None, "time": None,
                                     "phases": {}}  # fmt: skip
    assert plain["supervisor"] is None and not watched["fell"]
    np.testing.assert_array_equal(np.load(on)["tau"], np.load(off)["tau"])  # passed through


def test_the_paced_loop_runs_it_too(bundle):
    """``--realtime``: the same supervisor in the wall-clock loop, the policy in its thread."""
    out = json.loads(script(bundle, "--realtime", "--cmd-vel", "0", "--duration", "0.7",
                            "--fault", "encoder_dropout:FR_calf@0.3").stdout)  # fmt: skip
    rec = out["supervisor"]
    if rec["fired"] and rec["reason"] == "policy" and rec["tick"] < 300:
        pytest.skip("a loaded machine starved the policy thread before the fault: by design")
    assert rec["fired"] and rec["reason"] == "encoder" and rec["tick"] == 300
    assert rec["phase"] == "crouch" and not out["fell"]


def _edit(bundle: Path, tmp_path: Path, edit) -> Path:
    copy = tmp_path / "edited"
    shutil.copytree(bundle, copy)
    deploy = json.loads((copy / "deploy.yaml").read_text())
    edit(deploy["supervisor"])
    (copy / "deploy.yaml").write_text(json.dumps(deploy))
    return copy


@pytest.mark.parametrize(
    ("edit", "line"),
    [
        (lambda s: s["config"]["safe_mode"].update(kd=50),
         "deploy.yaml: supervisor.config.safe_mode.kd: must be > 0 and <= 20, got 50"),
        (lambda s: s["config"].update(max_tilt_deg=-1.0),
         "deploy.yaml: supervisor.config.max_tilt_deg: must be > 0 and <= 180, got -1.0"),
        (lambda s: s["config"]["safe_mode"].update(lying_pose=[0, 1.2, -3]),
         "deploy.yaml: supervisor.config.safe_mode.lying_pose: -3 rad is outside "
         "FR_calf_joint's range [-2.697, -0.916]"),
        (lambda s: s["config"]["safe_mode"].update(crouch_s=0.5, ramp_s=0.6),
         "deploy.yaml: supervisor.config.safe_mode: ramp_s must be <= crouch_s=0.5 (the "
         "stiffness ramps up during the crouch), got 0.6"),
        (lambda s: s["config"].update(speed=1.0),
         "deploy.yaml: supervisor.config.speed: unknown key (expected one of range_margin, "),
        (lambda s: s.update(schema_version=0),
         f"deploy.yaml supervisor.schema_version 0: this bundle's supervisor reads version "
         f"{SCHEMA_VERSION}"),
    ],
)  # fmt: skip
def test_a_bad_config_in_the_bundle_is_one_line_naming_the_field_and_its_range(
    bundle, tmp_path, edit, line
):
    proc = script(_edit(bundle, tmp_path, edit), "--duration", "0.1", ok=False)
    err = proc.stderr.strip()
    assert "\n" not in err and not proc.stdout
    assert err == line or (line.endswith(", ") and err.startswith(line))  # a list follows


def test_without_a_supervisor_the_bundle_has_none(bundle, tmp_path, monkeypatch, capsys):
    """``export --supervisor none``: no code, ``supervisor: null``, the script runs without."""
    from hiercontrol.cli import main
    from hiercontrol.deploy import export

    def copy_onnx(ckpt, out, check=True, dep=None):  # the export itself is tested above
        shutil.copyfile(bundle / "policy.onnx", out)
        return {"onnx": str(out)}

    monkeypatch.setattr(export, "export_onnx", copy_onnx)
    out = tmp_path / "bare"
    assert main(["export", "--bundle", str(out), "--supervisor", "none", "--json"]) == 0
    assert "hiercontrol_supervisor" not in json.loads(capsys.readouterr().out)["files"]
    assert json.loads((out / "deploy.yaml").read_text())["supervisor"] is None
    res = json.loads(script(out, "--duration", "0.2", "--fault", FAULT).stdout)
    assert res["supervisor"] is None


@pytest.mark.parametrize("nested", [False, True])
def test_the_bundle_check_reads_every_range_as_pydantic(nested):
    """The bundle's check (numpy only) and the pydantic model agree at and just past each
    bound of each field: the ranges have one source, the model."""
    schema = SupervisorConfig.model_json_schema()
    model = SafeModeConfig if nested else SupervisorConfig
    for name, spec in model.model_json_schema()["properties"].items():
        for key in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
            if key not in spec:
                continue
            bound, inclusive = float(spec[key]), key in ("minimum", "maximum")
            step = 1e-6 * max(1.0, abs(bound))
            past = bound - step if "inimum" in key else bound + step
            for value, ok in ((bound, inclusive), (past, False)):
                cfg = SupervisorConfig().model_dump(mode="json")
                fields = cfg["safe_mode"] if nested else cfg
                if name == "ramp_s":  # the ramp within the crouch, whatever the bound
                    fields["crouch_s"] = 10.0
                if name == "crouch_s":
                    fields["ramp_s"] = 1e-9
                fields[name] = value
                assert _valid(cfg) == ok, (name, value)
                if ok:
                    assert getattr(check(cfg, schema).safe_mode if nested else check(cfg, schema),
                                   name) == value  # fmt: skip
                else:
                    with pytest.raises(ValueError, match=rf"\.{name}: must be [^\n]*got"):
                        check(cfg, schema)
    # unknown keys, wrong types, the ramp rule: both refuse; a missing key is its default
    for bad, text in (({"speed": 1}, "supervisor.config.speed: unknown key"),
                      ({"jump_speed": "fast"}, "jump_speed: must be a number"),
                      ({"safe_mode": {"crouch_s": 0.5, "ramp_s": 0.6}},
                       "ramp_s must be <= crouch_s=0.5")):  # fmt: skip
        assert not _valid(bad)
        with pytest.raises(ValueError, match=text):
            check(bad, schema)
    assert check({}, schema).jump_speed == SupervisorConfig().jump_speed
    assert check({}, schema).safe_mode.lying_pose == SafeModeConfig().lying_pose


def _valid(cfg: dict) -> bool:
    try:
        SupervisorConfig.model_validate(cfg)
    except ValidationError:
        return False
    return True
