"""The library-API examples (custom law, reference, estimator) run and print sane numbers.

Each runs in a subprocess as a user would run it; its last line is ``summary <json>``.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]


def run_example(name: str, *args: str) -> tuple[dict, str]:
    env = {**os.environ, "GIT_PYTHON_REFRESH": "quiet", "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / name), *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert lines and lines[-1].startswith("summary "), proc.stdout[-2000:]
    return json.loads(lines[-1].removeprefix("summary ")), proc.stdout


def test_custom_joint_law_trains_and_deploys(tmp_path):
    run = tmp_path / "run"
    out, text = run_example("custom_joint_law.py", "--run-dir", str(run))
    assert out["law"] == "saturating-pd" and out["iterations"] == 2
    assert "trained saturating-pd: 2 iterations" in text
    # the checkpoint records the law by its registered name, with the config's timing
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert ckpt["config"]["env"]["law"] == "saturating-pd"
    assert ckpt["config"]["env"]["latency_ms"] == 20
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["env"]["law"] == "saturating-pd"
    # deployed under the config's Rates: 20 substeps per policy step, 20 ms late
    assert (out["policy_decimation"], out["latency_steps"]) == (20, 20)
    assert not out["diverged"] and math.isfinite(out["distance"])
    assert abs(out["distance"]) < 2.0
    # it stood or trotted for a while on the flat course (a fall ends the run early)
    assert out["sim_time"] > 0.5 and out["min_torso_height"] > 0.1


def test_custom_reference_sways_the_standing_robot():
    out, text = run_example("custom_reference.py")
    assert "swayed 1.0 s (50 policy steps)" in text
    assert out["sim_time"] == 1.0 and out["policy_calls"] == 50
    assert not out["fell"] and out["min_torso_height"] > 0.2
    assert 0.01 < out["base_y_range"] < 0.2  # the torso rocks sideways, the robot stays put
    assert out["hip_rms_error"] < 0.1  # the law tracks the custom reference


def test_custom_estimator_filters_the_velocity_the_policy_sees():
    out, text = run_example("custom_estimator.py")
    gt, lp = out["ground_truth"], out["low_pass"]
    assert "ground_truth:" in text and "low_pass:" in text
    for r in (gt, lp):
        assert r["sim_time"] == 1.0 and not r["fell"] and 0.05 < r["distance_x"] < 1.5
    assert gt["velocity_rms_error"] == 0.0  # ground truth is the truth
    assert 0.0 < lp["velocity_rms_error"] < 0.2  # the filter lags a little
    assert lp["vx_jitter"] < gt["vx_jitter"]  # and smooths


def test_run_controller_trots_the_shipped_policy_forward():
    out, text = run_example("run_controller.py", "--cmd-vel", "1.0", "--seconds", "2")
    assert out["law"] == "variable-impedance" and out["latency_ms"] == 20.0
    assert out["time"] == 2.0 and out["z"] > 0.2  # upright
    assert 0.7 < out["mean_velocity"] < 1.2 and abs(out["y"]) < 0.3


def test_train_from_python_runs_and_reads_its_metrics(tmp_path):
    out, text = run_example("train_from_python.py", "--run-dir", str(tmp_path / "run"))
    assert out["iterations"] == 2 and out["last_iteration"] == 1
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
    assert "iteration 1: mean reward" in text


def test_evaluate_policy_reports_a_rate_and_a_cell():
    out, text = run_example("evaluate_policy.py", "--starts", "0", "--episodes", "1")
    assert out["course_n"] == 1 and out["course_rate"] in (0.0, 1.0)
    assert "meets the floor" in text and 0.0 <= out["grid_success"] <= 1.0


def test_export_bundle_writes_and_runs_the_bundle(tmp_path):
    out, text = run_example("export_bundle.py", "--out", str(tmp_path / "bundle"))
    assert out["files"] == 6 and out["script_ok"]  # the supervisor's code among them
    assert "policy.onnx" in text and "sim_time" in text


def test_reproduce_ablation_quick_prints_the_claims_table(tmp_path):
    out, text = run_example("reproduce_ablation.py", "--quick", "--run-dir", str(tmp_path / "a"))
    assert set(out["hard"]) == {"a1_vi_lat20", "a1_vi_lat0", "a1_pd_lat20", "a1_pd_lat0"}
    assert text.count("| Fig. 11:") == 2 and "latency costs PD" in text
    assert all((tmp_path / "a" / n / "checkpoint.pt").is_file() for n in out["hard"])


def test_custom_supervisor_stops_the_robot_at_its_fence():
    out, text = run_example("custom_supervisor.py")
    rec = out["supervisor"]
    assert "geofence tripped at t=" in text
    assert rec["fired"] and rec["reason"] == "geofence" and rec["x"] >= 1.0
    assert 0.7 < rec["time"] < 1.6  # about 1 m at 1 m/s, after the start-up
    # the default safe mode took over: lying level and still before the 5 s time limit
    assert not out["fell"] and out["sim_time"] < 5.0
    assert rec["final_height"] < 0.12 and rec["final_tilt_deg"] < 10.0
