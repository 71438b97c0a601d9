import mujoco
import numpy as np
import pytest

from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.sim import Simulation
from hiercontrol.types import Command, LawParams, Measurement, Reference, RobotState

STAND = np.tile([0.0, 0.8, -1.6], 4)


def test_ground_truth_matches_mujoco(a1, rng):
    sim = Simulation(a1)
    quat = np.array([np.cos(0.2), 0.1, np.sin(0.2), 0.05])
    quat /= np.linalg.norm(quat)
    sim.reset(STAND, np.array([0.1, 0.2, 0.5]), quat)
    sim.data.qvel[:] = rng.normal(size=sim.model.nv)
    mujoco.mj_forward(sim.model, sim.data)
    st = GroundTruthEstimator().update(sim.measure())
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    rot = rot.reshape(3, 3)
    assert np.allclose(st.base_lin_vel[0], rot.T @ sim.data.qvel[:3])
    assert np.allclose(st.base_ang_vel[0], sim.data.qvel[3:6])
    assert np.allclose(st.gravity[0], rot.T @ [0, 0, -1])
    assert np.allclose(st.q[0], STAND) and np.allclose(st.qd[0], sim.data.qvel[6:])
    # the gyro sensor agrees with the body angular velocity: same frame convention
    assert np.allclose(sim.measure().gyro[0], st.base_ang_vel[0])
    assert not st.contacts.any()  # 0.5 m up in the air
    # without the simulator's body-frame sensors the estimator rotates qpos/qvel itself
    m = sim.measure()
    m.true_lin_vel = m.true_gravity = None
    st2 = GroundTruthEstimator().update(m)
    assert np.allclose(st2.base_lin_vel, st.base_lin_vel) and np.allclose(st2.gravity, st.gravity)


def test_contacts_when_standing(a1):
    sim = Simulation(a1)
    sim.reset(STAND, np.array([0, 0, 0.28]))
    for _ in range(50):
        sim.step(np.zeros(12))
    st = GroundTruthEstimator().update(sim.measure())
    assert st.contacts.all()


def test_ground_truth_needs_privileged_state():
    m = Measurement(
        imu_quat=np.zeros((1, 4)),
        gyro=np.zeros((1, 3)),
        accel=np.zeros((1, 3)),
        q=np.zeros((1, 12)),
        qd=np.zeros((1, 12)),
        foot_force=np.zeros((1, 4)),
    )
    with pytest.raises(ValueError, match="qpos"):
        GroundTruthEstimator().update(m)


def test_shapes_are_checked_and_name_the_field():
    with pytest.raises(ValueError, match=r"Reference\.q must have shape \(N, 12\)"):
        Reference(
            q=np.zeros((1, 11)),
            qd=np.zeros((1, 12)),
            stance=np.zeros((1, 4), bool),
            phase=np.zeros((1, 4)),
        )
    with pytest.raises(ValueError, match="LawParams.kd"):
        LawParams(
            kp=np.zeros((2, 2, 12)),
            kd=np.zeros((2, 12)),
            tau_ff=np.zeros((2, 2, 12)),
            q_offset=np.zeros((2, 2, 12)),
        )
    with pytest.raises(ValueError, match="envs"):
        Command(v_xy=np.zeros((2, 2)), yaw_rate=np.zeros(3), yaw=np.zeros(2))
    with pytest.raises(TypeError, match="numpy"):
        Command(v_xy=[[0, 0]], yaw_rate=np.zeros(1), yaw=np.zeros(1))


def test_index_selects_envs():
    st = RobotState(
        base_pos=np.arange(9.0).reshape(3, 3),
        base_quat=np.zeros((3, 4)),
        base_lin_vel=np.zeros((3, 3)),
        base_ang_vel=np.zeros((3, 3)),
        gravity=np.zeros((3, 3)),
        q=np.zeros((3, 12)),
        qd=np.zeros((3, 12)),
        contacts=np.zeros((3, 4), bool),
    )
    sub = st.index(np.array([2]))
    assert sub.num_envs == 1 and np.allclose(sub.base_pos, [[6, 7, 8]])
    assert Command.forward(1.5, num_envs=4).v_xy[:, 0].tolist() == [1.5] * 4


def test_flags_must_be_bool():
    """0/1 integers would select the wrong stance/swing set under ``~``."""
    with pytest.raises(TypeError, match="Reference.stance must be a bool array"):
        Reference(
            q=np.zeros((1, 12)),
            qd=np.zeros((1, 12)),
            stance=np.ones((1, 4), int),
            phase=np.zeros((1, 4)),
        )


def test_fell_detects_body_contacts_only(a1):
    sim = Simulation(a1)
    sim.reset(STAND, np.array([0, 0, 0.28]))
    for _ in range(20):
        sim.step(np.zeros(12))
    touch = a1.body_touch_sensors(sim.model)
    assert sim.data.ncon > 0 and not sim.fell()  # standing on feet
    assert not sim.data.sensordata[touch].any()  # the touch sites agree
    sim.reset(STAND, np.array([0, 0, 0.05]), np.array([0.0, 1.0, 0.0, 0.0]))  # upside down
    for _ in range(20):
        sim.step(np.zeros(12))
    assert sim.fell()
    assert sim.data.sensordata[touch].max() > 1.0


def test_simulation_step_checks_the_torque_shape(a1):
    sim = Simulation(a1)
    sim.reset(STAND, np.array([0, 0, 0.3]))
    with pytest.raises(ValueError, match="tau"):
        sim.step(np.zeros((2, 12)))
