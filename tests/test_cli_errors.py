"""CLI errors: choices, one-line messages before anything heavy loads, pydantic errors without
tracebacks or links, the ``stuck`` flag, quiet export with portable metadata."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hiercontrol.cli import common, main
from hiercontrol.evaluation.run_setup import STUCK_DISTANCE_SHARE, StuckMonitor, stuck

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "GIT_PYTHON_REFRESH": "quiet", "MPLBACKEND": "Agg"}


def test_the_cli_choices_are_the_library_names():
    from hiercontrol import deploy
    from hiercontrol.estimators import ESTIMATORS
    from hiercontrol.joint_laws import LAWS
    from hiercontrol.robots import available_robots
    from hiercontrol.supervisor import SUPERVISORS

    assert set(common.LAWS) == set(LAWS)
    assert set(common.ESTIMATORS) == set(ESTIMATORS)
    assert set(common.ROBOTS) == set(available_robots())
    assert set(common.REFERENCES) == set(deploy.REFERENCES)
    assert set(common.POLICIES) == set(deploy.POLICIES)
    assert set(common.SUPERVISORS) == set(SUPERVISORS)


@pytest.mark.parametrize(
    "argv",
    [["run", "--law", "pd"], ["run", "--estimator", "kalman"], ["run", "--reference", "walk"],
     ["run", "--robot", "spot"], ["run", "--course", "moon"], ["bench", "control", "--law", "x"],
     ["bench", "control", "--estimator", "x"], ["eval", "grid", "--law", "pd"],
     ["eval", "velocity", "--law", "pd"], ["reference", "--robot", "spot"],
     ["run", "--supervisor", "watchdog"]],
)  # fmt: skip
def test_enumerated_flags_reject_unknown_names_in_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{argv[-1]!r}" in err and "--help" in err
    assert "available: " in err or "choose from" in err


def test_help_lists_the_choices(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "{a1,go1}" in out and "{ground-truth,ekf}" in out and "{auto,trot,stand}" in out


PROBE = """
import json, sys
from hiercontrol.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    heavy = ("torch", "pinocchio")
    rc = main(argv)
    out.append([rc, [m for m in heavy if m in sys.modules]])
