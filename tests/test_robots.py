import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hiercontrol.robots import available_robots, load_robot
from hiercontrol.robots.conventions import (
    mj_to_pin_q,
    mj_to_pin_v,
    pin_to_mj_q,
    quat_to_matrix,
    quat_to_rpy,
)
from hiercontrol.sim import Simulation

STAND = np.tile([0.0, 0.8, -1.6], 4)


def test_canonical_joint_order(a1):
    assert a1.joint_names[:3] == ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint")
    assert [n[:2] for n in a1.joint_names[::3]] == ["FR", "FL", "RR", "RL"]
    pin_names = list(a1.pin_model.names)[2:]
    assert [a1.joint_names[i] for i in a1.pin_from_canonical] == pin_names
    assert pin_names[0].startswith("FL")  # Pinocchio's own order differs: the map matters
    x = np.arange(12)
    assert np.array_equal(x[a1.pin_from_canonical][a1.canonical_from_pin], x)


def test_mujoco_joint_order_is_canonical(a1):
    m = a1.mj_model()
    names = [m.joint(i).name for i in range(1, m.njnt)]
    assert tuple(names) == a1.joint_names
    assert [m.actuator(i).name for i in range(12)] == [f"motor_{j}" for j in a1.joint_names]


def test_torque_limits(a1):
    assert a1.torque_limits.shape == (12,)
    assert np.allclose(a1.torque_limits[:3], [20, 55, 55])
    urdf = load_robot("a1", torque_limits="urdf")
    assert np.allclose(urdf.torque_limits, 33.5)
    with pytest.raises(ValueError, match="torque_limits"):
        load_robot("a1", torque_limits="huge")
    with pytest.raises(ValueError, match="only for a1"):
        load_robot("go1", torque_limits="paper")


def test_mujoco_enforces_torque_limits(a1):
    """The importer's actuatorfrcrange of 33.5 must not survive: 55 Nm acts, 60 is clamped."""
    sim = Simulation(a1)
    sim.reset(STAND, np.array([0, 0, 1.0]))
    tau = np.zeros(12)
    tau[1], tau[0], tau[2] = 54.0, 100.0, -100.0
    sim.step(tau)
    f = sim.data.qfrc_actuator[sim.qvel_adr]
    assert f[1] == pytest.approx(54.0)  # above the URDF's 33.5: the paper limit acts
    assert f[0] == pytest.approx(20.0) and f[2] == pytest.approx(-55.0)


def test_kp_kd_actuators_are_affine_in_q_and_qd(a1):
    sim = Simulation(a1)
    sim.reset(STAND, np.array([0, 0, 1.0]))
    sim.data.qvel[sim.qvel_adr] = 0.5
    d, m = sim.data, sim.model
    d.ctrl[:] = 0
    d.ctrl[12:24] = 3.0  # kp
    d.ctrl[24:36] = 2.0  # kd
    mujoco.mj_forward(m, d)
    q, qd = d.qpos[sim.qpos_adr], d.qvel[sim.qvel_adr]
    expect = np.clip(-3.0 * q - 2.0 * qd, -a1.torque_limits, a1.torque_limits)
    assert np.allclose(d.qfrc_actuator[sim.qvel_adr], expect)


def test_foot_kinematics_match_between_mujoco_and_pinocchio(a1, rng):
    sim = Simulation(a1)
    m, d = sim.model, sim.data
    pdata = a1.pin_model.createData()
    pin_from_mj = a1.pin_from_canonical  # MuJoCo's joint order is the canonical one
    for _ in range(5):
        q = STAND + rng.uniform(-0.3, 0.3, 12)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        sim.reset(q, rng.normal(size=3), quat)
        d.qvel[:] = rng.normal(size=m.nv)
        mujoco.mj_forward(m, d)
        pq = mj_to_pin_q(d.qpos[None], pin_from_mj)[0]
        pv = mj_to_pin_v(d.qpos[None], d.qvel[None], pin_from_mj)[0]
        pin.forwardKinematics(a1.pin_model, pdata, pq, pv)
        pin.updateFramePlacements(a1.pin_model, pdata)
        for foot in a1.foot_names:
            fid = a1.pin_model.getFrameId(foot)
            site = m.site(f"{foot}_site").id
            assert np.allclose(pdata.oMf[fid].translation, d.site_xpos[site], atol=1e-12)
            v_pin = pin.getFrameVelocity(
                a1.pin_model, pdata, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            ).linear
            vel6 = np.zeros(6)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, vel6, 0)
            assert np.allclose(v_pin, vel6[3:], atol=1e-10)


def test_quaternion_helpers(rng):
    q = rng.normal(size=(6, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for i in range(6):
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, q[i])
        assert np.allclose(quat_to_matrix(q[i : i + 1])[0], r.reshape(3, 3))
    yaw = 0.7
    qz = np.array([[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]])
    assert np.allclose(quat_to_rpy(qz), [[0, 0, yaw]])


def test_sensors_and_sites(a1):
    m = a1.mj_model()
    assert m.opt.timestep == pytest.approx(1e-3)
    for s in ("imu_quat", "gyro", "accel"):
        assert m.sensor(s).dim[0] in (3, 4)
    for f in a1.foot_names:
        assert m.site(f"{f}_site").id >= 0
        assert m.geom(f).type == mujoco.mjtGeom.mjGEOM_SPHERE
    assert all(m.geom_dataid[g] == -1 for g in range(m.ngeom))  # no meshes


def test_go1_loads_through_the_same_code():
    go1 = load_robot("go1")
    m = go1.mj_model()
    assert tuple(m.joint(i).name for i in range(1, m.njnt)) == go1.joint_names
    assert np.allclose(go1.torque_limits[:3], [23.7, 23.7, 35.55])


def test_unknown_robot_lists_available():
    with pytest.raises(ValueError, match="available: a1, go1"):
        load_robot("spot")
    assert available_robots() == ["a1", "go1"]


def test_q_conversion_round_trip(a1, rng):
    qpos = rng.normal(size=(3, 19))
    pq = mj_to_pin_q(qpos, a1.pin_from_canonical)
    assert np.allclose(pin_to_mj_q(pq, a1.canonical_from_pin), qpos)
    assert np.allclose(pq[:, 3:7], qpos[:, [4, 5, 6, 3]])
