import numpy as np
import pytest
import torch
from tensordict import TensorDict

from hiercontrol.deploy import load_mlp_policy
from hiercontrol.policies import (
    OBS_DIM,
    OBS_LAYOUT,
    MLPPolicy,
    NominalPolicy,
    build_observation,
    obs_slices,
)
from hiercontrol.types import Command, Reference, RobotState


def state_and_ref(rng, n=2):
    yaw = 0.3
    quat = np.tile([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], (n, 1))
    st = RobotState(
        base_pos=rng.normal(size=(n, 3)),
        base_quat=quat,
        base_lin_vel=rng.normal(size=(n, 3)),
        base_ang_vel=rng.normal(size=(n, 3)),
        gravity=np.tile([0, 0, -1.0], (n, 1)),
        q=rng.normal(size=(n, 12)),
        qd=rng.normal(size=(n, 12)),
        contacts=np.ones((n, 4), bool),
    )
    ref = Reference(
        q=rng.normal(size=(n, 12)),
        qd=rng.normal(size=(n, 12)),
        stance=np.tile([True, False, False, True], (n, 1)),
        phase=np.zeros((n, 4)),
    )
    return st, ref


def test_table1_layout(rng):
    assert OBS_DIM == 67
    st, ref = state_and_ref(rng)
    cmd = Command(v_xy=np.array([[2.2, 0.1]] * 2), yaw_rate=np.array([0.5, 0.5]), yaw=np.zeros(2))
    obs = build_observation(st, ref, cmd, period=0.25, stance_ratio=0.35, h_torso_ref=0.3)
    s = obs_slices()
    assert obs.shape == (2, 67)
    assert list(s) == [name for name, _ in OBS_LAYOUT]
    assert np.allclose(obs[:, s["base_lin_vel"]], st.base_lin_vel)
    assert np.allclose(obs[:, s["base_ang_vel"]], st.base_ang_vel)
    assert np.allclose(obs[:, s["gravity"]], st.gravity)
    assert np.allclose(obs[:, s["cmd_yaw_rate"]], 0.5)
    assert np.allclose(obs[:, s["h_torso_ref"]], 0.3)
    assert np.allclose(obs[:, s["q_ref"]], ref.q) and np.allclose(obs[:, s["qd_ref"]], ref.qd)
    assert np.allclose(obs[:, s["cmd_v_xy"]], [2.2, 0.1])
    assert np.allclose(obs[:, s["sin_cos_dyaw"]], [np.sin(-0.3), np.cos(-0.3)])
    assert np.allclose(obs[:, s["period"]], 0.25) and np.allclose(obs[:, s["stance_ratio"]], 0.35)
    assert np.allclose(obs[:, s["q_err"]], ref.q - st.q)
    assert np.allclose(obs[:, s["qd_err"]], ref.qd - st.qd)
    assert np.allclose(obs[:, s["stance_pairs"]], [1.0, 0.0])  # FR+RL in stance, FL+RR not


def test_nominal_policy():
    assert np.all(NominalPolicy(72).act(np.ones((3, 67))) == 0)
    with pytest.raises(ValueError, match="action_dim"):
        NominalPolicy(0)


def test_mlp_architecture_and_clipping():
    torch.manual_seed(0)
    p = MLPPolicy(72)
    dims = [m.out_features for m in p.mlp if isinstance(m, torch.nn.Linear)]
    assert dims == [256, 256, 128, 128, 72]
    assert any(isinstance(m, torch.nn.ELU) for m in p.mlp)
    with torch.no_grad():
        p.mlp[-1].bias.fill_(10.0)
    a = p.act(np.zeros((4, 67)))
    assert a.shape == (4, 72) and np.all(a == 1.0)
    with pytest.raises(ValueError, match="obs"):
        p.act(np.zeros((1, 60)))


def test_loads_an_rsl_rl_actor(tmp_path):
    from rsl_rl.models import MLPModel

    torch.manual_seed(0)
    obs = TensorDict({"policy": torch.zeros(1, 67)}, batch_size=[1])
    actor = MLPModel(
        obs,
        {"actor": ["policy"]},
        "actor",
        72,
        hidden_dims=[256, 256, 128, 128],
        activation="elu",
        obs_normalization=True,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0},
    )
    x = torch.randn(64, 67) * 3 + 1
    actor.update_normalization(TensorDict({"policy": x}, batch_size=[64]))
    path = tmp_path / "model_0.pt"
    torch.save({"actor_state_dict": actor.state_dict(), "iter": 0}, path)
    p = load_mlp_policy(path, 72)
    test = torch.randn(5, 67)
    with torch.no_grad():
        expect = actor(TensorDict({"policy": test}, batch_size=[5])).clamp(-1, 1).numpy()
    assert np.allclose(p.act(test.numpy().astype(np.float64)), expect, atol=1e-6)
    with pytest.raises(ValueError, match="does not fit"):
        load_mlp_policy(path, 12)
