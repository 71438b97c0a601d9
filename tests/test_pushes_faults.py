"""Pushes on the base, actuator and sensor faults, model perturbations (docs/robustness.md)."""

import json

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.cli import main
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.evaluation.grid import Episode, GridSpec, cell_stats
from hiercontrol.robots import load_robot
from hiercontrol.sim.faults import Fault, Faults, Push, Pushes, parse_fault, parse_push
from hiercontrol.sim.perturb import ModelPerturbation, parse_perturbation
from hiercontrol.sim.single import Simulation


@pytest.fixture(scope="module")
def parts(a1):
    from hiercontrol.deploy import make_law, make_policy

    law = make_law("fixed-pd", a1.torque_limits)
    return law, make_policy("nominal", law)


class Record:
    """Monitor keeping base velocity, joint positions and motor commands after every step."""

    def reset(self, sim, ctrl):
        self.t, self.v, self.q, self.ctrl = [], [], [], []

    def step(self, sim, ctrl):
        self.t.append(sim.time)
        self.v.append(sim.data.qvel[:3].copy())
        self.q.append(sim.data.qpos[sim.qpos_adr].copy())
        self.ctrl.append(sim.data.ctrl[:12].copy())
        return False

    def summary(self):
        return {}

    def arrays(self):
        return (np.array(a) for a in (self.t, self.v, self.q, self.ctrl))


def run(a1, parts, disturbances=(), duration=0.5, kind="stand", cmd=0.0, sim=None):
    from hiercontrol.deploy import make_reference

    law, pol = parts
    rec = Record()
    res = run_episode(a1, GroundTruthEstimator(), make_reference(a1, kind, cmd), law, pol, cmd,
                      duration, sim=sim, monitors=[rec], disturbances=disturbances)  # fmt: skip
    return res, rec


def test_parsers_and_ranges_name_the_field():
    p = parse_push("50@2.0")
    assert (p.force, p.time, p.direction_deg, p.duration) == (50, 2.0, 0.0, 0.1)
    p = parse_push("80@1.5:90:0.2")
    assert p.direction_deg == 90 and p.duration == 0.2
    assert np.allclose(p.vector(), [0, 80, 0], atol=1e-9)
    with pytest.raises(ValueError, match="N@T"):
        parse_push("50")
    with pytest.raises(ValidationError, match="force"):
        Push(force=-1, time=0)
    f = parse_fault("torque_limit=0.3:RR_thigh@1.0+0.5")
    assert (f.kind, f.joint, f.time, f.duration, f.scale) == (
        "torque_limit",
        "RR_thigh",
        1,
        0.5,
        0.3,
    )
    assert parse_fault("imu_dropout@2").joint is None
    with pytest.raises(ValueError, match="kind must be one of"):
        parse_fault("jammed:FR_calf@1")
    with pytest.raises(ValueError, match="--fault 'locked@1': fault: .*needs a joint"):
        parse_fault("locked@1")
    with pytest.raises(ValueError, match=r"VALUE \(torque_limit=F: F is a factor"):
        parse_fault("torque_limit=2:FR_calf@1")
    with pytest.raises(ValueError, match="expected one of FR_hip"):
        Faults([Fault(kind="free", joint="XX_calf")]).reset(Simulation(load_robot("a1")))
    pert = parse_perturbation("joint_damping=2,cone=elliptic")
    assert pert.joint_damping == 2 and pert.cone == "elliptic"
    with pytest.raises(ValueError, match="FIELD one of"):
        parse_perturbation("stiction=1")
    with pytest.raises(ValidationError, match="motor_strength"):
        ModelPerturbation(motor_strength=5)


