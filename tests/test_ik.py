import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiercontrol.references import LegKinematics
from hiercontrol.robots import load_robot


@pytest.fixture(scope="module", params=["a1", "go1"])
def robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="module")
def kin(robot):
    return LegKinematics(robot)


def _workspace(kin: LegKinematics, rng, n: int, z=(-0.36, -0.18)) -> np.ndarray:
    """Foot targets (n, 4, 3): x in [-0.15, 0.15], z in ``z`` below the hip, y +-0.05 around
    the point straight under the thigh joint."""
    p = np.empty((n, 4, 3))
    p[..., 0] = kin.hip[:, 0] + rng.uniform(-0.15, 0.15, (n, 4))
    p[..., 1] = kin.hip[:, 1] + kin.lateral + rng.uniform(-0.05, 0.05, (n, 4))
    p[..., 2] = kin.hip[:, 2] + rng.uniform(*z, (n, 4))
    return p


def test_geometry_is_read_from_the_model():
    a1, go1 = LegKinematics(load_robot("a1")), LegKinematics(load_robot("go1"))
    # SPEC section 3: A1 hips at (+-0.1805, +-0.047, 0), thigh joint 0.0838 sideways, 0.2 m links
    np.testing.assert_allclose(np.abs(a1.hip), [[0.1805, 0.047, 0.0]] * 4)
    np.testing.assert_allclose(a1.lateral, [-0.0838, 0.0838, -0.0838, 0.0838])
    assert all(g.l1 == pytest.approx(0.2) and g.l2 == pytest.approx(0.2) for g in a1.legs)
    # Go1 differs (0.213 m links, 0.08 m offset): nothing is hard-coded
    assert all(g.l1 == pytest.approx(0.213) for g in go1.legs)
    np.testing.assert_allclose(np.abs(go1.lateral), 0.08)


def test_fk_matches_pinocchio(robot, kin, rng):
    q = rng.uniform(robot.q_lower, robot.q_upper, (64, 12))
    np.testing.assert_allclose(kin.fk(q), robot.foot_positions(q), rtol=0, atol=1e-9)


def test_fk_of_ik_over_the_workspace(kin, rng):
    p = _workspace(kin, rng, 2000)
    q = kin.ik(p)
    assert q.shape == (2000, 12)
    assert np.abs(kin.fk(q) - p).max() < 1e-9  # far inside the 1 mm requirement
    assert np.all(q[:, 2::3] < 0), "knee-backward branch: calf angles negative"


def test_ik_keeps_leading_dims(kin, rng):
    p = _workspace(kin, rng, 6).reshape(2, 3, 4, 3)
    q = kin.ik(p)
    assert q.shape == (2, 3, 12)
    np.testing.assert_allclose(q.reshape(6, 12), kin.ik(p.reshape(6, 4, 3)), atol=1e-15)


def test_ik_within_joint_limits_over_the_trot_workspace(robot, kin, rng):
    # the trot keeps the foot between the stance height and 12 cm above it (h_torso_ref 0.30)
    q = kin.ik(_workspace(kin, rng, 2000, z=(-0.30, -0.15)))
    assert np.all(q >= robot.q_lower) and np.all(q <= robot.q_upper)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.8, 0.8), min_size=4, max_size=4),
    st.lists(st.floats(-0.3, 1.5), min_size=4, max_size=4),
    st.lists(st.floats(-2.2, -0.95), min_size=4, max_size=4),
)
def test_ik_inverts_fk_on_the_knee_backward_branch(hip, thigh, calf):
    kin = _A1_KIN
    q = np.stack([hip, thigh, calf], axis=-1).reshape(1, 12)
    np.testing.assert_allclose(kin.ik(kin.fk(q)), q, atol=1e-9)


_A1_KIN = LegKinematics(load_robot("a1"))


def test_unreachable_target_names_the_leg(kin, rng):
    p = _workspace(kin, rng, 3)
    p[1, 3, 2] -= 0.5  # RL far below its reach
    with pytest.raises(ValueError, match=r"leg RL at batch index \(1,\).*stretched"):
        kin.ik(p)
    p2 = _workspace(kin, rng, 1)
    p2[0, 1] = kin.hip[1]  # FL target at its own hip: inside the sideways offset
    with pytest.raises(ValueError, match="leg FL"):
        kin.ik(p2)


def test_clamp_stretches_towards_an_unreachable_target(kin):
    p = np.tile(kin.hip, (1, 1, 1))
    p[..., 1] += kin.lateral
    p[..., 2] -= 1.0  # straight down, 1 m: out of reach
    q = kin.ik(p, clamp=True)
    reach = np.array([g.l1 + g.l2 for g in kin.legs])
    foot = kin.fk(q)[0]
    np.testing.assert_allclose(kin.hip[:, 2] - foot[:, 2], reach, atol=1e-9)
    np.testing.assert_allclose(q[0, 2::3], 0.0, atol=1e-6)  # calf straight


def test_velocity_ik_and_foot_velocity_are_inverse(kin, rng):
    p = _workspace(kin, rng, 50, z=(-0.30, -0.18))
    dp = rng.normal(size=p.shape)
    qd = kin.velocity_ik(p, dp)
    np.testing.assert_allclose(kin.foot_velocity(kin.ik(p), qd), dp, atol=1e-6)
