"""An affine law run inside MuJoCo (kp/kd as actuator controls) equals the law computed in numpy."""

import mujoco
import numpy as np
import pytest

from hiercontrol.joint_laws import FixedPD, VariableImpedance
from hiercontrol.references import TrotReference
from hiercontrol.sim import Simulation
from hiercontrol.types import Command


@pytest.mark.parametrize("law_cls", [VariableImpedance, FixedPD])
def test_in_mujoco_matches_numpy(a1, law_cls, rng):
    law = law_cls(a1.torque_limits)
    ref_gen = TrotReference(a1)
    cmd = Command.forward(1.0)
    params = law.decode(rng.uniform(-1, 1, (1, law.action_dim)))
    sims = [Simulation(a1), Simulation(a1)]
    q0 = ref_gen.query(np.zeros(1), cmd).q[0]
    for s in sims:
        s.reset(q0, np.array([0.0, 0.0, 0.30]))
    start = sims[0].data.qpos.copy()
    for i in range(300):
        ref = ref_gen.query(np.array([i * 1e-3]), cmd)
        numpy_sim, mj_sim = sims
        m = numpy_sim.measure()
        numpy_sim.step(law.torque(m.q, m.qd, ref, params))
        af = law.affine(ref, params)
        mj_sim.data.ctrl[:12] = af.bias[0]
        mj_sim.data.ctrl[12:24] = af.kp[0]
        mj_sim.data.ctrl[24:36] = af.kd[0]
        mujoco.mj_step(mj_sim.model, mj_sim.data)
    a, b = sims[0].data, sims[1].data
    moved = np.abs(a.qpos - start)
    assert moved[2] > 0.01 and moved[7:].max() > 0.1, moved  # the base and the joints moved
    assert np.allclose(a.qpos, b.qpos, atol=1e-10) and np.allclose(a.qvel, b.qvel, atol=1e-8)


def test_sensors_describe_the_state_after_a_step(a1):
    """No hidden encoder delay: after Simulation.step the joint sensors read the new qpos."""
    sim = Simulation(a1)
    sim.reset(np.tile([0.0, 0.8, -1.6], 4), np.array([0.0, 0.0, 0.4]))
    for _ in range(5):
        sim.step(np.full(12, 5.0))
    m = sim.measure()
    assert np.array_equal(m.q[0], sim.data.qpos[sim.qpos_adr])
    assert np.array_equal(m.qd[0], sim.data.qvel[sim.qvel_adr])
    assert np.allclose(m.imu_quat[0], sim.data.qpos[3:7])
