"""The batched training env: sizes, latency, both stepping paths, divergence, resets."""

import numpy as np
import pytest
import torch

from hiercontrol.policies import OBS_DIM
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv


def small_env(seed: int = 0, **kw) -> HierEnv:
    cfg = EnvConfig(num_envs=kw.pop("num_envs", 4), nthread=kw.pop("nthread", 2), **kw)
    return HierEnv(cfg, seed=seed)


@pytest.fixture(scope="module")
def env():
    return small_env()


def test_observation_and_action_sizes(env):
    obs = env.get_observations()
    assert obs["policy"].shape == (4, OBS_DIM)
    assert obs["critic"].shape[0] == 4 and obs["critic"].shape[1] > OBS_DIM
    assert env.num_actions == 72
    assert small_env(law="fixed-pd", num_envs=2).num_actions == 12


def test_step_contract(env):
    obs, rew, dones, extras = env.step(torch.zeros(4, 72))
    assert obs["policy"].dtype == torch.float32 and torch.isfinite(obs["policy"]).all()
    assert rew.shape == (4,) and dones.shape == (4,) and dones.dtype == torch.bool
    assert extras["time_outs"].shape == (4,)
    assert {"Reward/lin", "Reward/torq", "Env/diverged_total"} <= set(extras["log"])
    assert (env.episode_length_buf >= 1).all() or dones.any()


@pytest.mark.parametrize("latency_ms", [20, 7, 0])
def test_latency_action_shows_in_torques_exactly_later(latency_ms):
    """Two identical envs; env 1 gets +0.5 feed-forward (7.5 Nm) in step 1. Torques agree
    exactly until the action's parameters act, then differ by 7.5 Nm at that very substep."""
    a = torch.zeros(2, 72)
    a[1, 24:36] = 0.5
    a[1, 60:72] = 0.5
    e2 = small_env(
        num_envs=2,
        latency_ms=latency_ms,
        seed=1,
        randomization={"enabled": False},
        terrain={"kinds": ["flat"]},
    )
    e2.curriculum.v_cmd[:] = e2.curriculum.v_cmd[0]
    e2.window.run(np.zeros((2, 72)), e2.t.copy(), e2.command())  # a previous action is pending
    e2.t += 0.02
    e2.sim.state[1] = e2.sim.state[0]
    r1 = e2.window.run(a.numpy().astype(float), e2.t.copy(), e2.command())
    e2.t += 0.02
    r2 = e2.window.run(np.zeros((2, 72)), e2.t.copy(), e2.command())
    tau = np.concatenate([r1.tau, r2.tau], axis=1)  # (2, 40, 12)
    diff = tau[1] - tau[0]
    first = latency_ms  # substep index where the new parameters act
    assert np.all(diff[:first] == 0.0)
    assert np.allclose(diff[first], 7.5)


def test_first_window_after_reset_runs_the_new_action_throughout():
    """A reset leaves nothing pending: the first action acts from substep 0, not action 0."""
    e = small_env(num_envs=2, latency_ms=20, seed=1, randomization={"enabled": False},
                  terrain={"kinds": ["flat"]})  # fmt: skip
    e.sim.state[1] = e.sim.state[0]
    e.curriculum.v_cmd[:] = e.curriculum.v_cmd[0]
    a = np.zeros((2, 72))
    a[1, 24:36] = a[1, 60:72] = 0.5
    r = e.window.run(a, e.t.copy(), e.command())
    assert np.allclose(r.tau[1, 0] - r.tau[0, 0], 7.5)
    e.window.reset(np.array([1]))
    assert e.window.fresh.tolist() == [False, True]


def test_affine_and_generic_paths_agree():
    a, b = small_env(num_envs=2, seed=3), small_env(num_envs=2, seed=3)
    b.window.force_generic = True
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        act = 0.5 * (2 * torch.rand(2, 72, generator=gen) - 1)
        a.step(act)
        b.step(act)
    assert np.allclose(a.sim.state, b.sim.state, atol=1e-9)


def test_diverged_env_is_reset_and_counted():
    e = small_env(num_envs=2)
    e.sim.state[0, e.sim.qvel] = np.nan
    obs, rew, dones, extras = e.step(torch.zeros(2, 72))
    assert dones[0] and not extras["time_outs"][0]
    assert extras["log"]["Env/diverged_total"] == 1.0
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert np.isfinite(e.sim.state).all()


def test_time_out_sets_time_outs():
    e = small_env(num_envs=2, episode_length_s=0.04)
    e.step(torch.zeros(2, 72))
    obs, rew, dones, extras = e.step(torch.zeros(2, 72))
    assert dones.all() and extras["time_outs"].all()
    assert (e.episode_length_buf == 0).all()


def test_same_seed_same_steps():
    a, b = small_env(num_envs=2, seed=5), small_env(num_envs=2, seed=5)
    for _ in range(2):
        ra = a.step(torch.full((2, 72), 0.1))
        rb = b.step(torch.full((2, 72), 0.1))
    assert torch.equal(ra[0]["policy"], rb[0]["policy"]) and torch.equal(ra[1], rb[1])


def test_bad_env_config_names_the_key():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="latency_ms"):
        EnvConfig(latency_ms=25)
    with pytest.raises(ValidationError, match="num_env"):
        EnvConfig(num_env=3)


def test_law_is_any_registered_name():
    from pydantic import ValidationError

    from hiercontrol.joint_laws import LAWS, VariableImpedance

    with pytest.raises(ValidationError, match="unknown law 'nope'; registered laws: fixed-pd, "):
        EnvConfig(law="nope")
    assert EnvConfig(law="cubic-spring").law == "cubic-spring"  # in LAWS, not in a Literal

    class Mine(VariableImpedance):
        pass

    LAWS["test-mine"] = Mine  # a new law is one registry line away from training
    try:
        e = small_env(num_envs=1, law="test-mine")
        assert isinstance(e.law, Mine) and e.num_actions == 72
    finally:
        del LAWS["test-mine"]
    with pytest.raises(ValidationError, match="test-mine"):
        EnvConfig(law="test-mine")


