"""Sideways and yaw-rate commands reach the policy's observation; out-of-table ones are refused."""

import numpy as np
import pytest

from hiercontrol.cli import main
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.joint_laws import FixedPD
from hiercontrol.policies import NominalPolicy
from hiercontrol.policies.observation import obs_slices
from hiercontrol.references import TrotConfig, TrotReference
from hiercontrol.robots import load_robot

SL = obs_slices()


class ObsRecorder:
    def reset(self, sim, ctrl):
        self.obs = []

    def step(self, sim, ctrl):
        if ctrl.last_obs is not None:
            self.obs.append(ctrl.last_obs.copy())
        return False

    def summary(self):
        return {}


def test_vy_and_yaw_rate_enter_the_observation_and_the_heading_target_turns():
    robot = load_robot("a1")
    cfg = TrotConfig(vy_max=0.3)
    rec = ObsRecorder()
    run_episode(robot, GroundTruthEstimator(), TrotReference(robot, cfg),
                FixedPD(robot.torque_limits), NominalPolicy(12), 0.5, 0.2, monitors=[rec],
                cmd_vy=0.2, cmd_yaw_rate=0.5)  # fmt: skip
    first, last = rec.obs[0][0], rec.obs[-1][0]  # batch of one
    np.testing.assert_allclose(first[SL["cmd_v_xy"]], [0.5, 0.2])
    assert first[SL["cmd_yaw_rate"]][0] == pytest.approx(0.5)
    s0, c0 = first[SL["sin_cos_dyaw"]]
    s1, c1 = last[SL["sin_cos_dyaw"]]
    assert abs(np.arctan2(s1, c1) - np.arctan2(s0, c0)) > 0.05  # the target moved on (~0.09 rad)


def test_a_sideways_command_outside_the_reference_table_is_one_line(capsys):
    assert main(["run", "--course", "flat", "--cmd-vy", "0.4", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cmd_vy=0.4" in err and "vy_max" in err and "\n" not in err
