"""Run folders: timestamped training runs, refusal of a used --run-dir, outputs that never
overwrite silently, and ``hiercontrol plot-training``."""

import csv
import json
import re

import pytest

from hiercontrol.cli import main
from hiercontrol.cli.common import check_run_dir, new_run_dir, output_file
from hiercontrol.training.config import TrainConfig
from hiercontrol.training.plot import plot_training, read_metrics
from hiercontrol.training.runner import METRICS

STAMP = re.compile(r"^\d{8}-\d{6}(-\d+)?$")


def tiny_yaml(tmp_path):
    cfg = TrainConfig.model_validate(
        {
            "name": "tiny",
            "env": {"num_envs": 8, "nthread": 2},
            "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
            "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1},
        }
    )
    path = tmp_path / "tiny.yaml"
    cfg.to_yaml(path)
    return path


def test_new_run_dirs_are_timestamped_and_never_reused(tmp_path):
    a = new_run_dir(tmp_path, "exp")
    b = new_run_dir(tmp_path, "exp")
    assert a.parent == b.parent == tmp_path / "exp" and a != b
    assert STAMP.match(a.name) and STAMP.match(b.name) and a.is_dir() and b.is_dir()
    assert not new_run_dir(tmp_path, "dry", create=False).exists()


@pytest.mark.parametrize("marker", ["checkpoint.pt", "metrics.csv"])
def test_a_folder_holding_a_run_is_refused_unless_resume_or_force(tmp_path, marker):
    check_run_dir(tmp_path / "missing")
    check_run_dir(tmp_path)  # empty: fine
    (tmp_path / marker).write_text("x")
    with pytest.raises(ValueError, match=f"already holds a run \\({marker}\\).*--resume.*--force"):
        check_run_dir(tmp_path)
    check_run_dir(tmp_path, resume=True)
    check_run_dir(tmp_path, force=True)


def test_output_files_go_to_a_new_folder_or_the_named_path_with_a_note(tmp_path, capsys):
    a = output_file(None, "run", "course_velocity.png", root=tmp_path)
    b = output_file(None, "run", "course_velocity.png", root=tmp_path)
    assert a.parent != b.parent and a.parent.parent == tmp_path / "run"
    assert a.name == "course_velocity.png" and STAMP.match(a.parent.name)
    user = tmp_path / "sub" / "mine.png"
    assert output_file(str(user), "run", "x.png") == user and user.parent.is_dir()
    assert capsys.readouterr().err == ""
    user.write_text("old")
    output_file(str(user), "run", "x.png")
    assert f"note: overwriting {user}" in capsys.readouterr().err


def test_train_cli_refuses_a_used_run_dir_before_loading(tmp_path, capsys):
    (tmp_path / "metrics.csv").write_text("iteration\n0\n")
    assert main(["train", "--run-dir", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds a run" in err
    assert (tmp_path / "metrics.csv").read_text() == "iteration\n0\n"
    assert main(["train", "--run-dir", str(tmp_path), "--force", "--dry-run"]) == 0


def test_train_cli_default_layout_then_plot_training(tmp_path, monkeypatch, capsys):
    cfg = tiny_yaml(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--config", str(cfg), "--no-progress"]) == 0
    out = json.loads(capsys.readouterr().out)
    run = tmp_path / out["run_dir"]
    assert run.parent == tmp_path / "runs" / "tiny" and STAMP.match(run.name)
    assert (run / "checkpoint.pt").is_file() and (run / "metrics.csv").is_file()
    assert main(["plot-training", str(run), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["plot"] == str(run / "learning_curves.png") and res["iterations"] == 2
    assert (run / "learning_curves.png").stat().st_size > 20_000


def fake_metrics(path, n=30):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=METRICS)
        w.writeheader()
        for i in range(n):
            w.writerow({k: i * 0.1 for k in METRICS} | {"iteration": i})


def test_plot_training_from_a_csv(tmp_path, capsys):
    csv_path = tmp_path / "metrics.csv"
    fake_metrics(csv_path)
    cols = read_metrics(csv_path)
    assert set(METRICS) <= set(cols) and cols["iteration"][-1] == 29
    out = tmp_path / "plots" / "lc.png"
    res = plot_training(csv_path, out)
    assert res["last_iteration"] == 29 and out.stat().st_size > 20_000
    assert main(["plot-training", str(csv_path), "--out", str(out)]) == 0
    assert "note: overwriting" in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["nosuch", "empty.csv", "other.csv"])
def test_plot_training_errors_are_one_line(tmp_path, capsys, bad):
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    assert main(["plot-training", str(tmp_path / bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hiercontrol plot-training: error: ") and err.count("\n") == 1


def test_run_on_the_course_writes_its_plot_into_a_new_run_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = ["run", "--course-config", str(tmp_path / "c.yaml"), "--duration", "0.3", "--json"]
    (tmp_path / "c.yaml").write_text("segments: [{kind: flat, length: 2.0}]\n")
    plots = []
    for _ in range(2):
        assert main(argv) == 0
        plots.append(tmp_path / json.loads(capsys.readouterr().out)["plot"])
    assert plots[0] != plots[1] and all(p.stat().st_size > 10_000 for p in plots)
    for p in plots:
        assert p.name == "course_velocity.png" and p.parent.parent == tmp_path / "runs" / "run"


def test_wall_hours_add_up_over_resumed_segments_and_runs_compare():
    from hiercontrol.training.plot import x_values

    cols = {"iteration": [0, 1, 2, 3], "sim_seconds": [86400.0, 172800.0, 259200.0, 345600.0],
            "wall_seconds": [1800.0, 3600.0, 1800.0, 3600.0]}  # fmt: skip
    assert x_values(cols, "wall_hours") == [0.5, 1.0, 1.5, 2.0]  # resumed after 1 h
    assert x_values(cols, "sim_days") == [1.0, 2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match="x must be"):
        x_values(cols, "epochs")


def test_plot_training_against_another_run(tmp_path):
    a, b = tmp_path / "a" / "metrics.csv", tmp_path / "b" / "metrics.csv"
    for p in (a, b):
        p.parent.mkdir()
        fake_metrics(p)
    out = tmp_path / "cmp.png"
    assert plot_training(a, out, x="sim_days", compare=b)["plot"] == str(out)
    assert out.stat().st_size > 20_000
