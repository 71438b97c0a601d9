"""The supervisor in the closed loop: faults injected in the simulator trip it in time and the
robot ends lying; without one the controller is unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiercontrol.interfaces import Policy, Supervisor

LATENCY_S = 0.02  # the longest a detection may take after the fault


@pytest.fixture(scope="module")
def dep():
    from hiercontrol.deploy import load_deployment

    return load_deployment("default")


def episode(dep, supervisor, faults=(), duration=4.0, cmd=1.0, policy=None):
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.episode import run_episode
    from hiercontrol.evaluation.supervision import SupervisorMonitor
    from hiercontrol.sim.faults import Faults, parse_fault

    monitors = [] if supervisor is None else [SupervisorMonitor(supervisor)]
    disturbances = [Faults([parse_fault(f) for f in faults])] if faults else []
    return run_episode(dep.robot, GroundTruthEstimator(), dep.reference("trot", cmd), dep.law,
                       policy or dep.policy, cmd, duration, rates=dep.rates, monitors=monitors,
                       disturbances=disturbances, supervisor=supervisor)  # fmt: skip


def test_a_frozen_imu_trips_it_in_time_and_the_robot_lies_down_slowly(dep):
    from hiercontrol.supervisor import DefaultSupervisor

    res = episode(dep, DefaultSupervisor(dep.robot), ["imu_dropout@1.0"])
    rec = res.extra["supervisor"]
    assert rec["fired"] and rec["reason"] == "imu" and "frozen" in rec["detail"]
    assert 0.0 <= rec["time"] - 1.0 <= LATENCY_S
    assert not res.fell and res.sim_time < 4.0  # ended once still, before the time limit
    assert rec["final_height"] < 0.12 and rec["final_tilt_deg"] < 10.0  # lying, level
    assert rec["touchdown_speed"] is None or rec["touchdown_speed"] < 0.3  # m/s, no drop


def test_cli_an_encoder_loss_trips_it_at_once_and_ends_in_a_controlled_stop(capsys, caplog):
    from hiercontrol.cli import main

    rc = main(["run", "--course", "flat", "--cmd-vel", "1.0", "--duration", "6", "--fault",
               "encoder_dropout:FR_calf@2", "--supervisor", "default", "--json"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    run = json.loads(out)
    rec = run["supervisor"]
    assert rec["fired"] and rec["reason"] == "encoder" and "FR_calf" in rec["detail"]
    assert 0.0 <= rec["time"] - 2.0 <= LATENCY_S and rec["tick"] == round(rec["time"] * 1000)
    assert not run["fell"] and rec["final_height"] < 0.12 and rec["final_tilt_deg"] < 10.0
    assert "supervisor: env 0 tripped at tick 2000" in caplog.text  # the log says why too


def test_the_motor_detector_trips_a_loose_calf_within_its_window(capsys):
    from hiercontrol.cli import main

    base = ["run", "--course", "flat", "--cmd-vel", "1.0", "--duration", "3", "--fault",
            "free:FR_calf@1", "--supervisor", "default", "--json"]  # fmt: skip
    assert main(base) == 0
    run = json.loads(capsys.readouterr().out)
    rec = run["supervisor"]
    assert rec["fired"] and rec["reason"] == "motor" and "FR_calf motor delivers 0.00" in rec[
        "detail"]  # fmt: skip
    # motor_s (20 ms) after the first tick the command is over motor_min_torque
    assert 1.02 <= rec["time"] <= 1.06 and not run["fell"] and rec["final_height"] < 0.12


def test_cli_supervisor_config_turns_the_tracking_detector_on_for_a_loose_calf(capsys):
    from hiercontrol.cli import main

    base = ["run", "--course", "flat", "--cmd-vel", "1.0", "--duration", "3", "--fault",
            "free:FR_calf@1", "--supervisor", "default", "--json", "--supervisor-config",
            "motor_share=0"]  # fmt: skip
    assert main(base) == 0
    assert not json.loads(capsys.readouterr().out)["supervisor"]["fired"]  # off by default
    assert main([*base[:-1], "motor_share=0,tracking_error=0.5"]) == 0
    run = json.loads(capsys.readouterr().out)
    rec = run["supervisor"]
    assert rec["fired"] and rec["reason"] == "tracking" and "FR_calf" in rec["detail"]
    assert 1.05 <= rec["time"] <= 1.5
    assert run["supervisor_config"] == "motor_share=0,tracking_error=0.5"


@pytest.mark.parametrize(
    ("text", "says"),
    [("tracking_error=9", "tracking_error"), ("nope=1", "unknown key 'nope'"),
     ("safe_mode.kd=0", "kd")],
)  # fmt: skip
def test_cli_a_bad_supervisor_config_names_the_field(capsys, text, says):
    from hiercontrol.cli import main

    rc = main(["run", "--course", "flat", "--duration", "0.1", "--supervisor", "default",
               "--supervisor-config", text])  # fmt: skip
    err = capsys.readouterr().err
    assert rc != 0 and says in err


class PassThrough(Supervisor):
    """Sees every tick, never acts."""

    def reset(self, meas, rates):
        self.n = 0

    @property
    def tripped(self):
        return np.zeros(1, bool)

    def step(self, tick):
        self.n += 1
        return tick.tau


def test_without_a_supervisor_the_run_is_unchanged(dep):
    from hiercontrol.supervisor import DefaultSupervisor

    plain = episode(dep, None, duration=1.0).summary()
    watched = PassThrough()
    seen = episode(dep, watched, duration=1.0).summary()
    default = episode(dep, DefaultSupervisor(dep.robot), duration=1.0).summary()
    assert watched.n == 1000 and "supervisor" not in plain
    for s in (seen, default):
        for k in ("distance", "mean_forward_velocity", "min_torso_height", "fell", "sim_time"):
            assert s[k] == plain[k], k
    assert default["supervisor"] == {"fired": False, "reason": None, "tick": None, "time": None}


class Stalls(Policy):
    """The shipped policy until its inference hangs at ``stall_at`` physics steps."""

    def __init__(self, policy, stall_at: int):
        self.policy, self.stall_at, self.calls = policy, stall_at, 0
        self.obs_dim, self.action_dim = policy.obs_dim, policy.action_dim

    def ready(self):
        self.calls += 1
        return (self.calls - 1) * 20 < self.stall_at

    def act(self, obs):
        return self.policy.act(obs)


def test_a_policy_that_stops_delivering_trips_it_two_periods_later(dep):
    from hiercontrol.supervisor import DefaultSupervisor

    res = episode(dep, DefaultSupervisor(dep.robot), duration=2.0,
                  policy=Stalls(dep.policy, stall_at=500))  # fmt: skip
    rec = res.extra["supervisor"]
    last = 480  # the last policy tick before the stall delivered
    assert rec["reason"] == "policy" and rec["tick"] == last + 2 * dep.rates.policy_decimation
