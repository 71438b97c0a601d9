"""The layers composed: a standing robot, a trot, the command line."""

import json

import pytest

from hiercontrol.cli import main
from hiercontrol.controller import Rates
from hiercontrol.deploy import make_policy, make_reference
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.joint_laws import FixedPD, make_law
from hiercontrol.policies import NominalPolicy
from hiercontrol.references import TrotConfig, TrotReference

CFG = TrotConfig()


def episode(robot, law_name, cmd, duration, policy="nominal", seed=0, **kw):
    law = make_law(law_name, robot.torque_limits)
    ref = make_reference(robot, "auto", cmd, kw.pop("config", CFG))
    return run_episode(
        robot,
        GroundTruthEstimator(),
        ref,
        law,
        make_policy(policy, law),
        cmd,
        duration,
        seed=seed,
        **kw,
    )


def test_fixed_pd_stands_for_10_s(a1):
    res = episode(a1, "fixed-pd", 0.0, 10.0)
    assert not res.fell and res.sim_time == pytest.approx(10.0)
    assert res.min_torso_height > 0.25
    assert abs(res.distance) < 0.1


def test_variable_impedance_at_baseline_gains_stands_for_10_s(a1):
    res = episode(a1, "variable-impedance", 0.0, 10.0, policy="baseline-gains")
    assert not res.fell and res.min_torso_height > 0.25


def test_without_feedforward_the_soft_nominal_law_sinks(a1):
    """Why the feed-forward exists: action 0 of eq. 3 alone cannot carry the A1."""
    res = episode(a1, "variable-impedance", 0.0, 2.0, config=TrotConfig(gravity_feedforward=False))
    assert res.fell


def test_same_seed_same_run(a1):
    a = episode(a1, "variable-impedance", 0.5, 0.4, seed=3)
    b = episode(a1, "variable-impedance", 0.5, 0.4, seed=3)
    c = episode(a1, "variable-impedance", 0.5, 0.4, seed=4)
    assert a.trace == b.trace
    assert a.trace != c.trace


def test_stiff_open_loop_trot_walks_forwards(a1):
    """The trot reference moves the robot the commanded way when tracked stiffly enough."""
    ref = TrotReference(a1, CFG)
    law = FixedPD(a1.torque_limits, kp=100.0, kd=3.0)
    res = run_episode(
        a1, GroundTruthEstimator(), ref, law, NominalPolicy(12), 0.5, 3.0, rates=Rates(latency_s=0)
    )
    assert not res.fell and res.sim_time == pytest.approx(3.0)
    assert 0.2 < res.mean_forward_velocity < 0.7
    assert len(res.trace) == 150  # one sample per policy step


def test_variable_impedance_nominal_falls(a1):
    """Eq. 3 at action 0 (kp 12, kd 1) is too soft for the A1 even with the feed-forward (why
    training starts from other gains, ``actor.gains``). A fall, not a blow-up or an error."""
    res = episode(a1, "variable-impedance", 0.0, 10.0)
    assert res.fell and not res.diverged and res.sim_time < 10.0


def test_run_command_json(capsys):
    rc = main(
        ["run", "--course", "flat", "--policy", "nominal", "--law", "fixed-pd", "--cmd-vel", "0",
         "--duration", "0.5", "--json"]
    )  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "mean_forward_velocity",
        "distance",
        "fell",
        "min_torso_height",
        "sim_time",
        "wall_time",
        "real_time_factor",
    ):
        assert key in out
    assert out["sim_time"] == pytest.approx(0.5) and out["fell"] is False


def test_run_command_rejects_bad_values(capsys):
    assert main(["run", "--robot", "spot", "--duration", "0.1"]) == 2
    assert "available: a1, go1" in capsys.readouterr().err
    assert main(["run", "--latency-ms", "0.5", "--duration", "0.1"]) == 2
    assert "latency_s" in capsys.readouterr().err
    assert main(["run", "--policy", "nominal", "--law", "magic", "--duration", "0.1"]) == 2
    assert "magic" in capsys.readouterr().err
    assert main(["run", "--law", "fixed-pd", "--duration", "0.1"]) == 2  # the default is VI
    assert "trained with 'variable-impedance'" in capsys.readouterr().err
    assert main(["run", "--duration", "-1"]) == 2


def test_go1_stands(capsys):
    rc = main(
        ["run", "--robot", "go1", "--course", "flat", "--policy", "nominal", "--cmd-vel", "0",
         "--duration", "2", "--json"]
    )  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fell"] is False
