"""What a new user trips over: strict JSON, one printing rank, a training's estimated duration,
progress off a terminal, flag names in errors, one overwrite rule, ``run --strict``."""

import json
import math

import pytest

from hiercontrol.cli import common, main


def test_json_output_has_null_where_a_number_is_not_finite(capsys):
    common.emit({"symmetry_loss": math.nan, "x": [1.0, math.inf], "ok": 2.5}, True)
    line = capsys.readouterr().out
    assert "NaN" not in line and "Infinity" not in line
    out = json.loads(line, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert out["symmetry_loss"] is None and out["x"] == [1.0, None] and out["ok"] == 2.5


def test_only_rank_zero_prints_the_result(capsys, monkeypatch):
    monkeypatch.setenv("RANK", "1")
    common.emit({"a": 1}, True)
    assert capsys.readouterr().out == ""
    monkeypatch.setenv("RANK", "0")
    common.emit({"a": 1}, True)
    assert json.loads(capsys.readouterr().out)["a"] == 1


def test_training_says_how_long_it_will_take():
    from hiercontrol.assets import preset
    from hiercontrol.training.config import TrainConfig
    from hiercontrol.training.runner import eta_line

    cfg = TrainConfig.from_yaml(preset("a1_vi_lat20"))
    assert cfg.runner.iterations == 751  # the recipe's budget, not a 10 h default
    line = eta_line(7.2, cfg)
    assert "751 iterations (2.14 simulated days) take about 1.5 h" in line


def test_a_bad_fault_value_names_the_flag_and_the_range(capsys):
    assert main(["run", "--course", "flat", "--fault", "torque_limit=15:FR_calf@1"]) != 0
    err = capsys.readouterr().err
    assert "--fault 'torque_limit=15:FR_calf@1'" in err and "factor" in err and "0 to 1" in err


def test_export_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "p.onnx"
    out.write_bytes(b"keep me")
    assert main(["export", "--out", str(out), "--no-check"]) != 0
    assert "exists; pass --force" in capsys.readouterr().err
    assert out.read_bytes() == b"keep me"
    assert main(["export", "--out", str(out), "--no-check", "--force", "--json"]) == 0
    assert out.stat().st_size > 1000


def test_run_strict_exits_non_zero_on_a_fall(capsys):
    argv = ["run", "--policy", "nominal", "--law", "variable-impedance", "--course", "flat",
            "--duration", "1.5", "--json"]  # fmt: skip
    assert main(argv) == 0  # eq. 3's action 0 cannot stand: it falls
    assert json.loads(capsys.readouterr().out)["fell"]
    assert main([*argv, "--strict"]) == 1


def test_grid_progress_is_counted_off_a_terminal(capsys):
    from hiercontrol.evaluation.grid import GridSpec, run_grid

    spec = GridSpec(policy="nominal", velocities=(0.5,), heights=(0.02,), episodes=2, length=0.5)
    run_grid(spec, workers=1, progress=True)
    err = capsys.readouterr().err
    assert "grid: 1/2 episodes" in err and "grid: 2/2 episodes" in err