@pytest.mark.parametrize("deg, axis, sign", [(0, 0, 1), (90, 1, 1), (180, 0, -1)])
def test_a_push_is_an_impulse_on_the_base_in_its_direction(a1, parts, deg, axis, sign):
    # 150 N for 0.1 s on the ~12.5 kg robot: about 1.2 m/s, felt from the onset on
    res, rec = run(a1, parts, [Pushes([Push(force=150, time=0.2, direction_deg=deg)])])
    t, v, _, _ = rec.arrays()
    before, after = v[t < 0.2, axis], v[(t > 0.29) & (t < 0.31), axis]
    assert np.abs(before).max() < 0.05
    assert 0.6 < sign * after.mean() < 1.5
    assert res.extra["pushes"][0]["force"] == 150 and not res.diverged


def test_torque_faults_act_on_the_motor_of_that_joint_only(a1, parts):
    j = a1.joint_names.index("FR_thigh_joint")
    lim = 0.05 * a1.torque_limits[j]
    faults = [Fault(kind="free", joint="FR_calf", time=0.1),
              Fault(kind="torque_limit", joint="FR_thigh", time=0.1, scale=0.05)]  # fmt: skip
    _, rec = run(a1, parts, [Faults(faults)], duration=0.4, kind="trot", cmd=1.0)
    t, _, _, ctrl = rec.arrays()
    calf = a1.joint_names.index("FR_calf_joint")
    assert np.abs(ctrl[t < 0.1, calf]).max() > 1.0  # the calf works before the fault ...
    assert np.all(ctrl[t > 0.1005, calf] == 0.0)  # ... and is free afterwards
    assert np.abs(ctrl[t < 0.1, j]).max() > lim  # the thigh needs more than 5 % ...
    assert np.abs(ctrl[t > 0.1005, j]).max() <= lim + 1e-9  # ... and gets no more
    other = a1.joint_names.index("FL_calf_joint")
    assert np.abs(ctrl[t > 0.1005, other]).max() > 1.0


def test_a_locked_joint_stays_put_and_is_released_at_reset(a1, parts):
    sim = Simulation(a1)
    range0 = sim.model.jnt_range.copy()
    calf = a1.joint_names.index("FR_calf_joint")
    flt = Faults([Fault(kind="locked", joint="FR_calf", time=0.1)])
    _, rec = run(a1, parts, [flt], duration=0.4, kind="trot", cmd=1.0, sim=sim)
    t, _, q, _ = rec.arrays()
    t_free, _, q_free, _ = run(a1, parts, (), duration=0.4, kind="trot", cmd=1.0)[1].arrays()
    span = (t_free > 0.1) & (t_free < 0.22)  # (this open-loop trot falls after ~0.25 s)
    assert np.ptp(q_free[span, calf]) > 0.1  # the trot swings the calf ...
    assert np.ptp(q[(t > 0.102) & (t < 0.22), calf]) < 0.01  # ... a locked one does not move
    flt.reset(sim)
    assert np.array_equal(sim.model.jnt_range, range0)


def test_sensor_faults_change_what_the_controller_sees(a1):
    sim = Simulation(a1)
    meas = sim.reset(np.zeros(12) + 0.1, np.array([0, 0, 0.3]))
    j = a1.joint_names.index("RL_hip_joint")
    faults = Faults([Fault(kind="encoder_stuck", joint="RL_hip", time=0.0),
                     Fault(kind="encoder_dropout", joint="FR_calf", time=0.0),
                     Fault(kind="imu_dropout", time=0.0, duration=0.5)])  # fmt: skip
    faults.reset(sim)
    first = faults.sense(sim, meas)
    sim.data.qpos[sim.qpos_adr] = 0.5  # everything moves
    sim.data.qpos[3:7] = [0.9, 0.1, 0.0, 0.0] / np.linalg.norm([0.9, 0.1])
    sim.data.qvel[3] = 2.0
    mujoco.mj_forward(sim.model, sim.data)
    later = faults.sense(sim, sim.measure())
    calf = a1.joint_names.index("FR_calf_joint")
    assert later.q[0, j] == pytest.approx(0.1) and later.qd[0, j] == 0.0  # stuck
    assert later.q[0, calf] == 0.0 and later.qd[0, calf] == 0.0  # dropped out
    assert later.q[0, 0] == pytest.approx(0.5)  # a healthy joint reads the truth
    assert np.array_equal(later.imu_quat, first.imu_quat) and later.qvel[0, 3] == 0.0
    assert np.array_equal(later.qpos[:, 3:7], first.qpos[:, 3:7])
    assert np.array_equal(later.true_gravity, first.true_gravity)
    sim.data.time = 0.6  # the IMU is back
    back = faults.sense(sim, sim.measure())
    assert back.qvel[0, 3] == pytest.approx(2.0)


