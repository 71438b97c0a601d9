"""The Fig. 11/12 grid, the deployment loader and the ONNX export."""

import json

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.cli import main
from hiercontrol.deploy import DEFAULT_POLICY, load_deployment
from hiercontrol.evaluation.grid import GridSpec, read_csv, run_grid, write_csv
from hiercontrol.evaluation.plots import plot_success, plot_tracking

# the nominal fixed-PD policy at kp 100 / kd 3 walks forwards (~0.4 m/s for 0.5 m/s) on flat
WALKER = dict(policy="nominal", law="fixed-pd", kp=100.0, kd=3.0, length=1.0)


def test_grid_spec_ranges_name_the_field():
    with pytest.raises(ValidationError, match="velocities"):
        GridSpec(velocities=(0.0,))
    with pytest.raises(ValidationError, match="heights"):
        GridSpec(heights=(0.5,))
    with pytest.raises(ValidationError, match="episodes"):
        GridSpec(episodes=0)


def test_walker_succeeds_on_flat_and_runs_are_reproducible():
    spec = GridSpec(velocities=(0.5,), heights=(0.0,), episodes=2, **WALKER)
    a = run_grid(spec)
    b = run_grid(spec)
    assert a == b
    (cell,) = a["cells"]
    assert cell["success_rate"] == 1.0 and cell["no_fall_rate"] == 1.0 and cell["episodes"] == 2
    assert 0.2 < cell["mean_velocity"] < 0.6
    seeds = [e["seed"] for e in a["episode_results"]]
    assert seeds == [10_000, 10_001]  # evaluation seeds, not the training seeds


def test_a_fall_is_a_failure():
    # the 2.2 m/s open-loop trot on fixed PD falls within a second
    spec = GridSpec(velocities=(2.2,), heights=(0.06,), episodes=1, policy="nominal",
                    law="fixed-pd", length=3.0)  # fmt: skip
    res = run_grid(spec)
    (ep,) = res["episode_results"]
    assert ep["fell"] and not ep["success"] and res["cells"][0]["success_rate"] == 0.0
    assert res["cells"][0]["no_fall_rate"] == 0.0


def test_csv_and_plots(tmp_path):
    cells = [
        {"cmd_vel": v, "height": h, "success_rate": 0.5, "no_fall_rate": 1.0,
         "mean_velocity": v * 0.8, "std_velocity": 0.1, "episodes": 4}
        for v in (1.0, 2.0) for h in (0.02, 0.06)
    ]  # fmt: skip
    path = write_csv({"cells": cells}, str(tmp_path / "g.csv"))
    back = read_csv(path)
    assert back[0]["success_rate"] == 0.5 and len(back) == 4
    assert (tmp_path / "a.png").exists() is False
    plot_success({"vi": cells, "pd": cells}, str(tmp_path / "a.png"))
    plot_tracking({"vi": cells}, str(tmp_path / "b.png"), 0.06)
    assert (tmp_path / "a.png").stat().st_size > 1000 and (tmp_path / "b.png").exists()


