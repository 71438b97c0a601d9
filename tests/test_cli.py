import json

import pytest

from hiercontrol.cli import main


def test_reference_command_json_and_plot(capsys, tmp_path):
    png = tmp_path / "fig2.png"
    assert main(["reference", "--cmd-vel", "2.0", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["max_joint_velocity"] < 40.0
    assert out["max_foot_raise"] <= 0.12 + 1e-6
    assert out["ik_max_error"] < 1e-3
    assert png.stat().st_size > 10_000


def test_bench_control_json(capsys):
    assert main(["bench", "control", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ticks"] >= 10_000
    for key in (
        "tick_median_us",
        "tick_p99_us",
        "policy_inference_median_us",
        "policy_inference_p99_us",
        "physics_step_median_us",
        "tick_to_physics_step_ratio",
    ):
        assert out[key] > 0
    assert out["tick_p99_us"] >= out["tick_median_us"]
    assert "baseline" not in out  # the ground truth is its own baseline


def test_bench_rejects_too_few_ticks(capsys):
    assert main(["bench", "control", "--ticks", "100"]) == 2
    assert "ticks" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["bench", "--help"]])
def test_help(argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0


@pytest.mark.parametrize("argv", [["reference", "--cmd-vel", "3.5"], ["run", "--cmd-vel", "5"]])
def test_commands_outside_the_reference_table_are_errors(argv, capsys):
    assert main(argv) == 2
    assert "cmd_vel" in capsys.readouterr().err