def test_model_perturbation_changes_the_compiled_model(a1, parts):
    sim = Simulation(a1)
    m = sim.model
    dof = sim.qvel_adr
    gear0, lim0 = m.actuator_gear[:12, 0].copy(), m.jnt_actfrcrange.copy()
    pert = ModelPerturbation(joint_damping=2.0, frictionloss=0.2, armature=0.02,
                             motor_strength=0.5, solref_timeconst=0.01, cone="elliptic",
                             mass_scale=1.1)  # fmt: skip
    pert.apply(sim)
    assert np.all(m.dof_damping[dof] == 2.0) and np.all(m.dof_frictionloss[dof] == 0.2)
    assert np.all(m.dof_armature[dof] == 0.02) and np.all(m.geom_solref[:, 0] == 0.01)
    assert np.allclose(m.actuator_gear[:12, 0], 0.5 * gear0)
    jids = [m.joint(j).id for j in a1.joint_names]
    assert np.allclose(m.jnt_actfrcrange[jids], 0.5 * lim0[jids])
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    res, rec = run(a1, parts, (), duration=0.05, sim=sim)
    _, _, _, ctrl = rec.arrays()
    applied = sim.data.qfrc_actuator[dof]  # from the last step's commands
    assert np.abs(ctrl[-1]).max() > 1.0
    assert np.allclose(applied, 0.5 * ctrl[-1], atol=1e-9)  # half the torque: a weak motor
    assert not res.diverged


def test_survival_is_judged_after_the_disturbance():
    spec = GridSpec(pushes=(Push(force=100, time=2.0),))
    assert spec.disturbance_window() == pytest.approx((2.0, 3.1))

    def ep(fell, t, diverged=False):
        return Episode(cmd_vel=1.0, height=0.0, seed=0, success=False, fell=fell, sim_time=t,
                       velocity=None if diverged else 0.3, diverged=diverged)  # fmt: skip

    eps = [ep(True, 1.0), ep(True, 2.5), ep(True, 3.5), ep(False, 8.0), ep(True, 2.2, True)]
    c = cell_stats(eps, 1.0, 0.0, spec)
    assert c["up_at_onset_rate"] == 0.75  # 3 of the 4 non-diverged were up at 2.0 s
    assert c["survival_rate"] == pytest.approx(2 / 3, abs=1e-4)  # 2 of those up at 3.1 s
    assert "survival_rate" not in cell_stats(eps, 1.0, 0.0, GridSpec())


def test_cli_run_and_eval_take_pushes_faults_and_perturbations(capsys):
    argv = ["run", "--course", "flat", "--duration", "0.3", "--push", "60@0.1:90",
            "--fault", "free:FR_calf@0.2", "--perturb", "joint_damping=0.5", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pushes"][0]["direction_deg"] == 90 and out["faults"][0]["kind"] == "free"
    assert out["perturbation"] == "joint_damping=0.5" and out["diverged"] is False
    assert main(["run", "--course", "flat", "--duration", "0.1", "--fault", "stuck@1"]) == 2
    assert "kind must be one of" in capsys.readouterr().err
    argv = ["eval", "grid", "--policy", "nominal", "--velocities", "2.2", "--heights", "0",
            "--episodes", "1", "--length", "0.5", "--push-force", "100", "--push-time", "0.3",
            "--push-direction", "180", "--json"]  # fmt: skip
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    (cell,) = res["cells"]
    assert {"survival_rate", "up_at_onset_rate", "diverged_rate"} <= set(cell)
    assert res["spec"]["pushes"][0]["direction_deg"] == 180