print(json.dumps(out))
"""


def test_bad_arguments_are_one_line_errors_before_anything_heavy_loads(tmp_path):
    cases = [
        (["bench", "control", "--ticks", "2000"], "--ticks must be >= 10000"),
        (["run", "--policy", "nosuch.pt"], "--policy 'nosuch.pt': no such file"),
        (["run", "--course-config", "nosuch.yaml"], "'nosuch.yaml': no such file"),
        (["run", "--duration", "0"], "--duration must be a finite number > 0"),
        (["run", "--latency-ms", "-5"], "--latency-ms must be a finite number >= 0"),
        (["run", "--viewer"], "--video FILE.mp4"),
        (["run", "--plot", "fig.txt"], "--plot must end in"),
        (["train", "--config", "nosuch.yaml"], "'nosuch.yaml': no such file"),
        (["train", "--resume", "nosuch.pt"], "--resume 'nosuch.pt': no such checkpoint"),
        (["export", "nosuch.pt"], "'nosuch.pt': no such file"),
        (["export", "--out", "x.txt"], "--out must end in .onnx"),
        (["curriculum", "nosuch.pt"], "'nosuch.pt': no such file"),
        (["eval", "grid", "--policy", "nosuch.pt"], "--policy 'nosuch.pt': no such file"),
        (["plot-training", "nosuch"], "no such metrics file"),
    ]
    env = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    argvs = json.dumps([a for a, _ in cases])
    proc = subprocess.run([sys.executable, "-c", PROBE, argvs], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == len(cases), proc.stderr  # one line each, no traceback
    for (argv, want), (rc, heavy), line in zip(cases, results, lines, strict=True):
        assert rc == 2, argv
        assert line.startswith(f"hiercontrol {argv[0]}: error: ") and want in line, line
        if argv[0] in ("bench", "run", "train", "export", "eval"):
            assert heavy == [], (argv, heavy)  # refused before torch / pinocchio load
    assert list(tmp_path.iterdir()) == []


def test_validation_errors_name_the_field_without_traceback_or_link(tmp_path, capsys):
    bad = tmp_path / "course.yaml"
    bad.write_text("segments: [{kind: stairs, length: -1}]\nwidht: 3\n")
    assert main(["run", "--course-config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "http" not in err and "Traceback" not in err
    assert "segments.0.length: Input should be greater than 0 (got -1)" in err
    assert "widht: unknown key" in err
    cfg = tmp_path / "train.yaml"
    cfg.write_text("ppo: {learning_rate: -1}\nenv: {num_env: 3}\n")
    assert main(["train", "--config", str(cfg), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "http" not in err
    assert "ppo.learning_rate: Input should be greater than 0" in err and "env.num_env" in err


def test_a_file_that_is_no_checkpoint_is_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_text("# not a checkpoint\n")
    assert main(["curriculum", str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a checkpoint" in err


def test_stuck_rule():
    base = {"fell": False, "diverged": False, "sim_time": 10.0, "low_torso_share": 0.0}
    assert stuck({**base, "distance": 0.5}, 1.0)  # 5 % of the commanded 10 m
    assert not stuck({**base, "distance": 2.5}, 1.0)  # 25 %
    assert not stuck({**base, "distance": STUCK_DISTANCE_SHARE * 10.0 + 1e-6}, 1.0)
    assert not stuck({**base, "distance": 0.0}, 0.0)  # standing still as commanded
    assert stuck({**base, "distance": 0.0, "low_torso_share": 0.8}, 0.0)  # sitting
    assert not stuck({**base, "distance": 0.0, "fell": True}, 1.0)  # a fall is not stuck
    assert not stuck({**base, "distance": None, "diverged": True}, 1.0)


def test_stuck_monitor_counts_low_torso_steps():
    class Sim:
        class data:  # noqa: N801
            qpos = [0.0, 0.0, 0.3]

    mon = StuckMonitor(0.30)
    mon.reset(Sim, None)
    for z in (0.3, 0.1, 0.1, 0.29):
        Sim.data.qpos[2] = z
        assert mon.step(Sim, None) is False
    assert mon.summary() == {"low_torso_share": 0.5}


def test_run_reports_stuck_beside_fell(capsys):
    # the default policy on the stand reference under a 0.5 m/s command: up, but not moving
    argv = ["run", "--course", "flat", "--reference", "stand", "--cmd-vel", "0.5",
            "--duration", "1", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    keys = list(out)
    assert keys.index("stuck") == keys.index("fell") + 1
    assert out["fell"] is False and out["stuck"] is True and "low_torso_share" in out


def test_run_is_a_library_call_the_cli_only_parses(capsys):
    """``hiercontrol run`` is ``run_setup.run(RunSetup(...))``: the same summary."""
    from hiercontrol.evaluation.run_setup import RunSetup, run

    setup = RunSetup(policy="baseline-gains", course="flat", cmd_vel=0.5, duration=0.3)
    outcome = run(setup)
    assert not outcome.on_course and outcome.course_run is None
    argv = ["run", "--policy", "baseline-gains", "--course", "flat", "--cmd-vel", "0.5",
            "--duration", "0.3", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    timing = ("versions", "wall_time", "real_time_factor")
    assert {k: v for k, v in out.items() if k not in timing} == {
        k: v for k, v in outcome.summary.items() if k not in timing
    }
    with pytest.raises(ValueError, match="need a course"):
        run(RunSetup(course="flat", course_overrides=("course.seed=3",)))


def test_export_is_quiet_and_its_metadata_has_no_absolute_paths(tmp_path):
    from hiercontrol.deploy.export import portable_path
    from hiercontrol.policies.onnx import read_metadata

    proc = subprocess.run(
        [sys.executable, "-m", "hiercontrol.cli", "export", "--out", "p.onnx", "--json"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # no torchvision / FutureWarning noise
    meta = read_metadata(tmp_path / "p.onnx")
    assert meta["checkpoint"] == "hiercontrol.assets:default/checkpoint.pt"
    assert len(meta["checkpoint_sha256"]) == 64
    strings = [v for v in meta.values() if isinstance(v, str)]
    assert not any(s.startswith("/") for s in strings)
    assert portable_path(Path.cwd() / "a" / "b.pt") == "a/b.pt"
    assert portable_path("/nowhere/else/c.pt") == "c.pt"