def test_eval_cli_json(capsys):
    argv = ["eval", "grid", "--policy", "nominal", "--law", "fixed-pd", "--kp", "100", "--kd", "3",
            "--velocities", "0.5", "--heights", "0", "--episodes", "1", "--length", "1",
            "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    (cell,) = out["cells"]
    assert set(cell) >= {"cmd_vel", "height", "success_rate", "mean_velocity", "std_velocity"}
    assert main(["eval", "grid", "--velocities", "fast"]) == 2
    assert "comma-separated" in capsys.readouterr().err
    assert main(["eval", "velocity", "--heights", "0.02,0.06"]) == 2


def test_deployment_takes_the_checkpoints_law_and_latency():
    dep = load_deployment("default")
    assert dep.law_name == "variable-impedance" and dep.latency_ms == 20
    assert dep.rates.latency_steps == 20
    assert load_deployment("default", latency_ms=0).rates.latency_steps == 0
    with pytest.raises(ValueError, match="trained with 'variable-impedance'"):
        load_deployment("default", law="fixed-pd")
    with pytest.raises(ValueError, match="kp/kd"):
        load_deployment("nominal", law="variable-impedance", kp=50)


def episode_observations(duration: float = 1.0) -> np.ndarray:
    """The observations the default policy saw in a short walk on flat ground, (steps, 67)."""
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.episode import run_episode
    from hiercontrol.interfaces import Policy

    dep = load_deployment("default")

    class Recording(Policy):
        obs_dim, action_dim = dep.policy.obs_dim, dep.policy.action_dim

        def __init__(self):
            self.seen: list[np.ndarray] = []

        def act(self, obs):
            self.seen.append(obs.copy())
            return dep.policy.act(obs)

    rec = Recording()
    res = run_episode(dep.robot, GroundTruthEstimator(), dep.reference("auto", 1.0), dep.law, rec,
                      1.0, duration, rates=dep.rates)  # fmt: skip
    assert not res.fell
    return np.concatenate(rec.seen)


def test_onnx_export_matches_torch_and_carries_metadata(tmp_path, capsys):
    from hiercontrol.policies.onnx import OnnxPolicy, read_metadata

    out = tmp_path / "p.onnx"
    assert main(["export", str(DEFAULT_POLICY), "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["max_abs_diff"] < 1e-4 and rep["action_dim"] == 72
    meta = read_metadata(out)
    assert meta["law"] == "variable-impedance" and meta["latency_ms"] == 20
    assert len(meta["joint_names"]) == 12 and meta["policy_hz"] == 50
    assert meta["law_params"]["kp0"] == 12.0 and len(meta["default_joint_pos"]) == 12
    assert meta["torque_form"] == {"form": "pd"} and meta["law_outputs"] == ["kp", "kd", "tau_ff"]
    assert rep["law_max_rel_diff"] < 1e-12  # the graph's decode against the law's, in numpy
    pol = OnnxPolicy(out)
    obs = np.zeros((3, 67))
    assert pol.act(obs).shape == (3, 72)
    # the observations a deployment feeds it, not the exporter's own random ones
    seen = episode_observations()
    torch_policy = load_deployment("default").policy
    np.testing.assert_allclose(pol.act(seen), torch_policy.act(seen), rtol=0, atol=1e-5)
    one_at_a_time = np.concatenate([pol.act(o[None]) for o in seen[:5]])
    np.testing.assert_allclose(one_at_a_time, torch_policy.act(seen[:5]), rtol=0, atol=1e-5)
    # the raw action of the file with law outputs is the one of the shipped file without them
    shipped = OnnxPolicy(DEFAULT_POLICY.with_name("policy.onnx"))
    assert "law_outputs" not in shipped.meta
    obs = np.random.default_rng(0).normal(size=(256, 67))
    np.testing.assert_array_equal(pol.act(obs), shipped.act(obs))
    import onnxruntime as ort

    law = load_deployment(str(out)).law
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    action, *outs = sess.run(None, {"obs": obs[:8].astype(np.float32)})
    want = law.form_params(law.decode(action.astype(np.float64)))
    for name, got in zip(meta["law_outputs"], outs, strict=True):
        assert got.dtype == np.float64 and got.shape == (8, 2, 12)
        np.testing.assert_allclose(got, want[name], rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="obs must have shape"):
        pol.act(np.zeros((1, 5)))
    assert main(["export", "--out", str(tmp_path / "p.bin")]) == 2


def test_exports_refuse_a_law_they_cannot_express_in_one_line(tmp_path, monkeypatch):
    from hiercontrol.deploy.bundle import write_bundle
    from hiercontrol.deploy.export import export_onnx, torque_form
    from hiercontrol.joint_laws import LAWS, VariableImpedance

    class Saturating(VariableImpedance):  # a new torque, the inherited torque form
        def torque(self, q, qd, ref, params):
            return np.tanh(super().torque(q, qd, ref, params))

    class NoForm(VariableImpedance):
        def torque_form(self):
            return None

    class BangBang(VariableImpedance):
        def torque_form(self):
            return {"form": "bang-bang"}

        def torque(self, q, qd, ref, params):
            return np.sign(super().torque(q, qd, ref, params))

    inherited = r"overrides torque\(\) but not torque_form\(\): a deployment would run PDFamilyLaw"
    unknown = "torque form 'bang-bang' is not one deploy_mujoco.py runs"
    none = "NoForm has no torque form a deployment without hiercontrol runs"
    for law, why in ((Saturating, inherited), (NoForm, none), (BangBang, unknown)):
        monkeypatch.setitem(LAWS, "variable-impedance", law)  # the default checkpoint's law
        with pytest.raises(ValueError, match=why) as e:
            write_bundle(DEFAULT_POLICY, tmp_path / "bundle")
        assert "\n" not in str(e.value) and not (tmp_path / "bundle").exists()

    class NumpyOnly(VariableImpedance):  # a decode the exporter cannot trace
        def decode(self, action):
            return super().decode(action.astype(float))

    monkeypatch.setitem(LAWS, "variable-impedance", NumpyOnly)
    with pytest.raises(ValueError, match="its decode does not run on torch tensors.*astype"):
        export_onnx(DEFAULT_POLICY, tmp_path / "p.onnx")
    assert not list(tmp_path.iterdir())
    lims = np.ones(12)
    assert torque_form(LAWS["fixed-pd"](lims)) == {"form": "pd"}
    assert torque_form(LAWS["cubic-spring"](lims, e0=0.2)) == {"form": "cubic-spring", "e0": 0.2}