def test_flat_terrain_uses_the_plane():
    e = small_env(num_envs=2, terrain={"kinds": ["uneven"]})
    e.terrain.regenerate(np.array([0, 1]), np.array([0.0, 0.05]), e.rng)
    flat, rough = e.sim.models
    tid, fid = flat.geom("terrain").id, flat.geom("floor").id
    assert flat.geom_contype[tid] == 0 and flat.geom_pos[fid, 2] == 0.0
    assert rough.geom_contype[tid] == 1 and rough.geom_pos[fid, 2] < 0.0
    e.reset_all()
    for _ in range(5):
        _, _, dones, _ = e.step(torch.zeros(2, 72))
    # the robot stands on the plane at the same height as on a flat heightfield would give
    h = e.sim.state[0, 3] - e.terrain.height(np.array([0]), e.sim.state[:1, 1], e.sim.state[:1, 2])
    assert 0.2 < h[0] < 0.35


def test_pruned_model_replays_the_unpruned_one_on_flat_ground():
    """prune_model drops every sensor but touch, islands and the shank boxes' ends inside the
    feet: on flat ground a closed-loop replay is the unpruned one to rounding."""
    import mujoco

    runs = []
    for prune in (True, False):
        e = small_env(num_envs=2, seed=5, prune_model=prune, terrain={"kinds": ["flat"]})
        base = torch.as_tensor(e.law.encode_gains({"stance_kp": 40.0, "stance_kd": 2.2,
                                                   "swing_kp": 28.0, "swing_kd": 0.7}))  # fmt: skip
        w = 0.02 * torch.randn(OBS_DIM, 72, generator=torch.Generator().manual_seed(0))
        xs = []
        for _ in range(25):
            e.step((base + 0.3 * torch.tanh(e.get_observations()["policy"] @ w)).float())
            xs.append(e.sim.state.copy())
        runs.append((e, np.array(xs)))
    (pruned, a), (full, b) = runs
    np.testing.assert_allclose(a, b, atol=1e-10)
    m = pruned.sim.nominal
    assert all(m.sensor(i).name.startswith("touch_") for i in range(m.nsensor))
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    assert full.sim.nominal.nsensor > m.nsensor


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_reward_inputs_of_a_known_state():
    """The reward's velocity is the heading frame's (yaw only, not the pitched body's), its yaw
    rate the world's, its height above each env's own terrain under the base."""
    from types import SimpleNamespace

    e = small_env(num_envs=2, randomization={"enabled": False}, terrain={"kinds": ["flat"]})
    yaw, pitch = np.array([np.pi / 2, -np.pi / 3]), np.array([0.3, -0.2])
    v_world = np.array([[0.3, 1.2, 0.1], [0.8, -0.4, 0.0]])
    w_world = np.array([[0.1, -0.2, 0.8], [0.3, 0.0, -0.5]])
    base = np.array([[1.0, 0.2, 0.42], [2.0, -0.3, 0.33]])
    ground = np.array([0.12, 0.05])  # from x = 0.5 on; 0 (the spawn strip) before
    cfg = e.cfg.terrain
    x_col = cfg.x0 + cfg.resolution * np.arange(cfg.ncol)
    e.terrain.maps[:] = 0.0
    e.terrain.maps[:, :, x_col >= 0.5] = ground[:, None, None]

    now = e.sim.state.copy()
    qpos, qvel = now[:, e.sim.qpos], now[:, e.sim.qvel]
    for i in range(2):
        rot = _rz(yaw[i]) @ _ry(pitch[i])  # world from body, ZYX with no roll
        qpos[i, :3] = base[i]
        qpos[i, 3:7] = [np.cos(yaw[i] / 2) * np.cos(pitch[i] / 2),
                        -np.sin(yaw[i] / 2) * np.sin(pitch[i] / 2),
                        np.cos(yaw[i] / 2) * np.sin(pitch[i] / 2),
                        np.sin(yaw[i] / 2) * np.cos(pitch[i] / 2)]  # fmt: skip
        qvel[i, :3] = v_world[i]
        qvel[i, 3:6] = rot.T @ w_world[i]  # a free joint's angular velocity is the body's
    now[:, e.sim.qpos], now[:, e.sim.qvel] = qpos, qvel
    state = e._robot_state(now)
    ref = e.reference.query(e.t, e.command())
    sub = np.zeros((2, e.rates.policy_decimation, 12))
    x = e._reward_inputs(state, ref, SimpleNamespace(tau=sub, q=sub, qd=sub), now)

    np.testing.assert_allclose(x.v_xy[0], [1.2, -0.3], atol=1e-12)  # yaw 90 deg: y is forward
    np.testing.assert_allclose(x.v_xy[1], (_rz(yaw[1]).T @ v_world[1])[:2], atol=1e-12)
    np.testing.assert_allclose(x.yaw_rate, w_world[:, 2], atol=1e-12)
    np.testing.assert_allclose(x.yaw, yaw, atol=1e-12)
    np.testing.assert_allclose(x.pitch, pitch, atol=1e-12)
    np.testing.assert_allclose(x.roll, 0.0, atol=1e-12)
    np.testing.assert_allclose(x.height, base[:, 2] - ground, atol=1e-6)  # float32 maps
    np.testing.assert_allclose(x.h_ref, e.cfg.reference.h_torso_ref)
